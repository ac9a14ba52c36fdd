//! `write_report` on an export without `feedback.csv`, with two domains and a
//! covariate that makes one domain's models unfittable: the report must say so for
//! that domain and still fit the other, whose F test equals a direct fit's. The paper's
//! default covariates are used where the export has them (here `nars_total` only) and the
//! others are named as left out. And on an export of the paper's 2 x 4 design with every
//! default covariate (race among them) and `episodes.csv`: the model of both domains
//! reproduces R's `domain * condition` fit, the outcomes come in Fig. 2's order and the
//! learning curves are drawn.
use std::path::{Path, PathBuf};

use tamer_analysis::{
    Design, LmmFit, Method, ModelSpec, ReportOptions, Table, learning_curves, write_report,
};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/lmer")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tamer-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn report_fits_each_domain_and_shows_errors_in_place() {
    let data = Table::read_csv(&fixtures().join("data_unbalanced.csv")).unwrap();
    let dir = scratch("lib");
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
    assert_eq!(
        report.covariates_left_out,
        ["age", "race", "gender", "education"]
    );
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
            && md.contains("no values for them: `age`, `race`, `gender`, `education`"),
        "{md}"
    );
    for file in &report.files {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[track_caller]
fn close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 1e-4 * want.abs().max(1e-300),
        "{what}: got {got}, R says {want}"
    );
}

/// The paper's export: R's data set of both domains as `outcomes.csv`, and an
/// `episodes.csv` of 5 episodes per participant and condition whose return rises with
/// the episode.
fn write_paper_export(dir: &Path) -> Table {
    let data = Table::read_csv(&fixtures().join("data_domains.csv")).unwrap();
    let mut csv = data.columns.join(",") + "\n";
    for row in &data.rows {
        csv.push_str(&(row.join(",") + "\n"));
    }
    std::fs::write(dir.join("outcomes.csv"), csv).unwrap();
    let col = |name: &str| data.column_index(name, "").unwrap();
    let mut episodes = String::from(
        "participant,domain,condition,condition_position,episode,episode_return,steps,\
         training_seconds\n",
    );
    for (i, row) in data.rows.iter().enumerate() {
        for episode in 1..=5 {
            let value = -200.0 + 20.0 * episode as f64 + (i % 7) as f64;
            episodes.push_str(&format!(
                "{},{},{},{},{episode},{value},{},{}\n",
                row[col("participant")],
                row[col("domain")],
                row[col("condition")],
                i % 4 + 1,
                200 - 10 * episode,
                3 * episode
            ));
        }
    }
    std::fs::write(dir.join("episodes.csv"), episodes).unwrap();
    data
}

