//! End-to-end tests of `tamer-lab analyze`: the study report from an export directory
//! (its numbers checked against R's lmerTest via the committed fixtures), the report of
//! both domains with `domain * condition`, the `--csv` mode with `--json` (an interaction
//! model's F tests, sums of squares, partial eta squared and R squared against R's), and
//! the messages for bad input.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/lmer")
}

fn tamer_lab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(args)
        .output()
        .expect("run tamer-lab")
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tamer-analyze-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// SplitMix64: a fixed-seed source for the synthetic columns.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Reads a CSV fixture as a header and rows of cells.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

/// A study export made from the R fixture's balanced data (12 participants x 4
/// conditions): `sus` and the covariates are R's, `tlx_raw` and `agent_score` are
/// synthetic (fixed seed), `feedback.csv` has known disagreement counts.
fn write_study_export(dir: &Path) {
    let (h, rows) = read_csv(&fixtures().join("data_balanced.csv"));
    let mut rng = SplitMix(7);
    let mut out = String::from(
        "participant,domain,condition,condition_position,sus,tlx_raw,tlx_weighted,agent_score,\
         age,gender,education,nars_s1,nars_s2,nars_s3,nars_total\n",
    );
    for (i, r) in rows.iter().enumerate() {
        let tlx = 40.0 + 20.0 * rng.next();
        let score = -200.0
            + 60.0 * rng.next()
            + if r[col(&h, "condition")] == "baseline" {
                25.0
            } else {
                0.0
            };
        out.push_str(&format!(
            "{},mountain_car,{},{},{},{tlx:.2},{:.2},{score:.2},{},{},{},10,12,14,{}\n",
            r[col(&h, "participant")],
            r[col(&h, "condition")],
            i % 4 + 1,
            r[col(&h, "sus")],
            tlx + 3.0,
            r[col(&h, "age")],
            r[col(&h, "gender")],
            r[col(&h, "education")],
            r[col(&h, "nars_total")],
        ));
    }
    std::fs::write(dir.join("outcomes.csv"), out).unwrap();
    // P01/baseline: 4 judged events, 1 disagrees, plus one unjudged (value 0).
    // P02/nlp: 2 judged, both disagree.
    let feedback = "participant,condition,time,step,source,value,transcript,oracle_value\n\
        P01,baseline,1.0,10,key,1,,1\n\
        P01,baseline,2.0,20,key,-1,,-1\n\
        P01,baseline,3.0,30,key,1,,-1\n\
        P01,baseline,4.0,40,key,1,,1\n\
        P01,baseline,5.0,50,key,0,,1\n\
        P02,nlp,1.5,12,speech,1.2,good job,-1\n\
        P02,nlp,2.5,22,speech,-0.8,no not that,1\n";
    std::fs::write(dir.join("feedback.csv"), feedback).unwrap();
}

fn number(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

#[track_caller]
fn close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 1e-4 * want.abs(),
        "{what}: got {got}, R says {want}"
    );
}

