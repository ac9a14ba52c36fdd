//! The shipped protocols load, orders are balanced and reproducible, broken files name the field.
use std::path::{Path, PathBuf};
use tamer_learner::{Condition, LearnerConfig, LearnerPresets};
use tamer_study::{Build, OrderPolicy, Protocol, Provenance, StudyError, load_protocol_dir};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

fn shipped(name: &str) -> Protocol {
    Protocol::load(protocols_dir().join(name)).unwrap()
}

#[test]
fn every_shipped_protocol_loads() {
    let all = load_protocol_dir(protocols_dir()).unwrap();
    let ids: Vec<&str> = all.iter().map(|p| p.id.as_str()).collect();
    assert_eq!(ids, ["advice-demo", "demo", "mountain-car", "reach"]);
    for p in &all {
        for id in p
            .questionnaires
            .pre
            .iter()
            .chain(&p.questionnaires.post_condition)
        {
            assert_eq!(&p.instrument(id).unwrap().id, id);
        }
    }
}

#[test]
fn tuned_protocols_follow_section_iv_with_the_tuned_learners() {
    for (file, env) in [
        ("mountain_car.json", "mountain-car"),
        ("reach.json", "reach"),
    ] {
        let p = shipped(file);
        assert_eq!(p.domain.kind().id(), env);
        let conditions: Vec<Condition> = p.conditions.iter().map(|c| c.condition).collect();
        assert_eq!(conditions, Condition::PAPER);
        assert_eq!(p.practice.iterations, 10);
        assert_eq!(p.evaluation.runs, 20);
        assert_eq!(
            p.questionnaires.pre,
            ["nars", "teaching_experience", "mini_ipip", "demographics"]
        );
        assert_eq!(p.questionnaires.post_condition, ["sus", "nasa_tlx"]);
        assert_eq!(p.learner_presets, LearnerPresets::Tuned);
        // No learner given: each condition trains its tuned preset (noise and target only
        // for NLP, as in the paper).
        let env = p.domain.kind();
        for spec in &p.conditions {
            assert_eq!(spec.learner, None);
            assert_eq!(
                p.learner_for(spec.condition),
                spec.condition.learner_preset(env)
            );
        }
        assert_eq!(
            p.learner_for(Condition::DeepTamer).noise.artificial_states,
            0
        );
        // The tuned presets train speech without the target network.
        assert!(
            !p.learner_for(Condition::NlpPauses).target.enabled,
            "{file}"
        );
        // Practice on MountainCar makes a tenth of its moves at random; the arm's
        // preset already makes half.
        let practice = p.practice_learner();
        let want = if env.id() == "reach" { 0.5 } else { 0.1 };
        assert_eq!(practice.exploration_epsilon, want, "{file}");
        assert_eq!(practice.credit, p.learner_for(Condition::DeepTamer).credit);
        // The session's provenance records it beside the conditions' learners.
        let provenance = Provenance::collect(Build::library(), &p, None, None);
        assert_eq!(provenance.learner.len(), 5, "{file}");
        assert_eq!(
            provenance.learner["practice"]["exploration_epsilon"], want,
            "{file}"
        );
    }
}

#[test]
fn paper_protocols_are_the_paper_as_written_and_cite_every_setting() {
    let all = load_protocol_dir(protocols_dir().join("paper")).unwrap();
    let ids: Vec<&str> = all.iter().map(|p| p.id.as_str()).collect();
    assert_eq!(ids, ["paper-mountain-car", "paper-reach"]);
    for p in &all {
        assert_eq!(p.learner_presets, LearnerPresets::Paper);
        let conditions: Vec<Condition> = p.conditions.iter().map(|c| c.condition).collect();
        assert_eq!(conditions, Condition::PAPER);
        for condition in Condition::PAPER {
            let learner = p.learner_for(condition);
            assert_eq!(learner, condition.paper_learner(), "{}: {condition}", p.id);
            assert_eq!(learner.credit.steps, 10);
            assert!(!learner.credit.fit_to_teacher);
            assert_eq!(learner.exploration_epsilon, 0.0);
            assert_eq!(learner.evaluation_average_tau, 0.0);
            assert_eq!(learner.noise.c, 0.1);
            assert_eq!(learner.target.enabled, condition.spoken());
        }
        assert!(matches!(p.order, OrderPolicy::SeededRandom { .. }));
        assert_eq!(p.practice.iterations, 10);
        assert_eq!(p.practice_learner(), LearnerConfig::deep_tamer());
        assert_eq!(p.evaluation.runs, 20);
        assert_eq!(p.questionnaires.post_condition, ["sus", "nasa_tlx"]);
        assert_eq!(p.uncited_settings(), Vec::<String>::new(), "{}", p.id);
        for (path, source) in &p.sources {
            assert!(
                source.starts_with("Section ") || source.starts_with("not in the paper"),
                "{}: {path}: {source}",
                p.id
            );
        }
    }
}

