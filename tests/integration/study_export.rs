//! Headless participants -> `study export` -> `analyze`: the analysis reads the export.
use crate::study_common;
use study_common::*;

#[test]
fn the_analysis_reads_the_export_of_headless_sessions() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(
        dir.path(),
        50,
        serde_json::json!({"episodes": 1}),
        2,
        &["nars", "demographics"],
    );
    let data = dir.path().join("data");
    // Four participants (one Williams row each) who differ in age, gender, NARS and SUS.
    for k in 1..=4u32 {
        let nars: serde_json::Map<String, serde_json::Value> = (1..=14)
            .map(|i| (format!("nars{i}"), ((i + k) % 5 + 1).into()))
            .collect();
        let after: serde_json::Map<String, serde_json::Value> =
            ["deep-tamer", "deep-tamer-pauses", "nlp", "nlp-pauses"]
                .iter()
                .enumerate()
                .map(|(c, name)| {
                    let level = (c as u32 + k) % 4 + 2;
                    (name.to_string(), serde_json::json!({"sus": sus(level)}))
                })
                .collect();
        let gender = ["woman", "man"][k as usize % 2];
        let education = ["bachelor", "master"][k as usize / 3];
        let race = ["white", "asian", "prefer_not_to_say", "black"][k as usize - 1];
        let script = serde_json::json!({
            "answers": {
                "nars": nars,
                "demographics": {"age": 20 + 7 * k, "gender": gender, "race": race, "education": education,
                                 "english_first_language": "yes"},
                "sus": sus(3)
            },
            "answers_after": after,
            "blocks": {"default": {"teacher": {"person": "novice", "seed": k}}}
        });
        let path = dir.path().join(format!("s{k}.json"));
        std::fs::write(&path, script.to_string()).unwrap();
        tamer_lab_ok(&headless_args(
            "run",
            protocol.to_str().unwrap(),
            data.to_str().unwrap(),
            path.to_str().unwrap(),
            &format!("P{k:02}"),
        ));
    }
    let export = dir.path().join("export");
    let out = study_export_ok(&data, &export);
    assert!(out.contains("4 session(s)"), "{out}");
    let participants = std::fs::read_to_string(export.join("participants.csv")).unwrap();
    let header: Vec<&str> = participants.lines().next().unwrap().split(',').collect();
    for column in [
        "age",
        "gender",
        "race",
        "education",
        "education_label",
        "nars_total",
    ] {
        assert!(header.contains(&column), "{column} missing: {header:?}");
    }
    let outcomes = std::fs::read_to_string(export.join("outcomes.csv")).unwrap();
    assert_eq!(outcomes.lines().count(), 1 + 16);
    let report = dir.path().join("report");
    tamer_lab_ok(&[
        "analyze",
        export.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
        "--covariates",
        "nars_total,age",
    ]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("report.json")).unwrap())
            .unwrap();
    let text = json.to_string();
    assert!(
        text.contains("mountain-car") && text.contains("sus"),
        "{text:.400}"
    );
    assert!(report.join("report.md").is_file());
    // Straight from the session logs, with the flag `study run` wrote them under: the same
    // report, and the export it made beside it.
    let direct = dir.path().join("direct");
    tamer_lab_ok(&[
        "analyze",
        "--data-dir",
        data.to_str().unwrap(),
        "--out",
        direct.to_str().unwrap(),
        "--covariates",
        "nars_total,age",
    ]);
    assert_eq!(
        std::fs::read_to_string(direct.join("export/outcomes.csv")).unwrap(),
        outcomes
    );
    // The same report but for the folder it names.
    assert_eq!(
        std::fs::read_to_string(direct.join("report.md"))
            .unwrap()
            .replace(
                direct.join("export").to_str().unwrap(),
                export.to_str().unwrap()
            ),
        std::fs::read_to_string(report.join("report.md")).unwrap()
    );
}
