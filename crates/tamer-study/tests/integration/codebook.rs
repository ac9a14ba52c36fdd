//! The export's `codebook.json` against the tables of real headless sessions: every column
//! of every header written has exactly one entry, in header order, that says what it is,
//! and the data in each column are of the type and among the values its entry gives. A
//! column added to the export without an entry in `codebook.rs` fails here.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use tamer_study::export::{Recordings, export};
use tamer_study::{Protocol, Script, Session, VirtualClock, run_session};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

/// Every condition, one short episode each, after a one-episode practice; every shipped
/// form: the paper's before training, SUS and NASA-TLX after each condition, the
/// ratings-only TLX after the last (so its scores are participant columns too).
fn protocol() -> Protocol {
    let conditions: Vec<serde_json::Value> = tamer_learner::Condition::ALL
        .iter()
        .map(|c| serde_json::json!({"condition": c.id()}))
        .collect();
    let text = serde_json::json!({
        "id": "codebook", "title": "codebook",
        "domain": {"env": "mountain-car", "params": {"max_episode_steps": 80}},
        "step_rate_hz": 10.0, "seed": 3,
        "conditions": conditions,
        "order": {"policy": "fixed"},
        "practice": {"iterations": 1, "unit": "episodes", "condition": "deep-tamer"},
        "training": {"episodes": 1},
        "evaluation": {"runs": 2},
        "pauses": {"key_pause_seconds": 2.0},
        "keys": {"ArrowUp": 1.0, "ArrowDown": -1.0},
        "microphone": "voice-activity",
        "questionnaires": {
            "pre": ["nars", "teaching_experience", "mini_ipip", "demographics"],
            "post_condition": ["sus", "nasa_tlx"],
            "post_study": ["nasa_tlx_raw"]
        }
    });
    // Not a file: its folder anchors the questionnaires, as a shipped protocol's does.
    let origin = protocols_dir().join("codebook.json");
    Protocol::from_json(&text.to_string(), &origin).unwrap()
}

/// The shipped headless script's answers to every form, and the ratings-only TLX's.
fn answers() -> serde_json::Value {
    let path = protocols_dir().join("scripts/mountain_car_headless.json");
    let script: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut answers = script["answers"].clone();
    let ratings: serde_json::Map<String, serde_json::Value> = answers["nasa_tlx"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(item, _)| !item.starts_with("pair_"))
        .map(|(item, v)| (item.clone(), v.clone()))
        .collect();
    answers["nasa_tlx_raw"] = ratings.into();
    answers
}

/// Runs one headless session of `participant` from `script` to its end; the script's
/// `answers` replace those forms of [`answers`].
fn run(data: &Path, participant: &str, mut script: serde_json::Value) {
    let p = protocol();
    let mut all = answers();
    if let Some(own) = script.get("answers").and_then(|a| a.as_object()) {
        for (form, answers) in own {
            all[form] = answers.clone();
        }
    }
    script["answers"] = all;
    script["scoring_seconds"] = 0.3.into();
    let source = data.join(format!("{participant}.json"));
    let script = Script::from_json(&script.to_string(), &source, &p).unwrap();
    run_session(p, data, participant, &script).unwrap();
}

/// A CSV file's header and rows.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader
        .headers()
        .unwrap()
        .iter()
        .map(str::to_owned)
        .collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn strings(value: &serde_json::Value) -> Vec<String> {
    value.as_array().map_or_else(Vec::new, |a| {
        a.iter().map(|v| v.as_str().unwrap().to_owned()).collect()
    })
}

