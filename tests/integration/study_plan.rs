//! `tamer-lab study plan` end to end: the Williams orders a reader can check by hand.
use std::process::Command;

fn tamer_lab(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// mountain_car.json lists deep-tamer (0), deep-tamer-pauses (1), nlp (2), nlp-pauses (3).
/// Williams' square for 4: 0 1 3 2 / 1 2 0 3 / 2 3 1 0 / 3 0 2 1; participant k gets row
/// (k - 1) mod 4.
#[test]
fn plan_prints_the_williams_orders() {
    let (ok, stdout, stderr) = tamer_lab(&[
        "study",
        "plan",
        "--protocol",
        "study_protocols/mountain_car.json",
        "--participants",
        "12",
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let rows: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 12);
    let square = [
        ["deep-tamer", "deep-tamer-pauses", "nlp-pauses", "nlp"],
        ["deep-tamer-pauses", "nlp", "deep-tamer", "nlp-pauses"],
        ["nlp", "nlp-pauses", "deep-tamer-pauses", "deep-tamer"],
        ["nlp-pauses", "deep-tamer", "nlp", "deep-tamer-pauses"],
    ];
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row["participant"], format!("P{:02}", k + 1));
        assert_eq!(row["number"], k + 1);
        assert_eq!(
            row["order"],
            serde_json::json!(square[k % 4]),
            "P{:02}",
            k + 1
        );
    }
    // Over 12 participants every condition sits in every position 3 times and follows
    // every other condition 3 times (first-order carry-over balance).
    let mut position = std::collections::BTreeMap::new();
    let mut follows = std::collections::BTreeMap::new();
    for row in &rows {
        let order: Vec<&str> = row["order"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_str().unwrap())
            .collect();
        for (i, c) in order.iter().enumerate() {
            *position.entry((*c, i)).or_insert(0) += 1;
        }
        for w in order.windows(2) {
            *follows.entry((w[0], w[1])).or_insert(0) += 1;
        }
    }
    assert_eq!(position.len(), 16);
    assert!(position.values().all(|&n| n == 3), "{position:?}");
    assert_eq!(follows.len(), 12);
    assert!(follows.values().all(|&n| n == 3), "{follows:?}");

    let (ok, table, stderr) = tamer_lab(&[
        "study",
        "plan",
        "--protocol",
        "study_protocols/demo.json",
        "--participants",
        "2",
    ]);
    assert!(ok, "{stderr}");
    assert!(table.contains("P02  deep-tamer -> nlp"), "{table}");
}

#[test]
fn plan_names_the_bad_field() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/study_protocols/demo.json"
    ))
    .unwrap()
    .replace("\"push-to-talk\"", "\"always-on\"");
    std::fs::write(&bad, text).unwrap();
    let (ok, _, stderr) = tamer_lab(&["study", "plan", "--protocol", bad.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        stderr.contains("bad.json") && stderr.contains("microphone"),
        "{stderr}"
    );
    assert!(
        stderr.contains("voice-activity") && stderr.contains("push-to-talk"),
        "{stderr}"
    );
}
