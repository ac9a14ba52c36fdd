//! The paper's replication end to end on a small design: simulated participants through
//! `study_protocols/paper/mountain_car.json` (shortened), `study export`, then `analyze`
//! with the paper's covariates. The report has the paper's F(3, 3(n - 1)) for each outcome.
mod study_common;
use study_common::*;

#[test]
fn a_pilot_of_the_paper_protocol_is_analysed_with_the_papers_model_and_dfs() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string(format!("{ROOT}/study_protocols/paper/mountain_car.json")).unwrap();
    let mut p: serde_json::Value = serde_json::from_str(&text).unwrap();
    p["domain"]["params"]["max_episode_steps"] = 30.into();
    p["training"]["episodes"] = 1.into();
    p["practice"]["iterations"] = 1.into();
    p["evaluation"]["runs"] = 2.into();
    p["questionnaires"]["dir"] = format!("{ROOT}/study_protocols/questionnaires").into();
    let protocol = dir.path().join("paper_short.json");
    std::fs::write(&protocol, serde_json::to_string_pretty(&p).unwrap()).unwrap();
    let data = dir.path().join("data");
    let participants = 8;
    let out = tamer_lab_ok(&[
        "study",
        "pilot",
        "--protocol",
        protocol.to_str().unwrap(),
        "--participants",
        &participants.to_string(),
        "--data",
        data.to_str().unwrap(),
        "--scorer",
        "bank",
    ]);
    assert!(
        out.contains("P01 (expert)") && out.contains("P08 (novice)"),
        "{out}"
    );
    let export = dir.path().join("export");
    let out = tamer_lab_ok(&[
        "study",
        "export",
        data.to_str().unwrap(),
        "--out",
        export.to_str().unwrap(),
    ]);
    assert!(out.contains("8 session(s)"), "{out}");
    let outcomes = std::fs::read_to_string(export.join("outcomes.csv")).unwrap();
    assert_eq!(outcomes.lines().count(), 1 + 4 * participants);
    let report = dir.path().join("report");
    tamer_lab_ok(&[
        "analyze",
        export.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
    ]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("report.json")).unwrap())
            .unwrap();
    let covariates: Vec<&str> = json["covariates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(
        covariates,
        ["nars_total", "age", "race", "gender", "education"]
    );
    let outcomes = json["outcomes"].as_array().unwrap();
    assert_eq!(outcomes.len(), 3, "{json:#}");
    for outcome in outcomes {
        let anova = outcome["model"]["anova"]
            .as_array()
            .unwrap_or_else(|| panic!("{}: no model: {}", outcome["outcome"], outcome["error"]));
        let condition = anova
            .iter()
            .find(|row| row["term"] == "condition")
            .expect("a condition row");
        assert_eq!(condition["num_df"], 3.0, "{condition}");
        let den = condition["den_df"].as_f64().unwrap();
        assert!(
            (den - 3.0 * (participants as f64 - 1.0)).abs() < 1e-6,
            "{}: F(3, {den})",
            outcome["outcome"]
        );
    }
}
