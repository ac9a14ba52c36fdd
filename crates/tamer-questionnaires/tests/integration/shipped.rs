//! The shipped instrument files in `study_protocols/questionnaires/`: every file loads, and each
//! scorer gives the hand-worked numbers on them.
use std::path::PathBuf;

use tamer_questionnaires::{
    Answers, Instrument, ProblemKind, QuestionnaireError, Response, ResponseScale,
};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols/questionnaires")
}

fn load(name: &str) -> Instrument {
    Instrument::load(dir().join(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Answers `prefix1..prefixN` with the given values in order.
fn numbered(prefix: &str, values: &[f64]) -> Answers {
    values
        .iter()
        .enumerate()
        .map(|(i, v)| (format!("{prefix}{}", i + 1), *v))
        .collect()
}

fn problems(inst: &Instrument, answers: &Answers) -> Vec<(String, ProblemKind)> {
    match inst.validate_answers(answers) {
        Err(QuestionnaireError::Answers { problems, .. }) => {
            problems.into_iter().map(|p| (p.item, p.kind)).collect()
        }
        other => panic!("expected an answers error, got {other:?}"),
    }
}

#[test]
fn every_shipped_file_loads_and_ids_are_unique() {
    let all = Instrument::load_dir(dir()).unwrap_or_else(|e| panic!("{e}"));
    let mut ids: Vec<&str> = all.iter().map(|i| i.id.as_str()).collect();
    ids.sort();
    assert_eq!(
        ids,
        [
            "demographics",
            "mini_ipip",
            "nars",
            "nasa_tlx",
            "nasa_tlx_raw",
            "sus",
            "teaching_experience"
        ]
    );
    let items: Vec<usize> = ["nasa_tlx", "sus", "nars", "mini_ipip"]
        .iter()
        .map(|id| all.iter().find(|i| i.id == *id).unwrap().items.len())
        .collect();
    // TLX: 6 ratings + 15 pairs; SUS 10; NARS 14; Mini-IPIP 20.
    assert_eq!(items, [21, 10, 14, 20]);
}

#[test]
fn sus_all_threes_is_50_and_a_worked_form_is_82_5() {
    let sus = load("sus.json");
    let s = sus.score(&numbered("sus", &[3.0; 10])).unwrap();
    assert_eq!(s.get("sus"), Some(50.0));
    // 4,2,4,1,4,2,5,2,4,1: odd items (3+3+3+4+3) = 16, even (3+4+3+3+4) = 17, 33 * 2.5 = 82.5.
    let form = numbered("sus", &[4.0, 2.0, 4.0, 1.0, 4.0, 2.0, 5.0, 2.0, 4.0, 1.0]);
    assert_eq!(sus.score(&form).unwrap().get("sus"), Some(82.5));
    // All 5s: odd 5*4 = 20, even 5*0 = 0, 20 * 2.5 = 50 (agreeing with everything is not 100).
    assert_eq!(
        sus.score(&numbered("sus", &[5.0; 10])).unwrap().get("sus"),
        Some(50.0)
    );
}

fn tlx_example() -> Answers {
    let mut a: Answers = [
        ("mental", 70.0),
        ("physical", 10.0),
        ("temporal", 55.0),
        ("performance", 30.0),
        ("effort", 65.0),
        ("frustration", 40.0),
    ]
    .into_iter()
    .collect();
    for (pair, chosen) in [
        ("pair_mental_physical", "mental"),
        ("pair_mental_temporal", "mental"),
        ("pair_mental_performance", "mental"),
        ("pair_mental_effort", "mental"),
        ("pair_mental_frustration", "frustration"),
        ("pair_physical_temporal", "temporal"),
        ("pair_physical_performance", "performance"),
        ("pair_physical_effort", "effort"),
        ("pair_physical_frustration", "frustration"),
        ("pair_temporal_performance", "temporal"),
        ("pair_temporal_effort", "effort"),
        ("pair_temporal_frustration", "temporal"),
        ("pair_performance_effort", "effort"),
        ("pair_performance_frustration", "performance"),
        ("pair_effort_frustration", "effort"),
    ] {
        a.set(pair, chosen);
    }
    a
}

#[test]
fn nasa_tlx_worked_example_raw_45_weighted_845_over_15() {
    let tlx = load("nasa_tlx.json");
    let s = tlx.score(&tlx_example()).unwrap();
    // Raw: (70 + 10 + 55 + 30 + 65 + 40) / 6 = 270 / 6 = 45.
    assert_eq!(s.get("raw_tlx"), Some(45.0));
    // Weights: mental 4, physical 0, temporal 3, performance 2, effort 4, frustration 2 (sum 15).
    let w: Vec<f64> = [
        "mental",
        "physical",
        "temporal",
        "performance",
        "effort",
        "frustration",
    ]
    .iter()
    .map(|id| s.get(&format!("weight_{id}")).unwrap())
    .collect();
    assert_eq!(w, [4.0, 0.0, 3.0, 2.0, 4.0, 2.0]);
    // (280 + 0 + 165 + 60 + 260 + 80) / 15 = 845 / 15 = 56.33.
    assert!((s.get("weighted_tlx").unwrap() - 56.333_333_333).abs() < 1e-8);
    assert_eq!(s.get("mental"), Some(70.0));
}

#[test]
fn raw_tlx_file_has_the_same_six_ratings_and_no_weights() {
    let full = load("nasa_tlx.json");
    let raw = load("nasa_tlx_raw.json");
    assert_eq!(raw.items, full.items[..6]);
    let mut a = tlx_example();
    a = a
        .iter()
        .filter(|(id, _)| !id.starts_with("pair_"))
        .map(|(id, r)| (id.to_owned(), r.clone()))
        .collect();
    let s = raw.score(&a).unwrap();
    assert_eq!(s.get("raw_tlx"), Some(45.0));
    assert_eq!(s.get("weighted_tlx"), None);
}

#[test]
fn tlx_refuses_off_step_out_of_range_and_unknown_pair_choices() {
    let tlx = load("nasa_tlx.json");
    let mut a = tlx_example();
    a.set("mental", 72.0); // not a step of 5
    a.set("effort", 105.0); // above 100
    a.set("pair_mental_physical", "effort"); // not one of the pair
    a.clear("frustration");
    let p = problems(&tlx, &a);
    let items: Vec<&str> = p.iter().map(|(i, _)| i.as_str()).collect();
    assert_eq!(
        items,
        ["mental", "effort", "frustration", "pair_mental_physical"]
    );
    assert_eq!(p[2].1, ProblemKind::Missing);
    let err = tlx.score(&a).unwrap_err().to_string();
    assert!(
        err.contains("item `mental`: 72 is not on a step of 5"),
        "{err}"
    );
    assert!(err.contains("item `frustration` is not answered"), "{err}");
}

#[test]
fn tlx_performance_runs_perfect_to_failure() {
    let tlx = load("nasa_tlx.json");
    let perf = &tlx.item("performance").unwrap().scale;
    let ResponseScale::Slider {
        min,
        max,
        step,
        low_label,
        high_label,
    } = perf
    else {
        panic!("performance is a slider")
    };
    assert_eq!((*min, *max, *step), (0.0, 100.0, 5.0));
    assert_eq!(
        (low_label.as_str(), high_label.as_str()),
        ("Perfect", "Failure")
    );
}

#[test]
fn nars_subscales_with_s3_reversed() {
    let nars = load("nars.json");
    // Items 1..14.
    let form = numbered(
        "nars",
        &[
            4.0, 5.0, 2.0, 3.0, 1.0, 2.0, 1.0, 4.0, 5.0, 2.0, 3.0, 2.0, 4.0, 3.0,
        ],
    );
    let s = nars.score(&form).unwrap();
    // S1 = items 4,7,8,9,10,12 = 3+1+4+5+2+2 = 17.
    assert_eq!(s.get("nars_s1"), Some(17.0));
    // S2 = items 1,2,11,13,14 = 4+5+3+4+3 = 19.
    assert_eq!(s.get("nars_s2"), Some(19.0));
    // S3 = items 3,5,6 reversed (6 - r): (6-2)+(6-1)+(6-2) = 4+5+4 = 13.
    assert_eq!(s.get("nars_s3"), Some(13.0));
    // All 1s: S3 reversed gives 5 each = 15, S1 = 6, S2 = 5.
    let s = nars.score(&numbered("nars", &[1.0; 14])).unwrap();
    assert_eq!(
        (s.get("nars_s1"), s.get("nars_s2"), s.get("nars_s3")),
        (Some(6.0), Some(5.0), Some(15.0))
    );
}

#[test]
fn nars_refuses_a_value_off_the_scale() {
    let nars = load("nars.json");
    let mut form = numbered("nars", &[3.0; 14]);
    form.set("nars7", 6.0);
    form.set("nars2", "agree");
    let p = problems(&nars, &form);
    assert_eq!(p.len(), 2);
    assert_eq!(p[0].0, "nars2");
    assert_eq!(p[1].0, "nars7");
    assert_eq!(
        p[1].1,
        ProblemKind::NotAllowed("6 is not a point of the scale (allowed: 1, 2, 3, 4, 5)".into())
    );
}

#[test]
fn mini_ipip_trait_means_with_reverse_keys() {
    let ipip = load("mini_ipip.json");
    // Items 1..20 answered 5,4,3,2,1 repeating: item i gets 5 - ((i - 1) mod 5).
    let values: Vec<f64> = (0..20).map(|i| 5.0 - (i % 5) as f64).collect();
    let s = ipip.score(&numbered("ipip", &values)).unwrap();
    // Extraversion: 1 (5), 6R (5 -> 1), 11 (5), 16R (5 -> 1): (5+1+5+1)/4 = 3.
    assert_eq!(s.get("extraversion"), Some(3.0));
    // Agreeableness: 2 (4), 7R (4 -> 2), 12 (4), 17R (4 -> 2): 12/4 = 3.
    assert_eq!(s.get("agreeableness"), Some(3.0));
    // Conscientiousness: 3, 8R, 13, 18R all answered 3: 3.
    assert_eq!(s.get("conscientiousness"), Some(3.0));
    // Neuroticism: 4 (2), 9R (2 -> 4), 14 (2), 19R (2 -> 4): 12/4 = 3.
    assert_eq!(s.get("neuroticism"), Some(3.0));
    // Intellect: 5 (1), 10R (1 -> 5), 15R (1 -> 5), 20R (1 -> 5): 16/4 = 4.
    assert_eq!(s.get("intellect_imagination"), Some(4.0));
}

#[test]
fn teaching_experience_index() {
    let form = load("teaching_experience.json");
    let a: Answers = [
        ("teaching_years", "3_to_5"),      // 3
        ("explain_frequency", "weekly"),   // 3
        ("animal_training", "basic"),      // 1
        ("robot_experience", "none"),      // 0
        ("programming_experience", "lot"), // 3
    ]
    .into_iter()
    .collect();
    let s = form.score(&a).unwrap();
    assert_eq!(s.get("teaching"), Some(6.0));
    assert_eq!(s.get("animals"), Some(1.0));
    assert_eq!(s.get("technical"), Some(3.0));
    assert_eq!(s.get("experience_index"), Some(10.0));
    assert_eq!(s.get("teaching_years"), Some(3.0));
    let mut bad = a.clone();
    bad.set("animal_training", "dolphins");
    let p = problems(&form, &bad);
    assert_eq!(p[0].0, "animal_training");
    assert!(
        matches!(&p[0].1, ProblemKind::NotAllowed(m) if m.contains("`dolphins` is not one of the choices"))
    );
}

#[test]
fn demographics_records_covariates_and_needs_self_description_text() {
    let demo = load("demographics.json");
    let mut a: Answers = [
        ("gender", "prefer_not_to_say"),
        ("race", "asian"),
        ("education", "master"),
        ("english_first_language", "no"),
    ]
    .into_iter()
    .collect();
    a.set("age", 34.0);
    let s = demo.score(&a).unwrap();
    assert_eq!(s.get("age"), Some(34.0));
    assert_eq!(s.get("education"), Some(6.0));
    assert_eq!(s.get("english_first_language"), Some(0.0));
    assert_eq!(s.get("gender"), None);
    assert_eq!(s.categories["gender"], "prefer_not_to_say");
    assert_eq!(s.categories["race"], "asian");
    assert_eq!(s.get("race"), None);

    a.set(
        "gender",
        Response::ChoiceWithText {
            choice: "self_describe".into(),
            text: "  ".into(),
        },
    );
    a.set("age", 34.5);
    let p = problems(&demo, &a);
    assert_eq!(
        p.iter().map(|(i, _)| i.as_str()).collect::<Vec<_>>(),
        ["age", "gender"]
    );

    a.set("age", 34.0);
    a.set(
        "gender",
        Response::ChoiceWithText {
            choice: "self_describe".into(),
            text: "genderfluid".into(),
        },
    );
    assert_eq!(
        demo.score(&a).unwrap().categories["gender"],
        "self_describe"
    );
}

#[test]
fn answers_round_trip_as_plain_json() {
    let json = r#"{"age": 30, "gender": {"choice": "self_describe", "text": "agender"}, "race": "prefer_not_to_say", "education": "bachelor", "english_first_language": "yes"}"#;
    let a: Answers = serde_json::from_str(json).unwrap();
    assert_eq!(a.get("age"), Some(&Response::Number(30.0)));
    let demo = load("demographics.json");
    let s = demo.score(&a).unwrap();
    let back: tamer_questionnaires::Scores =
        serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
    assert_eq!(back, s);
    assert_eq!(s.get("education"), Some(5.0));
}

#[test]
fn unknown_answer_ids_are_refused() {
    let sus = load("sus.json");
    let mut a = numbered("sus", &[3.0; 10]);
    a.set("sus11", 3.0);
    assert_eq!(
        problems(&sus, &a),
        [("sus11".to_owned(), ProblemKind::UnknownItem)]
    );
}
