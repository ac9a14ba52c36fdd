//! `tamer-lab simulate` end to end: a learner taught by the simulated expert beats the
//! same learner untrained, and bad input fails with a message that names the problem.
use std::process::Command;

fn simulate(args: &[&str]) -> serde_json::Value {
    let out = simulate_raw(&[args, &["--json"]].concat());
    serde_json::from_str(&out).expect("simulate --json prints one JSON object")
}

#[test]
fn an_expert_taught_learner_beats_the_untrained_one_on_mountain_car() {
    let common = [
        "--env",
        "mountain-car",
        "--condition",
        "deep-tamer",
        "--teacher",
        "expert",
        "--seeds",
        "2",
        "--eval-episodes",
        "10",
        "--curve-episodes",
        "0",
    ];
    let untrained = simulate(&[&common[..], &["--train-episodes", "0"]].concat());
    let trained = simulate(&[&common[..], &["--train-episodes", "6"]].concat());

    assert_eq!(untrained["feedback_events"], 0.0);
    let before = untrained["eval_mean_return"].as_f64().unwrap();
    let after = trained["eval_mean_return"].as_f64().unwrap();
    // Untrained, the car almost never reaches the flag within 200 steps (return near -200);
    // six episodes of expert feedback must gain at least 40 steps on average.
    assert!(before <= -180.0, "untrained mean return {before}");
    assert!(
        after >= before + 40.0,
        "trained {after} vs untrained {before}"
    );
    let per_seed = trained["per_seed"].as_array().unwrap();
    assert_eq!(per_seed.len(), 2);
    for seed in per_seed {
        let events = seed["feedback_events"].as_u64().unwrap();
        // About 0.3 feedback per step over at most 1200 steps, above the indifference line.
        assert!((50..=400).contains(&events), "feedback events {events}");
        assert_eq!(
            seed["solved"].as_bool().unwrap(),
            seed["eval_mean_return"].as_f64().unwrap() >= -110.0
        );
    }
}

