//! `write_report` on an export without `feedback.csv`, with two domains and a
//! covariate that makes one domain's models unfittable: the report must say so for
//! that domain and still fit the other, whose F test equals a direct fit's. The paper's
//! default covariates are used where the export has them (here `nars_total` only) and the
//! others are named as left out.
use std::path::PathBuf;

use tamer_analysis::{Design, LmmFit, Method, ModelSpec, ReportOptions, Table, write_report};

#[test]
fn report_fits_each_domain_and_shows_errors_in_place() {
    let fixtures = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/lmer");
    let data = Table::read_csv(&fixtures.join("data_unbalanced.csv")).unwrap();
    let dir = std::env::temp_dir().join(format!("tamer-report-lib-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv =
        String::from("participant,domain,condition,sus,tlx_raw,agent_score,nars_total,site\n");
    let col = |name: &str| data.column_index(name, "").unwrap();
    for row in &data.rows {
        let score = &row[col("score")];
        csv.push_str(&format!(
            "{},mountain_car,{},{score},{score},{score},{},lab\n",
            row[col("participant")],
            row[col("condition")],
            row[col("nars_total")]
        ));
    }
    // A second domain with one participant only: no random intercept can be fitted.
    csv.push_str("R01,reach,baseline,50,40,-200,35,lab\nR01,reach,nlp,45,42,-210,35,lab\n");
    std::fs::write(dir.join("outcomes.csv"), csv).unwrap();

    let out = dir.join("report");
    let report = write_report(&dir, &out, &ReportOptions::default()).unwrap();
    assert_eq!(report.covariates, ["nars_total"]);
    assert_eq!(report.covariates_left_out, ["age", "gender", "education"]);
    assert_eq!(report.outcomes.len(), 6);
    assert!(report.feedback.is_empty());

    let spec = ModelSpec {
        response: "score".into(),
        fixed: vec!["condition".into(), "nars_total".into()],
        group: "participant".into(),
        factors: vec![],
        references: vec![],
    };
    let direct = LmmFit::fit(Design::build(&data, &spec).unwrap(), Method::Reml).unwrap();
    let want = &direct.anova()[0];
    let mc = report
        .outcomes
        .iter()
        .find(|o| o.domain == "mountain_car")
        .unwrap();
    let got = &mc.model.as_ref().unwrap().anova[0];
    assert_eq!(got.term, "condition");
    assert_eq!(got.test, want.test);

    let reach = report
        .outcomes
        .iter()
        .find(|o| o.domain == "reach")
        .unwrap();
    let error = reach.error.as_ref().unwrap();
    assert!(
        error.contains("random intercept needs at least 2 groups"),
        "{error}"
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("**Not fitted:**"), "{md}");
    assert!(md.contains("no `feedback.csv`"));
    assert!(
        md.contains("Covariates beside condition: `nars_total`.")
            && md.contains("no values for them: `age`, `gender`, `education`"),
        "{md}"
    );
    for file in &report.files {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
