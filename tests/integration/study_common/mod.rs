//! Shared by the study tests: a short four-condition protocol, running the binary, reading
//! the log.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The shipped mountain-car protocol made short: `episode_steps`-step episodes, the given
/// training budget, `eval_runs` greedy runs, no practice, SUS after each condition. Written
/// into `dir` as `short.json` (the forms come from study_protocols/questionnaires).
pub fn short_protocol(
    dir: &Path,
    episode_steps: u32,
    training: serde_json::Value,
    eval_runs: u32,
    pre: &[&str],
) -> PathBuf {
    let text =
        std::fs::read_to_string(format!("{ROOT}/study_protocols/mountain_car.json")).unwrap();
    let mut p: serde_json::Value = serde_json::from_str(&text).unwrap();
    p["id"] = "short".into();
    p["domain"]["params"]["max_episode_steps"] = episode_steps.into();
    p["training"] = training;
    p["evaluation"]["runs"] = eval_runs.into();
    p["practice"]["iterations"] = 0.into();
    p["questionnaires"] = serde_json::json!({
        "dir": format!("{ROOT}/study_protocols/questionnaires"),
        "pre": pre,
        "post_condition": ["sus"],
    });
    let path = dir.join("short.json");
    std::fs::write(&path, serde_json::to_string_pretty(&p).unwrap()).unwrap();
    path
}

/// SUS answers with every odd (positive) item at `level` and every even item mirrored, so
/// the score is (level - 1) * 25: 2 -> 25, 3 -> 50, 4 -> 75, 5 -> 100.
pub fn sus(level: u32) -> serde_json::Value {
    let form: serde_json::Map<String, serde_json::Value> = (1..=10)
        .map(|i| {
            let v = if i % 2 == 1 { level } else { 6 - level };
            (format!("sus{i}"), v.into())
        })
        .collect();
    form.into()
}

/// The absolute path of a committed audio fixture.
pub fn clip(name: &str) -> String {
    format!("{ROOT}/assets/audio/{name}")
}

/// `tamer-lab study COMMAND` (`run` or `resume`) of a headless session from `script`.
pub fn headless_args<'a>(
    command: &'a str,
    protocol: &'a str,
    data: &'a str,
    script: &'a str,
    participant: &'a str,
) -> Vec<&'a str> {
    vec![
        "study",
        command,
        "--protocol",
        protocol,
        "--participant",
        participant,
        "--data-dir",
        data,
        "--headless",
        "--script",
        script,
    ]
}

pub fn tamer_lab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .unwrap()
}

/// Runs the binary and fails the test with its stderr unless it succeeded.
pub fn tamer_lab_ok(args: &[&str]) -> String {
    let out = tamer_lab(args);
    assert!(
        out.status.success(),
        "tamer-lab {} failed:\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The arguments of `tamer-lab study export --data-dir DATA --out OUT EXTRA...`.
fn export_args<'a>(data: &'a Path, out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "study",
        "export",
        "--data-dir",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    args
}

/// `tamer-lab study export --data-dir DATA --out OUT EXTRA...`, as it ended.
pub fn study_export(data: &Path, out: &Path, extra: &[&str]) -> Output {
    tamer_lab(&export_args(data, out, extra))
}

/// `tamer-lab study export --data-dir DATA --out OUT`, which must succeed; its stdout.
pub fn study_export_ok(data: &Path, out: &Path) -> String {
    tamer_lab_ok(&export_args(data, out, &[]))
}

/// Every line of a session log as JSON.
pub fn log_lines(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The events named `name`.
pub fn events<'a>(log: &'a [serde_json::Value], name: &str) -> Vec<&'a serde_json::Value> {
    log.iter().filter(|r| r["event"] == name).collect()
}

pub fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}