#[test]
fn study_report_reproduces_lmertest_and_writes_every_figure() {
    let data = scratch("study-data");
    let out = scratch("study-report");
    write_study_export(&data);
    let run = tamer_lab(&[
        "analyze",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        stdout(&run).contains("mountain_car / sus: condition F(3, 33.00)"),
        "{}",
        stdout(&run)
    );
    // The paper's race is a default covariate; this export has none, and says so.
    assert!(
        stdout(&run).contains("left out, no values in the export: race"),
        "{}",
        stdout(&run)
    );

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let outcomes = report["outcomes"].as_array().unwrap();
    assert_eq!(outcomes.len(), 3);
    let sus = &outcomes[0]["model"];
    assert_eq!(
        sus["formula"],
        "sus ~ condition + nars_total + age + gender + education + (1 | participant)"
    );
    // The same model as R's case balanced_covariates.
    let (h, want) = read_csv(&fixtures().join("balanced_covariates_anova.csv"));
    let anova = sus["anova"].as_array().unwrap();
    assert_eq!(anova.len(), want.len());
    for (got, want) in anova.iter().zip(&want) {
        assert_eq!(got["term"], want[col(&h, "term")].as_str());
        for key in ["f", "num_df", "den_df", "p"] {
            let w: f64 = want[col(&h, key)].parse().unwrap();
            close(&format!("sus {} {key}", got["term"]), number(&got[key]), w);
        }
    }
    let (h, want) = read_csv(&fixtures().join("balanced_covariates_pairwise.csv"));
    let contrasts = sus["contrasts"].as_array().unwrap();
    for (got, want) in contrasts.iter().zip(&want) {
        assert_eq!(got["contrast"], want[col(&h, "contrast")].as_str());
        close(
            "holm",
            number(&got["p_adjusted"]),
            want[col(&h, "p_holm")].parse().unwrap(),
        );
    }

    // Feedback quality: P01/baseline 1 of 4, P02/nlp 2 of 2.
    let feedback = report["feedback"].as_array().unwrap();
    assert_eq!(feedback.len(), 2);
    assert_eq!(feedback[0]["participant"], "P01");
    assert_eq!(
        (
            number(&feedback[0]["judged"]),
            number(&feedback[0]["disagreeing"])
        ),
        (4.0, 1.0)
    );
    assert_eq!(number(&feedback[0]["share_disagreeing"]), 0.25);
    assert_eq!(number(&feedback[0]["events"]), 5.0);
    assert_eq!(number(&feedback[1]["share_disagreeing"]), 1.0);
    assert_eq!(number(&feedback[1]["speech_events"]), 2.0);

    // Every figure as PNG and SVG, and the HTML shows the PNGs beside it.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for outcome in ["sus", "tlx_raw", "agent_score"] {
        for kind in ["conditions", "qq"] {
            let png = format!("{kind}_mountain_car_{outcome}.png");
            let svg = format!("{kind}_mountain_car_{outcome}.svg");
            let bytes = std::fs::read(out.join(&png)).unwrap();
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png}");
            assert!(bytes.len() > 5_000, "{png} is {} bytes", bytes.len());
            let text = std::fs::read_to_string(out.join(&svg)).unwrap();
            assert!(text.contains("<svg"), "{svg}");
            assert!(
                html.contains(&format!("src=\"{png}\"")),
                "{png} not in the HTML"
            );
            assert!(
                md.contains(&format!("]({png})")),
                "{png} not in the Markdown"
            );
        }
        let svg =
            std::fs::read_to_string(out.join(format!("conditions_mountain_car_{outcome}.svg")))
                .unwrap();
        for condition in ["baseline", "nlp", "nlp_pauses", "pauses"] {
            assert!(svg.contains(condition), "{condition} label missing");
        }
    }
    assert!(
        md.contains("| P01 | baseline | 5 | 0 | 4 | 1 | 0.250 |"),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&data);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn csv_mode_prints_lmertest_numbers_as_json() {
    let csv = fixtures().join("data_unbalanced.csv");
    let run = tamer_lab(&[
        "analyze",
        "--csv",
        csv.to_str().unwrap(),
        "--response",
        "score",
        "--fixed",
        "condition,position,nars_total,gender",
        "--random",
        "participant",
        "--json",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let json: serde_json::Value = serde_json::from_str(&stdout(&run)).unwrap();
    let (h, want) = read_csv(&fixtures().join("unbalanced_covariates_anova.csv"));
    let anova = json["anova"].as_array().unwrap();
    assert_eq!(anova.len(), 4);
    for (got, want) in anova.iter().zip(&want) {
        assert_eq!(got["term"], want[col(&h, "term")].as_str());
        for key in ["f", "num_df", "den_df", "p"] {
            close(key, number(&got[key]), want[col(&h, key)].parse().unwrap());
        }
    }
    let (h, want) = read_csv(&fixtures().join("unbalanced_covariates_pairwise.csv"));
    let contrasts = json["contrasts"].as_array().unwrap();
    assert_eq!(contrasts.len(), 6);
    for (got, want) in contrasts.iter().zip(&want) {
        assert_eq!(got["contrast"], want[col(&h, "contrast")].as_str());
        for (key, wkey) in [
            ("estimate", "estimate"),
            ("df", "df"),
            ("t", "t"),
            ("p", "p"),
            ("p_adjusted", "p_holm"),
        ] {
            close(key, number(&got[key]), want[col(&h, wkey)].parse().unwrap());
        }
    }
}

#[test]
fn csv_mode_fits_interactions_as_r_does() {
    let csv = fixtures().join("data_domains.csv");
    let run = tamer_lab(&[
        "analyze",
        "--csv",
        csv.to_str().unwrap(),
        "--response",
        "sus",
        "--fixed",
        "domain,condition,nars_total,age,race,gender,education,domain:condition",
        "--pairwise",
        "condition",
        "--json",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let json: serde_json::Value = serde_json::from_str(&stdout(&run)).unwrap();
    let (h, want) = read_csv(&fixtures().join("domains_interaction_anova.csv"));
    let (he, effects) = read_csv(&fixtures().join("domains_interaction_effect_sizes.csv"));
    let anova = json["anova"].as_array().unwrap();
    assert_eq!(anova.len(), 8);
    assert_eq!(anova[7]["term"], "domain:condition");
    for ((got, want), effect) in anova.iter().zip(&want).zip(&effects) {
        assert_eq!(got["term"], want[col(&h, "term")].as_str());
        for key in ["f", "num_df", "den_df", "p"] {
            close(key, number(&got[key]), want[col(&h, key)].parse().unwrap());
        }
        for key in ["sum_sq", "mean_sq", "eta2_partial"] {
            close(
                key,
                number(&got[key]),
                effect[col(&he, key)].parse().unwrap(),
            );
        }
    }
    let (h, want) = read_csv(&fixtures().join("domains_interaction_r2.csv"));
    close(
        "R2m",
        number(&json["r_squared"]["marginal"]),
        want[0][col(&h, "r2_marginal")].parse().unwrap(),
    );
    close(
        "R2c",
        number(&json["r_squared"]["conditional"]),
        want[0][col(&h, "r2_conditional")].parse().unwrap(),
    );
    let (h, want) = read_csv(&fixtures().join("domains_interaction_pairwise.csv"));
    for (got, want) in json["contrasts"].as_array().unwrap().iter().zip(&want) {
        assert_eq!(got["contrast"], want[col(&h, "contrast")].as_str());
        close(
            "estimate",
            number(&got["estimate"]),
            want[col(&h, "estimate")].parse().unwrap(),
        );
        close(
            "holm",
            number(&got["p_adjusted"]),
            want[col(&h, "p_holm")].parse().unwrap(),
        );
    }
    assert!(
        json["contrast_method"]
            .as_str()
            .unwrap()
            .contains("averaged with equal weights over the levels of `domain`"),
        "{}",
        json["contrast_method"]
    );
}

#[test]
fn study_report_of_both_domains_tests_the_interaction() {
    let data = scratch("domains-data");
    let out = scratch("domains-report");
    std::fs::copy(
        fixtures().join("data_domains.csv"),
        data.join("outcomes.csv"),
    )
    .unwrap();
    let run = tamer_lab(&[
        "analyze",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = stdout(&run);
    assert!(
        text.contains(
            "mountain_car+reach / sus: condition F(3, 66.00) = 10.744, p = 7.72e-6, partial \
             eta^2 = 0.328; domain:condition F(3, 66.00) = 1.752, p = 0.1650"
        ),
        "{text}"
    );
    assert!(
        text.contains("R^2 marginal 0.361, conditional 0.635"),
        "{text}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["combined"].as_array().unwrap().len(), 3);
    assert_eq!(
        report["covariates"],
        serde_json::json!(["nars_total", "age", "race", "gender", "education"])
    );
    let _ = std::fs::remove_dir_all(&data);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn reference_level_and_tukey_follow_r() {
    let csv = fixtures().join("data_balanced.csv");
    let run = tamer_lab(&[
        "analyze",
        "--csv",
        csv.to_str().unwrap(),
        "--response",
        "sus",
        "--fixed",
        "condition,age,gender",
        "--reference",
        "pauses",
        "--adjust",
        "tukey",
        "--json",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let json: serde_json::Value = serde_json::from_str(&stdout(&run)).unwrap();
    assert_eq!(json["coefficients"][1]["name"], "conditionbaseline");
    let (h, want) = read_csv(&fixtures().join("balanced_reference_pairwise.csv"));
    for (got, want) in json["contrasts"].as_array().unwrap().iter().zip(&want) {
        assert_eq!(got["contrast"], want[col(&h, "contrast")].as_str());
        close(
            "tukey",
            number(&got["p_adjusted"]),
            want[col(&h, "p_tukey")].parse().unwrap(),
        );
    }
}

#[test]
fn boundary_fit_is_reported() {
    let csv = fixtures().join("data_boundary.csv");
    let run = tamer_lab(&[
        "analyze",
        "--csv",
        csv.to_str().unwrap(),
        "--response",
        "tlx",
        "--fixed",
        "condition,age",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("boundary (singular) fit"),
        "{}",
        stderr(&run)
    );
    assert!(
        stdout(&run).contains("**Warning:** boundary (singular) fit"),
        "{}",
        stdout(&run)
    );
}

/// Runs `--csv` on `content` and returns the error message.
fn csv_error(name: &str, content: &str, fixed: &str) -> String {
    let dir = scratch(name);
    let path = dir.join("data.csv");
    std::fs::write(&path, content).unwrap();
    let run = tamer_lab(&[
        "analyze",
        "--csv",
        path.to_str().unwrap(),
        "--response",
        "y",
        "--fixed",
        fixed,
    ]);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!run.status.success(), "{name} should fail");
    stderr(&run)
}

fn small_data(extra_header: &str, extra: impl Fn(usize) -> String) -> String {
    let mut s = format!("participant,condition,age,y{extra_header}\n");
    for p in 0..6 {
        for (c, cond) in ["a", "b", "c"].iter().enumerate() {
            s.push_str(&format!(
                "P{p},{cond},{},{}{}\n",
                20 + p,
                (p * 7 + c * 3) % 11,
                extra(p)
            ));
        }
    }
    s
}

#[test]
fn bad_input_names_the_column_or_term() {
    let ok = small_data("", |_| String::new());
    let e = csv_error("missing", &ok, "condition,weight");
    assert!(
        e.contains("no column `weight`") && e.contains("participant, condition, age, y"),
        "{e}"
    );

    let bad = ok.replacen("P2,a,22,", "P2,a,2x,", 1);
    let e = csv_error("nonnumeric", &bad, "condition,age");
    assert!(
        e.contains("line 8") && e.contains("column `age`") && e.contains("`2x`"),
        "{e}"
    );

    let e = csv_error(
        "single",
        &small_data(",site", |_| ",lab".into()),
        "condition,site",
    );
    assert!(
        e.contains("factor `site` has a single level (`lab`)"),
        "{e}"
    );

    let e = csv_error(
        "singular",
        &small_data(",age2", |p| format!(",{}", 2 * (20 + p))),
        "condition,age,age2",
    );
    assert!(e.contains("singular") && e.contains("term `age2`"), "{e}");

    let dir = scratch("no-export");
    let run = tamer_lab(&[
        "analyze",
        dir.to_str().unwrap(),
        "--out",
        dir.join("r").to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    assert!(stderr(&run).contains("outcomes.csv"), "{}", stderr(&run));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A table of 6 participants x 3 conditions whose response cell is `y(p, c)`.
fn data_with_response(y: impl Fn(usize, usize) -> String) -> String {
    let mut s = "participant,condition,y\n".to_owned();
    for p in 0..6 {
        for (c, cond) in ["a", "b", "c"].iter().enumerate() {
            s.push_str(&format!("P{p},{cond},{}\n", y(p, c)));
        }
    }
    s
}

/// Responses that leave nothing to test are refused with the reason, never turned into an F:
/// an empty column (every row would be dropped), the same answer everywhere (scripted SUS
/// answers once gave F = 2.5e31), and values the model reproduces exactly
/// (participant + condition effects without noise).
#[test]
fn degenerate_responses_are_refused_with_the_reason() {
    let e = csv_error(
        "empty",
        &data_with_response(|_, _| String::new()),
        "condition",
    );
    assert!(
        e.contains("column `y` is empty (blank or NA) in all 18 rows"),
        "{e}"
    );

    let e = csv_error(
        "constant",
        &data_with_response(|_, _| "50".into()),
        "condition",
    );
    assert!(
        e.contains("fits `y` exactly") && e.contains("`y` is 50 in all 18 rows used"),
        "{e}"
    );

    let additive = data_with_response(|p, c| format!("{}", 10 * p + 3 * c));
    let e = csv_error("additive", &additive, "condition");
    assert!(
        e.contains("fits `y` exactly") && e.contains("per-`participant` intercepts"),
        "{e}"
    );
}