#[test]
fn a_partial_learner_is_merged_over_its_own_conditions_preset() {
    let text = std::fs::read_to_string(protocols_dir().join("mountain_car.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["conditions"][0]["learner"] = serde_json::json!({"network": {"learning_rate": 0.001}});
    let p = Protocol::from_json(&v.to_string(), &protocols_dir().join("edited.json")).unwrap();
    let mut want = Condition::DeepTamer.learner_preset(p.domain.kind());
    want.network.learning_rate = 0.001;
    // Still the tuned Deep TAMER learner: no artificial states, no target network, the
    // tuned protocol's contrast.
    assert_eq!(p.learner_for(Condition::DeepTamer), want);
    assert_eq!(want.noise.artificial_states, 0);
    assert!(!want.target.enabled);
    assert_eq!(want.credit.contrast, 1.0);
}

#[test]
fn a_partial_practice_learner_is_merged_over_the_practice_preset() {
    let text = std::fs::read_to_string(protocols_dir().join("mountain_car.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["practice"]["learner"] = serde_json::json!({"exploration_epsilon": 0.25});
    let p = Protocol::from_json(&v.to_string(), &protocols_dir().join("edited.json")).unwrap();
    let mut want = Condition::DeepTamer.practice_preset(p.domain.kind());
    want.exploration_epsilon = 0.25;
    assert_eq!(p.practice_learner(), want);
    // The conditions' learners are not touched.
    assert_eq!(p.learner_for(Condition::DeepTamer).exploration_epsilon, 0.0);
    let (err, _) = broken(|v| {
        v["practice"]["learner"] = serde_json::json!({"exploration_epsilon": 2.0});
    });
    match err {
        StudyError::InvalidProtocol { field, .. } => {
            assert_eq!(field, "practice.learner.exploration_epsilon")
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_source_that_names_no_setting_is_refused() {
    let (err, msg) = broken(|v| {
        v["sources"] = serde_json::json!({"evaluation.run": "Section V"});
    });
    match err {
        StudyError::InvalidProtocol { field, .. } => assert_eq!(field, "sources.evaluation.run"),
        other => panic!("{other}"),
    }
    assert!(msg.contains("[*]"), "{msg}");
    let text = std::fs::read_to_string(protocols_dir().join("mountain_car.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["sources"] = serde_json::json!({"evaluation.runs": "Section V", "conditions[*]": "IV"});
    let p = Protocol::from_json(&v.to_string(), &protocols_dir().join("cited.json")).unwrap();
    // The tuned file cites two sections; everything else is listed as uncited.
    let uncited = p.uncited_settings();
    assert!(uncited.contains(&"seed".to_owned()), "{uncited:?}");
    assert!(
        !uncited
            .iter()
            .any(|s| s.starts_with("conditions") || s == "evaluation.runs")
    );
}

#[test]
fn latin_square_is_balanced_over_four_participants() {
    let p = shipped("mountain_car.json");
    let plan = p.plan(4);
    let index = |c: Condition| Condition::ALL.iter().position(|&x| x == c).unwrap();
    let mut position = [[0u32; 4]; 4];
    let mut follows = [[0u32; 4]; 4];
    for row in &plan {
        for (pos, &c) in row.order.iter().enumerate() {
            position[index(c)][pos] += 1;
        }
        for w in row.order.windows(2) {
            follows[index(w[0])][index(w[1])] += 1;
        }
    }
    assert_eq!(
        position, [[1; 4]; 4],
        "each condition once in each position"
    );
    for (a, row) in follows.iter().enumerate() {
        for (b, &n) in row.iter().enumerate() {
            assert_eq!(n, u32::from(a != b), "{a} followed by {b}");
        }
    }
    // Participant 5 starts the square again.
    assert_eq!(p.order_for(5), p.order_for(1));
    assert_eq!(
        p.order_for(1),
        [
            Condition::DeepTamer,
            Condition::DeepTamerPauses,
            Condition::NlpPauses,
            Condition::Nlp
        ]
    );
}

#[test]
fn seeded_random_orders_are_reproducible_and_vary() {
    let text = std::fs::read_to_string(protocols_dir().join("mountain_car.json"))
        .unwrap()
        .replace(
            r#""policy": "latin-square""#,
            r#""policy": "seeded-random", "seed": 5"#,
        );
    let src = protocols_dir().join("random.json");
    let a = Protocol::from_json(&text, &src).unwrap();
    let b = Protocol::from_json(&text, &src).unwrap();
    assert_eq!(a.plan(12), b.plan(12));
    let distinct: std::collections::BTreeSet<Vec<&str>> = a
        .plan(12)
        .iter()
        .map(|r| r.order.iter().map(|c| c.id()).collect())
        .collect();
    assert!(
        distinct.len() > 3,
        "12 random orders of 4 gave only {} distinct",
        distinct.len()
    );
    for row in a.plan(12) {
        let mut sorted = row.order.clone();
        sorted.sort_by_key(|c| c.id());
        let mut all = Condition::PAPER.to_vec();
        all.sort_by_key(|c| c.id());
        assert_eq!(sorted, all, "{} is a permutation", row.participant);
    }
    let other = Protocol::from_json(&text.replace(r#""seed": 5"#, r#""seed": 6"#), &src).unwrap();
    assert_ne!(a.plan(12), other.plan(12));
}

/// Edits the shipped mountain car protocol and returns the error's text.
fn broken(edit: impl FnOnce(&mut serde_json::Value)) -> (StudyError, String) {
    let text = std::fs::read_to_string(protocols_dir().join("mountain_car.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    let err =
        Protocol::from_json(&v.to_string(), &protocols_dir().join("broken.json")).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("broken.json"), "{msg}");
    (err, msg)
}

#[test]
fn unknown_field_names_the_path_and_the_allowed_fields() {
    let (_, msg) = broken(|v| {
        v["training"]["episodez"] = 3.into();
    });
    assert!(
        msg.contains("`training`") || msg.contains("training.episodez"),
        "{msg}"
    );
    assert!(
        msg.contains("episodez") && msg.contains("episodes") && msg.contains("minutes"),
        "{msg}"
    );
}

/// Found by `tests/integration/fuzz_protocol.rs`: beside `"policy": "latin-square"` (a unit variant of
/// the internally tagged order policy) serde ignored any other field, so a misspelt order
/// setting was accepted silently. Every policy refuses a field it does not have.
#[test]
fn an_unknown_order_field_is_refused_for_every_policy() {
    for policy in ["latin-square", "seeded-random", "fixed"] {
        let (_, msg) = broken(|v| {
            v["order"] = serde_json::json!({"policy": policy, "seeed": 3});
        });
        assert!(
            msg.contains("order") && msg.contains("seeed"),
            "{policy}: {msg}"
        );
    }
}

#[test]
fn unknown_condition_lists_the_conditions() {
    let (_, msg) = broken(|v| v["conditions"][1]["condition"] = "tamer".into());
    assert!(msg.contains("conditions[1].condition"), "{msg}");
    assert!(
        msg.contains("deep-tamer-pauses") && msg.contains("nlp-pauses"),
        "{msg}"
    );
}

#[test]
fn bad_learner_value_names_the_learner_field() {
    let (err, msg) = broken(|v| {
        v["conditions"][2]["learner"] = serde_json::json!({"noise": {"c": -1.0}});
    });
    match err {
        StudyError::InvalidProtocol { field, .. } => {
            assert_eq!(field, "conditions[2].learner.noise.c")
        }
        other => panic!("{other}"),
    }
    assert!(msg.contains("noise.c"), "{msg}");
}

#[test]
fn missing_instrument_lists_the_available_ones() {
    let (_, msg) = broken(|v| v["questionnaires"]["post_condition"][1] = "tlx".into());
    assert!(msg.contains("questionnaires.post_condition[1]"), "{msg}");
    assert!(msg.contains("nasa_tlx") && msg.contains("sus"), "{msg}");
}

/// A change to a protocol's JSON.
type Edit = fn(&mut serde_json::Value);

#[test]
fn out_of_range_values_are_refused() {
    let cases: [(&str, Edit); 6] = [
        ("step_rate_hz", |v| v["step_rate_hz"] = 0.0.into()),
        ("training", |v| v["training"] = serde_json::json!({})),
        ("evaluation.runs", |v| v["evaluation"]["runs"] = 0.into()),
        ("keys.ArrowUp", |v| v["keys"]["ArrowUp"] = 3.0.into()),
        ("pauses.key_pause_seconds", |v| {
            v["pauses"]["key_pause_seconds"] = (-1.0).into()
        }),
        ("domain.params", |v| {
            v["domain"]["params"]["max_episode_steps"] = 0.into()
        }),
    ];
    for (field, edit) in cases {
        let (err, msg) = broken(edit);
        match err {
            StudyError::InvalidProtocol { field: f, .. } => assert_eq!(f, field, "{msg}"),
            other => panic!("{field}: {other}"),
        }
    }
}

#[test]
fn repeated_condition_and_bad_fixed_order_are_refused() {
    let (_, msg) = broken(|v| v["conditions"][1]["condition"] = "deep-tamer".into());
    assert!(
        msg.contains("conditions[1].condition") && msg.contains("repeated"),
        "{msg}"
    );
    let (_, msg) = broken(|v| {
        v["order"] = serde_json::json!({"policy": "fixed", "order": ["nlp", "deep-tamer"]});
    });
    assert!(msg.contains("order.order"), "{msg}");
    let (_, msg) = broken(|v| v["order"] = serde_json::json!({"policy": "shuffled"}));
    assert!(
        msg.contains("latin-square") && msg.contains("seeded-random"),
        "{msg}"
    );
}