#[test]
fn the_codebook_describes_every_column_written_and_the_data_fit_it() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let teacher = |seed: u32| serde_json::json!({"default": {"teacher": {"person": "expert", "scorer": "bank", "seed": seed}}});
    run(&data, "P01", serde_json::json!({"blocks": teacher(1)}));
    // A second participant who answers differently, in their own words for gender, and
    // declines to rank an ordered item: `prefer_not_to_say` has no rank, so it belongs in
    // `english_first_language_label` with the rank left empty (the type check below refuses
    // text in the rank's integer column).
    let demographics = serde_json::json!({
        "age": 41, "gender": {"choice": "self_describe", "text": "agender"}, "race": "asian",
        "education": "bachelor", "english_first_language": "prefer_not_to_say"
    });
    run(
        &data,
        "P02",
        serde_json::json!({"blocks": teacher(2), "answers": {"demographics": demographics}}),
    );
    // One who declines consent, one the experimenter aborts in the first condition, and
    // one whose session stops after it started (status incomplete).
    run(&data, "P03", serde_json::json!({"consent": false}));
    run(
        &data,
        "P04",
        serde_json::json!({"blocks": {"default": {"events": [{"at": 2.0, "experimenter": "abort"}]}}}),
    );
    drop(Session::start(protocol(), &data, "P05", &VirtualClock::default()).unwrap());

    let out = dir.path().join("export");
    let summary = export(&data, &out, Recordings::Include).unwrap();
    assert_eq!(summary.sessions, 5);
    let codebook_path = out.join("codebook.json");
    assert_eq!(
        summary.tables.last().map(|(p, _)| p),
        Some(&codebook_path),
        "the summary lists the codebook last"
    );
    let codebook: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&codebook_path).unwrap()).unwrap();
    let entries = codebook["tables"].as_array().unwrap();

    // The codebook's tables are the CSV files written, in the export's order.
    let mut csv_files: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".csv"))
        .collect();
    csv_files.sort();
    let mut described: Vec<String> = entries
        .iter()
        .map(|t| t["file"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(described.len(), 9, "{described:?}");
    described.sort();
    assert_eq!(described, csv_files);

    let mut found: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
    let mut columns_checked = 0;
    let mut cells_checked = 0;
    for table in entries {
        let file = table["file"].as_str().unwrap();
        let row = table["row"].as_str().unwrap();
        assert!(!row.is_empty(), "{file}: what a row is, is not said");
        let (header, rows) = read_csv(&out.join(file));
        let columns = table["columns"].as_array().unwrap();
        let names: Vec<&str> = columns
            .iter()
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        // Exactly the header's columns, each once, in its order: none missing, none extra.
        assert_eq!(names, header, "{file}");
        for (i, column) in columns.iter().enumerate() {
            let name = names[i];
            let kind = column["type"].as_str().unwrap();
            let description = column["description"].as_str().unwrap();
            assert!(
                !description.trim().is_empty() && kind != "undocumented",
                "{file} column `{name}` has no codebook entry: add one to the table's list in \
                 crates/tamer-study/src/codebook.rs"
            );
            assert!(
                ["integer", "number", "text", "category"].contains(&kind),
                "{file} {name}: {kind}"
            );
            let values = strings(&column["values"]);
            assert_eq!(kind == "category", !values.is_empty(), "{file} {name}");
            if let Some(unit) = column.get("unit") {
                assert!(!unit.as_str().unwrap().is_empty(), "{file} {name}");
            }
            columns_checked += 1;
            for r in &rows {
                let cell = &r[i];
                if cell.is_empty() {
                    continue; // a missing value
                }
                cells_checked += 1;
                match kind {
                    "integer" => assert!(
                        cell.parse::<i64>().is_ok(),
                        "{file} {name}: `{cell}` is not an integer"
                    ),
                    "number" => assert!(
                        cell.parse::<f64>().is_ok(),
                        "{file} {name}: `{cell}` is not a number"
                    ),
                    "category" => assert!(
                        values.contains(cell),
                        "{file} {name}: `{cell}` is not among {values:?}"
                    ),
                    _ => {}
                }
                found
                    .entry((file.to_owned(), name.to_owned()))
                    .or_default()
                    .insert(cell.clone());
            }
        }
    }
    let total: usize = entries
        .iter()
        .map(|t| t["columns"].as_array().unwrap().len())
        .sum();
    assert_eq!(columns_checked, total);
    assert_eq!(summary.tables.last().unwrap().1, total);
    assert!(cells_checked > 1000, "{cells_checked} cells");

    // What the sessions give, so that the coverage above checked something: all four
    // statuses, both feedback sources, advice, and every condition trained.
    let seen = |file: &str, column: &str| -> Vec<String> {
        found
            .get(&(file.to_owned(), column.to_owned()))
            .map(|s| s.iter().cloned().collect())
            .unwrap_or_default()
    };
    assert_eq!(
        seen("sessions.csv", "status"),
        ["aborted", "consent_declined", "finished", "incomplete"]
    );
    assert_eq!(seen("feedback.csv", "source"), ["key", "speech"]);
    assert!(!seen("feedback.csv", "advice").is_empty());
    assert_eq!(seen("conditions.csv", "condition").len(), 5);
    assert_eq!(seen("conditions.csv", "end_reason"), ["episodes"]);

    // The fixed columns, and the questionnaire columns from the forms: NARS 3 subscales and
    // the total; teaching experience 5 items and 4 indices; Mini-IPIP 5 traits;
    // demographics age, education, english_first_language (values), their 2 labels,
    // gender and race; the ratings-only TLX 6 ratings and raw_tlx: 4 + 9 + 5 + 7 + 7 = 32.
    let table =
        |file: &str| -> &serde_json::Value { entries.iter().find(|t| t["file"] == file).unwrap() };
    let count = |file: &str| table(file)["columns"].as_array().unwrap().len();
    assert_eq!(count("sessions.csv"), 20);
    assert_eq!(count("participants.csv"), 5 + 32);
    assert_eq!(count("outcomes.csv"), 8 + 32);
    let column = |file: &str, name: &str| -> serde_json::Value {
        let columns = table(file)["columns"].as_array().unwrap();
        columns.iter().find(|c| c["name"] == name).unwrap().clone()
    };
    let described = |file: &str, name: &str| -> String {
        column(file, name)["description"]
            .as_str()
            .unwrap()
            .to_owned()
    };
    let nars_s1 = described("participants.csv", "nars_s1");
    assert!(
        nars_s1.contains("Attitudes towards robots (NARS)") && nars_s1.contains("range 6 to 30"),
        "{nars_s1}"
    );
    assert!(described("participants.csv", "nars_total").contains("range 14 to 70"));
    assert!(described("participants.csv", "extraversion").contains("range 1 to 5"));
    assert!(described("outcomes.csv", "experience_index").contains("range 0 to 17"));
    assert!(described("participants.csv", "raw_tlx").contains("range 0 to 100"));
    let age = column("participants.csv", "age");
    assert_eq!(
        (age["type"].as_str(), age["unit"].as_str()),
        (Some("integer"), Some("years"))
    );
    let form: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(protocols_dir().join("questionnaires/demographics.json")).unwrap(),
    )
    .unwrap();
    let gender_choices: Vec<String> = form["items"]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["id"] == "gender")
        .unwrap()["scale"]["choices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(gender_choices.len(), 5);
    assert_eq!(
        strings(&column("participants.csv", "gender")["values"]),
        gender_choices
    );
    assert_eq!(
        column("participants.csv", "education_label")["type"],
        "category"
    );
    assert_eq!(
        strings(&column("sessions.csv", "status")["values"]),
        ["finished", "aborted", "consent_declined", "incomplete"]
    );
    assert_eq!(column("feedback.csv", "time")["unit"], "seconds");
}
