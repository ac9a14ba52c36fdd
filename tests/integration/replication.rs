//! The paper's replication end to end on a small design: simulated participants through
//! `study_protocols/paper/mountain_car.json` (shortened), `study export`, then `analyze`
//! with the paper's covariates. The report has the paper's F(3, 3(n - 1)) for each outcome,
//! in the order of the paper's Fig. 2.
use crate::study_common;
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
        out.contains("P01 (expert, skill ") && out.contains("P08 (novice, skill "),
        "{out}"
    );
    let export = dir.path().join("export");
    let out = study_export_ok(&data, &export);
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
    let names: Vec<&str> = outcomes
        .iter()
        .map(|o| o["outcome"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["sus", "tlx_raw", "agent_score"], "Fig. 2's order");
    for outcome in outcomes {
        let name = outcome["outcome"].as_str().unwrap();
        let Some(anova) = outcome["model"]["anova"].as_array() else {
            // 30-step episodes never reach the goal: every agent scores -30, and the report
            // says so instead of testing. The full-length pilot in the README has scores.
            let error = outcome["error"].as_str().unwrap_or_default();
            assert!(
                name == "agent_score" && error.contains("-30 in all 32 rows"),
                "{name}: no model: {error}"
            );
            continue;
        };
        let condition = anova
            .iter()
            .find(|row| row["term"] == "condition")
            .expect("a condition row");
        assert_eq!(condition["num_df"], 3.0, "{condition}");
        let den = condition["den_df"].as_f64().unwrap();
        assert!(
            (den - 3.0 * (participants as f64 - 1.0)).abs() < 1e-6,
            "{name}: F(3, {den})"
        );
    }
}