#[test]
fn report_fits_both_domains_with_the_interaction_and_draws_learning_curves() {
    let dir = scratch("paper");
    let data = write_paper_export(&dir);
    let out = dir.join("report");
    let report = write_report(&dir, &out, &ReportOptions::default()).unwrap();
    assert_eq!(
        report.covariates,
        ["nars_total", "age", "race", "gender", "education"]
    );
    assert!(report.covariates_left_out.is_empty());

    // The model of both domains is R's case domains_interaction.
    assert_eq!(report.combined.len(), 3);
    let sus = &report.combined[0];
    assert_eq!(
        (sus.domain.as_str(), sus.outcome.as_str()),
        ("mountain_car+reach", "sus")
    );
    let model = sus.model.as_ref().unwrap();
    assert_eq!(
        model.formula,
        "sus ~ domain + condition + nars_total + age + race + gender + education + \
         domain:condition + (1 | participant)"
    );
    let want = Table::read_csv(&fixtures().join("domains_interaction_anova.csv")).unwrap();
    let effects =
        Table::read_csv(&fixtures().join("domains_interaction_effect_sizes.csv")).unwrap();
    let r2 = Table::read_csv(&fixtures().join("domains_interaction_r2.csv")).unwrap();
    let get = |t: &Table, r: usize, c: &str| t.number(r, t.column_index(c, "").unwrap()).unwrap();
    assert_eq!(model.anova.len(), want.rows.len());
    for (r, row) in model.anova.iter().enumerate() {
        assert_eq!(row.term, want.rows[r][0]);
        close(&format!("{} F", row.term), row.test.f, get(&want, r, "f"));
        close(
            &format!("{} den df", row.term),
            row.test.den_df,
            get(&want, r, "den_df"),
        );
        close(&format!("{} p", row.term), row.test.p, get(&want, r, "p"));
        close(
            &format!("{} Sum Sq", row.term),
            row.sum_sq,
            get(&effects, r, "sum_sq"),
        );
        close(
            &format!("{} eta2", row.term),
            row.eta2_partial,
            get(&effects, r, "eta2_partial"),
        );
    }
    close("R2m", model.r_squared.marginal, get(&r2, 0, "r2_marginal"));
    close(
        "R2c",
        model.r_squared.conditional,
        get(&r2, 0, "r2_conditional"),
    );
    let method = model.contrast_method.as_deref().unwrap();
    assert!(
        method.contains("averaged with equal weights over the levels of `domain`")
            && method.contains("within this outcome over all domains"),
        "{method}"
    );
    // tlx_raw misses 9 answers: dropped, and said so.
    let tlx = report.combined[1].model.as_ref().unwrap();
    assert_eq!(tlx.n_obs, data.rows.len() - 9);
    assert!(
        tlx.warnings.iter().any(|w| w.contains("9 row(s)")),
        "{:?}",
        tlx.warnings
    );

    // Per domain, the paper's model with race; its contrasts say their family.
    let mc = &report.outcomes[0];
    assert_eq!(
        (mc.domain.as_str(), mc.outcome.as_str()),
        ("mountain_car", "sus")
    );
    let mc = mc.model.as_ref().unwrap();
    assert!(
        mc.anova
            .iter()
            .any(|r| r.term == "race" && r.test.num_df >= 1.0)
    );
    let method = mc.contrast_method.as_deref().unwrap();
    assert!(
        method.contains(
            "Holm-adjusted over the family of the 6 pairwise comparisons of `condition`'s 4 \
             levels within this outcome and domain"
        ),
        "{method}"
    );

    // Fig. 2's order in every section: usability, workload, agent score.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for section in ["mountain_car", "reach", "all domains"] {
        let at: Vec<usize> = ["Usability (SUS)", "Workload (raw NASA-TLX)", "Agent score"]
            .iter()
            .map(|label| md.find(&format!("### {label} — {section}")).unwrap())
            .collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{section}: {at:?}");
    }
    assert!(md.contains("## All domains: domain × condition"), "{md}");
    assert!(md.contains("Domain x condition: F(3, 66)"), "{md}");
    assert!(md.contains("| term | Sum Sq | Mean Sq | num df | den df | F | p | partial eta^2 |"));
    assert!(md.contains("Marginal R^2 = "));

    // Learning curves: one figure per domain, listed, the same numbers as a direct call.
    assert_eq!(report.learning_curves.len(), 2);
    let episodes = Table::read_csv(&dir.join("episodes.csv")).unwrap();
    for curves in &report.learning_curves {
        let direct = learning_curves(&episodes, &curves.domain, &[]).unwrap();
        assert_eq!(curves.curves, direct);
        assert_eq!(curves.curves.len(), 4);
        assert_eq!(curves.curves[0].points.len(), 5);
        let png = format!("learning_curve_{}.png", curves.domain);
        assert_eq!(
            curves.figures,
            [png.clone(), format!("learning_curve_{}.svg", curves.domain)]
        );
        assert!(md.contains(&format!("]({png})")), "{png} not in the report");
        let svg = std::fs::read_to_string(out.join(&curves.figures[1])).unwrap();
        assert!(svg.contains("nlp_pauses"), "legend missing");
    }
    for file in &report.files {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    assert!(report.files.iter().any(|f| f == "qq_all_domains_sus.png"));
    let _ = std::fs::remove_dir_all(&dir);
}
