//! End-to-end: `tamer-lab env list` and `tamer-lab env trace` as a user runs them.
use std::process::{Command, Output};

fn tamer_lab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(args)
        .output()
        .expect("tamer-lab runs")
}

fn stdout_lines(output: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).expect("each line is JSON"))
        .collect()
}

#[test]
fn list_names_both_environments_with_their_actions() {
    let output = tamer_lab(&["env", "list", "--json"]);
    assert!(output.status.success());
    let specs = stdout_lines(&output);
    let ids: Vec<_> = specs.iter().map(|s| s["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["mountain-car", "reach"]);
    assert_eq!(specs[0]["actions"].as_array().unwrap().len(), 3);
    assert_eq!(specs[0]["actions"][2]["name"], "push_right");
    assert_eq!(specs[1]["actions"].as_array().unwrap().len(), 7);
    assert_eq!(specs[1]["observation"].as_array().unwrap().len(), 12);
}

#[test]
fn trace_prints_gymnasium_state_per_step_that_round_trips() {
    // Gymnasium 1.2.2, reset(seed=42) then actions 2, 2, 0 (see
    // crates/tamer-env/tests/fixtures/gymnasium_mountain_car.json, case "random" seed 42
    // for the start -0.44520879028880733).
    let output = tamer_lab(&[
        "env",
        "trace",
        "--env",
        "mountain-car",
        "--seed",
        "42",
        "--actions",
        "2,2,push_left",
    ]);
    assert!(output.status.success(), "{output:?}");
    let steps = stdout_lines(&output);
    assert_eq!(steps.len(), 3);
    let mut position: f64 = -0.44520879028880733;
    let mut velocity: f64 = 0.0;
    for (i, (step, action)) in steps.iter().zip([2.0, 2.0, 0.0]).enumerate() {
        velocity += (action - 1.0) * 0.001 + (3.0 * position).cos() * -0.0025;
        position += velocity;
        assert_eq!(step["step"], i + 1);
        assert_eq!(step["position"].as_f64().unwrap(), position);
        assert_eq!(step["velocity"].as_f64().unwrap(), velocity);
        assert_eq!(step["reward"], -1.0);
        assert_eq!(step["terminated"], false);
        assert_eq!(step["truncated"], false);
    }
}

#[test]
fn trace_from_a_start_position_reaches_the_flag() {
    // From rest at 0.45, pushing right gains about 0.00045 per step: the flag at 0.5
    // is passed after about 15 steps.
    let actions = vec!["2"; 30].join(",");
    let output = tamer_lab(&[
        "env",
        "trace",
        "--env",
        "mountain-car",
        "--start-position",
        "0.45",
        "--actions",
        &actions,
    ]);
    assert!(output.status.success());
    let steps = stdout_lines(&output);
    let last = steps
        .iter()
        .find(|s| s["terminated"] == true)
        .expect("reaches the flag");
    assert!(last["position"].as_f64().unwrap() >= 0.5);
}

#[test]
fn bad_input_exits_non_zero_with_a_message_naming_the_problem() {
    let cases: [(&[&str], &str); 4] = [
        (
            &["env", "trace", "--env", "cartpole", "--actions", "0"],
            "choose one of mountain-car, reach",
        ),
        (
            &["env", "trace", "--env", "mountain-car", "--actions", "0,3"],
            "action 3 is out of range",
        ),
        (
            &["env", "trace", "--env", "mountain-car", "--actions", "jump"],
            "'jump' is not an action",
        ),
        (
            &[
                "env",
                "trace",
                "--env",
                "mountain-car",
                "--start-position",
                "0.9",
                "--actions",
                "0",
            ],
            "position 0.9 is outside [-1.2, 0.6]",
        ),
    ];
    for (args, message) in cases {
        let output = tamer_lab(args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?} should fail");
        assert!(stderr.contains(message), "{args:?}: stderr was {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    }
}