#[test]
fn verdicts_to_the_first_solve_are_read_off_the_learning_curve() {
    let out = std::env::temp_dir().join(format!("tamer-verdicts-{}", std::process::id()));
    let report = simulate(&[
        "--condition",
        "deep-tamer",
        "--modality",
        "keys",
        "--seeds",
        "2",
        "--train-episodes",
        "15",
        "--eval-episodes",
        "5",
        "--curve-episodes",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    // learning_curve.csv: variant,teacher,seed,episode,feedback_events,train_return,eval_mean_return
    let csv = std::fs::read_to_string(out.join("learning_curve.csv")).unwrap();
    let first_solve = |seed: u64| {
        csv.lines().skip(1).find_map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let solved = f[6].parse::<f64>().unwrap() >= -110.0;
            (f[2].parse::<u64>().unwrap() == seed && solved).then(|| f[4].parse::<u64>().unwrap())
        })
    };
    let mut expected = Vec::new();
    for s in report["per_seed"].as_array().unwrap() {
        let seed = s["seed"].as_u64().unwrap();
        assert_eq!(
            s["events_to_first_solve"].as_u64(),
            first_solve(seed),
            "seed {seed}"
        );
        expected.extend(first_solve(seed));
    }
    // Fifteen episodes of the expert's keys bring both seeds' five-episode curves over the
    // line (after 403 and 554 verdicts in the release build's run).
    assert!(!expected.is_empty(), "no seed's curve met the solved line");
    expected.sort_unstable();
    assert_eq!(
        report["solved_on_curve"].as_u64(),
        Some(expected.len() as u64)
    );
    let median = match expected.len() {
        0 => None,
        n if n % 2 == 1 => Some(expected[n / 2] as f64),
        n => Some((expected[n / 2 - 1] + expected[n / 2]) as f64 / 2.0),
    };
    assert_eq!(report["median_events_to_first_solve"].as_f64(), median);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_pause_condition_halts_the_agent_after_each_key_press() {
    let run = |condition: &str| {
        let out = simulate(&[
            "--condition",
            condition,
            "--modality",
            "keys",
            "--seeds",
            "1",
            "--practice-episodes",
            "0",
            "--train-episodes",
            "2",
            "--eval-episodes",
            "1",
            "--curve-episodes",
            "0",
            "--key-pause-seconds",
            "2",
        ]);
        let seed = &out["per_seed"][0];
        (
            seed["training_seconds"].as_f64().unwrap(),
            seed["feedback_events"].as_f64().unwrap(),
        )
    };
    let (plain, _) = run("deep-tamer");
    let (paused, events) = run("deep-tamer-pauses");
    // Without pauses: at most 2 episodes of 200 steps at 0.1 s, plus 0.1 s after each.
    assert!(plain <= 40.2 + 1e-9, "plain training took {plain} s");
    // Each press halts the agent until 2 s after it, from the first step boundary after
    // the press: at least 1.9 s. Presses for the steps shown in the reaction time before
    // a halt (at most five at the expert's 0.25 +- 0.05 s) land in the same halt, so each
    // press adds at least 1.9 / 5 = 0.38 s.
    assert!(events >= 50.0, "{events} feedback events");
    assert!(
        paused >= plain + 0.38 * events,
        "paused {paused} s, plain {plain} s, {events} events"
    );
}

#[test]
fn an_expert_teaches_the_arm_to_reach_the_goal() {
    let common = [
        "--env",
        "reach",
        "--condition",
        "deep-tamer",
        "--seeds",
        "2",
        "--eval-episodes",
        "20",
        "--curve-episodes",
        "0",
    ];
    let untrained = simulate(&[&common[..], &["--train-episodes", "0"]].concat());
    let trained = simulate(&[&common[..], &["--train-episodes", "30"]].concat());
    // Untrained, the gripper ends within 5 cm of the goal in almost no episode; 30
    // episodes of expert key presses (about 440 events) bring it there in 90-95%.
    let before = untrained["success_rate"].as_f64().unwrap();
    let after = trained["success_rate"].as_f64().unwrap();
    assert!(before <= 0.1, "untrained success {before}");
    assert!(after >= 0.8, "trained success {after}");
    for seed in trained["per_seed"].as_array().unwrap() {
        let events = seed["feedback_events"].as_u64().unwrap();
        assert!((300..=600).contains(&events), "feedback events {events}");
    }
}

#[test]
fn a_printed_preset_edited_and_passed_back_with_learner_is_what_trains() {
    let print = |extra: &[&str]| -> serde_json::Value {
        let out = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
            .args(["simulate", "--condition", "deep-tamer", "--print-learner"])
            .args(extra)
            .output()
            .expect("tamer-lab runs");
        assert!(out.status.success());
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let mut preset = print(&[]);
    // The MountainCar deep-tamer preset: no artificial states, no target network, greedy
    // training moves, contrast, the weight average at 0.03, lone feedback updates.
    assert_eq!(preset["noise"]["artificial_states"], 0);
    assert_eq!(preset["target"]["enabled"], false);
    assert_eq!(preset["exploration_epsilon"], 0.0);
    assert_eq!(preset["credit"]["contrast"], 1.0);
    assert_eq!(preset["evaluation_average_tau"], 0.03);
    assert_eq!(preset["replay"]["replayed_with_feedback"], 0);

    // Edited and passed back, the file is the learner the run trains, field for field.
    preset["replay"]["replayed_with_feedback"] = 31.into();
    let dir = tempfile::tempdir().unwrap();
    let edited = dir.path().join("learner.json");
    std::fs::write(&edited, preset.to_string()).unwrap();
    let edited = edited.to_str().unwrap();
    assert_eq!(print(&["--learner", edited]), preset);

    let result = simulate(&[
        "--condition",
        "deep-tamer",
        "--learner",
        edited,
        "--seeds",
        "1",
        "--train-episodes",
        "2",
        "--eval-episodes",
        "2",
        "--curve-episodes",
        "0",
    ]);
    // Two episodes of at most 200 steps at about 0.3 feedback per step.
    let events = result["feedback_events"].as_f64().unwrap();
    assert!((20.0..=150.0).contains(&events), "{events}");
}

#[test]
fn bad_input_is_refused_with_a_message_naming_it() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
            .arg("simulate")
            .args(args)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert!(run(&["--teacher", "guru", "--seeds", "1"]).contains("unknown teacher 'guru'"));
    assert!(run(&["--condition", "tamer"]).contains("nlp-pauses"));
    // The ablation trains its own grid of learners and teachers, so it refuses the
    // options it would ignore.
    let message = run(&["--ablation", "--teacher", "novice"]);
    assert!(
        message.contains("'--ablation' cannot be used with '--teacher"),
        "{message}"
    );
    let dir = std::env::temp_dir().join(format!("tamer-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("learner.json");
    std::fs::write(&bad, r#"{"noise": {"c": -0.1}}"#).unwrap();
    let message = run(&["--learner", bad.to_str().unwrap(), "--seeds", "1"]);
    assert!(message.contains("noise.c"), "{message}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `simulate` with `args`, its raw stdout.
fn simulate_raw(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .arg("simulate")
        .args(args)
        .output()
        .expect("tamer-lab runs");
    assert!(
        out.status.success(),
        "simulate {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

const SMALL_SPOKEN_RUN: &[&str] = &[
    "--condition",
    "nlp-pauses",
    "--scorer",
    "bank",
    "--seeds",
    "4",
    "--practice-episodes",
    "3",
    "--train-episodes",
    "2",
    "--eval-episodes",
    "5",
    "--curve-episodes",
    "2",
    "--json",
];

#[test]
fn results_do_not_depend_on_how_many_seeds_run_at_once() {
    let one = simulate_raw(&[SMALL_SPOKEN_RUN, &["--jobs", "1"]].concat());
    let three = simulate_raw(&[SMALL_SPOKEN_RUN, &["--jobs", "3"]].concat());
    assert_eq!(one, three);
    let v: serde_json::Value = serde_json::from_str(&one).unwrap();
    let seeds: Vec<u64> = v["per_seed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, [0, 1, 2, 3]);
    // The spoken run states how the speech reached the learner: the bank's ratings, the
    // detector's 0.1 s onset report and 0.5 s close, and the 0.2 s scoring time.
    assert_eq!(v["speech"]["path"], "modelled");
    assert_eq!(v["speech"]["scorer"], "bank");
    assert_eq!(v["speech"]["timing"]["onset_report_seconds"], 0.1);
    assert_eq!(v["speech"]["timing"]["close_seconds"], 0.5);
    assert_eq!(v["speech"]["timing"]["scoring_seconds"], 0.2);
}

#[test]
fn shards_merged_print_exactly_what_the_unsharded_run_prints() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    for shard in ["0/3", "1/3", "2/3"] {
        let printed = simulate_raw(&[SMALL_SPOKEN_RUN, &["--shard", shard, "--out", out]].concat());
        assert_eq!(printed, "", "a shard prints nothing");
    }
    let mut files: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        ["seed-0.json", "seed-1.json", "seed-2.json", "seed-3.json"]
    );
    let merged = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["simulate", "merge", out, "--json"])
        .output()
        .unwrap();
    assert!(
        merged.status.success(),
        "{}",
        String::from_utf8_lossy(&merged.stderr)
    );
    assert_eq!(
        String::from_utf8(merged.stdout).unwrap(),
        simulate_raw(SMALL_SPOKEN_RUN)
    );
    // A missing shard is named, not silently left out.
    std::fs::remove_file(dir.path().join("seed-2.json")).unwrap();
    let partial = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["simulate", "merge", out])
        .output()
        .unwrap();
    assert!(!partial.status.success());
    let message = String::from_utf8_lossy(&partial.stderr);
    assert!(message.contains("seeds [2] have no file"), "{message}");
}

#[test]
fn a_protocol_gives_the_simulation_its_settings() {
    let protocol = concat!(env!("CARGO_MANIFEST_DIR"), "/study_protocols/reach.json");
    let v = simulate(&[
        "--protocol",
        protocol,
        "--condition",
        "deep-tamer",
        "--seeds",
        "1",
        "--train-episodes",
        "2",
        "--eval-episodes",
        "3",
        "--curve-episodes",
        "0",
    ]);
    assert_eq!(v["env"], "reach");
    assert_eq!(v["protocol"], protocol);
    // The arm's protocol runs at 4 steps/s: two 50-step episodes end with the 100th step,
    // shown 99 x 0.25 = 24.75 s after the first.
    let seconds = v["per_seed"][0]["training_seconds"].as_f64().unwrap();
    assert_eq!(seconds, 24.75);
    let out = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["simulate", "--protocol", protocol, "--env", "mountain-car"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
}
