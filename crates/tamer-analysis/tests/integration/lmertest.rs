//! The fits agree with R's lme4 + lmerTest (+ emmeans, pbkrtest, effectsize,
//! performance) on the committed data sets: F, both dfs, p, Sum Sq, Mean Sq and partial
//! eta squared of every Type III test (models with a text covariate of five levels, race,
//! and with the `domain:condition` interaction among them), every coefficient's t test,
//! the variance components, Nakagawa's R squared and the pairwise contrasts (Holm and
//! Tukey) to 1e-4 relative. The reference numbers were written by
//! tests/fixtures/lmer/make_fixtures.R; these tests do not need R.
use std::path::PathBuf;

use tamer_analysis::{Adjust, Design, LmmFit, Method, ModelSpec, Table};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/lmer")
}

fn read(name: &str) -> Table {
    Table::read_csv(&fixtures().join(name)).unwrap()
}

/// `(column name -> value)` access to a fixture row.
fn get(table: &Table, row: usize, column: &str) -> f64 {
    let index = table.column_index(column, "").unwrap();
    table.number(row, index).unwrap()
}

fn text(table: &Table, row: usize, column: &str) -> String {
    let index = table.column_index(column, "").unwrap();
    table.rows[row][index].clone()
}

#[track_caller]
fn close(what: &str, got: f64, want: f64, rel: f64) {
    let scale = want.abs().max(1e-300);
    assert!(
        (got - want).abs() <= rel * scale,
        "{what}: got {got}, R says {want} (relative error {:.2e})",
        (got - want).abs() / scale
    );
}

struct Case {
    name: String,
    fit: LmmFit,
}

fn cases() -> Vec<Case> {
    let cases = read("cases.csv");
    (0..cases.rows.len())
        .map(|r| {
            let name = text(&cases, r, "case");
            let data = read(&text(&cases, r, "data"));
            let reference = text(&cases, r, "reference");
            let spec = ModelSpec {
                response: text(&cases, r, "response"),
                fixed: text(&cases, r, "fixed")
                    .split(';')
                    .map(str::to_owned)
                    .collect(),
                group: "participant".into(),
                factors: vec![],
                references: if reference.is_empty() {
                    vec![]
                } else {
                    vec![("condition".into(), reference)]
                },
            };
            let method = match text(&cases, r, "method").as_str() {
                "ML" => Method::Ml,
                _ => Method::Reml,
            };
            let fit = LmmFit::fit(Design::build(&data, &spec).unwrap(), method).unwrap();
            Case { name, fit }
        })
        .collect()
}

#[test]
fn there_are_balanced_unbalanced_covariate_ml_boundary_race_and_interaction_cases() {
    let names: Vec<String> = cases().into_iter().map(|c| c.name).collect();
    assert_eq!(names.len(), 10, "{names:?}");
    for name in [
        "race_covariates",
        "domains_interaction",
        "domains_unbalanced",
    ] {
        assert!(names.iter().any(|n| n == name), "{names:?}");
    }
}

/// `NA` in a fixture (an ML fit has no Kenward-Roger columns) reads as `None`.
fn maybe(table: &Table, row: usize, column: &str) -> Option<f64> {
    let index = table.column_index(column, "").unwrap();
    (table.rows[row][index] != "NA").then(|| table.number(row, index).unwrap())
}

#[test]
fn sums_of_squares_and_partial_eta_squared_match_lmertest_and_effectsize() {
    for mut case in cases() {
        let want = read(&format!("{}_effect_sizes.csv", case.name));
        let got = case.fit.anova();
        assert_eq!(got.len(), want.rows.len(), "{}", case.name);
        for (r, row) in got.iter().enumerate() {
            assert_eq!(row.term, text(&want, r, "term"));
            let what = |k: &str| format!("{} {} {k}", case.name, row.term);
            close(&what("Sum Sq"), row.sum_sq, get(&want, r, "sum_sq"), 1e-4);
            close(
                &what("Mean Sq"),
                row.mean_sq,
                get(&want, r, "mean_sq"),
                1e-4,
            );
            close(
                &what("partial eta2"),
                row.eta2_partial,
                get(&want, r, "eta2_partial"),
                1e-4,
            );
        }
        if case.fit.method != Method::Reml {
            assert_eq!(maybe(&want, 0, "kr_sum_sq"), None);
            continue;
        }
        case.fit.use_kenward_roger().unwrap();
        for (r, row) in case.fit.anova().iter().enumerate() {
            let what = |k: &str| format!("{} {} KR {k}", case.name, row.term);
            let want_at = |k: &str| maybe(&want, r, k).unwrap();
            close(&what("Sum Sq"), row.sum_sq, want_at("kr_sum_sq"), 1e-4);
            close(&what("Mean Sq"), row.mean_sq, want_at("kr_mean_sq"), 1e-4);
            close(
                &what("partial eta2"),
                row.eta2_partial,
                want_at("kr_eta2_partial"),
                1e-4,
            );
        }
    }
}

#[test]
fn nakagawa_r_squared_matches_performance() {
    for case in cases() {
        let want = read(&format!("{}_r2.csv", case.name));
        let got = case.fit.r_squared();
        let what = |k: &str| format!("{} {k}", case.name);
        close(
            &what("var_fixed"),
            got.var_fixed,
            get(&want, 0, "var_fixed"),
            1e-4,
        );
        close(
            &what("var_residual"),
            got.var_residual,
            get(&want, 0, "var_residual"),
            1e-4,
        );
        if case.fit.boundary {
            // lme4 stops a hair above zero; the fit here is exactly 0.
            assert!(get(&want, 0, "var_random") < 1e-12 * got.var_residual);
            assert_eq!(got.var_random, 0.0);
        } else {
            close(
                &what("var_random"),
                got.var_random,
                get(&want, 0, "var_random"),
                1e-4,
            );
        }
        close(
            &what("R2m"),
            got.marginal,
            get(&want, 0, "r2_marginal"),
            1e-4,
        );
        close(
            &what("R2c"),
            got.conditional,
            get(&want, 0, "r2_conditional"),
            1e-4,
        );
    }
}

#[test]
fn interaction_models_have_rs_terms_and_columns() {
    let case = cases()
        .into_iter()
        .find(|c| c.name == "domains_unbalanced")
        .unwrap();
    let terms: Vec<&str> = case
        .fit
        .design
        .terms
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    // Given as `age:condition`, named and placed as R does: by degree, variables in the
    // order of their main effects.
    assert_eq!(
        terms,
        [
            "domain",
            "condition",
            "nars_total",
            "age",
            "domain:condition",
            "condition:age"
        ]
    );
    let names = &case.fit.design.coef_names;
    assert_eq!(names[7], "domainreach:conditionnlp");
    assert_eq!(names[12], "conditionpauses:age");
    // 9 missing tlx_raw answers dropped, as lme4's na.omit.
    assert_eq!(case.fit.design.rows_dropped, 9);
}

#[test]
fn type_iii_f_tests_match_lmertest() {
    for case in cases() {
        let want = read(&format!("{}_anova.csv", case.name));
        let got = case.fit.anova();
        assert_eq!(got.len(), want.rows.len(), "{}", case.name);
        for (r, row) in got.iter().enumerate() {
            assert_eq!(row.term, text(&want, r, "term"));
            let what = |k: &str| format!("{} {} {k}", case.name, row.term);
            close(&what("F"), row.test.f, get(&want, r, "f"), 1e-4);
            close(
                &what("num df"),
                row.test.num_df,
                get(&want, r, "num_df"),
                1e-12,
            );
            close(
                &what("den df"),
                row.test.den_df,
                get(&want, r, "den_df"),
                1e-4,
            );
            close(&what("p"), row.test.p, get(&want, r, "p"), 1e-4);
        }
    }
}

#[test]
fn coefficient_t_tests_match_lmertest_summary() {
    for case in cases() {
        let want = read(&format!("{}_coef.csv", case.name));
        let got = case.fit.coefficients(0.95);
        assert_eq!(got.len(), want.rows.len(), "{}", case.name);
        for (r, coef) in got.iter().enumerate() {
            assert_eq!(coef.name, text(&want, r, "name"), "{}", case.name);
            let what = |k: &str| format!("{} {} {k}", case.name, coef.name);
            close(
                &what("estimate"),
                coef.test.estimate,
                get(&want, r, "estimate"),
                1e-4,
            );
            close(
                &what("se"),
                coef.test.std_error,
                get(&want, r, "std_error"),
                1e-4,
            );
            close(&what("df"), coef.test.df, get(&want, r, "df"), 1e-4);
            close(&what("t"), coef.test.t, get(&want, r, "t"), 1e-4);
            close(&what("p"), coef.test.p, get(&want, r, "p"), 1e-4);
            assert!(coef.lower < coef.test.estimate && coef.test.estimate < coef.upper);
        }
    }
}

#[test]
fn variance_components_match_lme4() {
    for case in cases() {
        let want = read(&format!("{}_varcomp.csv", case.name));
        let fit = &case.fit;
        let singular = get(&want, 0, "singular") == 1.0;
        assert_eq!(fit.boundary, singular, "{}: boundary flag", case.name);
        close(
            &format!("{} sigma", case.name),
            fit.sigma,
            get(&want, 0, "sigma"),
            1e-4,
        );
        if singular {
            // lme4 stops a hair above zero (about 1e-9 relative); the fit here is exactly 0.
            assert!(get(&want, 0, "sigma_b") < 1e-6 * fit.sigma);
            assert_eq!(fit.sigma_b(), 0.0);
        } else {
            close(
                &format!("{} sigma_b", case.name),
                fit.sigma_b(),
                get(&want, 0, "sigma_b"),
                1e-4,
            );
            close(
                &format!("{} theta", case.name),
                fit.theta,
                get(&want, 0, "theta"),
                1e-4,
            );
        }
        close(
            &format!("{} deviance", case.name),
            fit.deviance,
            get(&want, 0, "deviance"),
            1e-8,
        );
    }
}

#[test]
fn pairwise_contrasts_match_lmertest_and_emmeans() {
    for case in cases() {
        let want = read(&format!("{}_pairwise.csv", case.name));
        let none = case.fit.pairwise("condition", Adjust::None).unwrap();
        let holm = case.fit.pairwise("condition", Adjust::Holm).unwrap();
        let tukey = case.fit.pairwise("condition", Adjust::Tukey).unwrap();
        assert_eq!(none.len(), 6);
        for (r, c) in none.iter().enumerate() {
            assert_eq!(c.contrast, text(&want, r, "contrast"), "{}", case.name);
            let what = |k: &str| format!("{} {} {k}", case.name, c.contrast);
            close(
                &what("estimate"),
                c.test.estimate,
                get(&want, r, "estimate"),
                1e-4,
            );
            close(
                &what("se"),
                c.test.std_error,
                get(&want, r, "std_error"),
                1e-4,
            );
            close(&what("df"), c.test.df, get(&want, r, "df"), 1e-4);
            close(&what("t"), c.test.t, get(&want, r, "t"), 1e-4);
            close(&what("p"), c.test.p, get(&want, r, "p"), 1e-4);
            assert_eq!(c.p_adjusted, c.test.p);
            close(
                &what("holm"),
                holm[r].p_adjusted,
                get(&want, r, "p_holm"),
                1e-4,
            );
            close(
                &what("tukey"),
                tukey[r].p_adjusted,
                get(&want, r, "p_tukey"),
                1e-4,
            );
        }
    }
}

#[test]
fn balanced_design_gives_the_repeated_measures_anova() {
    // 12 participants x 4 conditions, one observation each: F(3, 33) of aov(... +
    // Error(participant/condition)).
    let want = read("balanced_rm_anova.csv");
    let fit = cases()
        .into_iter()
        .find(|c| c.name == "balanced_condition")
        .unwrap()
        .fit;
    let row = &fit.anova()[0];
    assert_eq!(row.term, "condition");
    assert_eq!(get(&want, 0, "num_df"), 3.0);
    assert_eq!(get(&want, 0, "den_df"), 33.0);
    close("F", row.test.f, get(&want, 0, "f"), 1e-6);
    assert_eq!(row.test.num_df, 3.0);
    close("den df", row.test.den_df, 33.0, 1e-6);
    close("p", row.test.p, get(&want, 0, "p"), 1e-6);
}

#[test]
fn kenward_roger_matches_pbkrtest() {
    for mut case in cases() {
        if case.fit.method != Method::Reml {
            assert!(case.fit.use_kenward_roger().is_err(), "KR needs REML");
            continue;
        }
        case.fit.use_kenward_roger().unwrap();
        let want = read(&format!("{}_kr_anova.csv", case.name));
        for (r, row) in case.fit.anova().iter().enumerate() {
            assert_eq!(row.term, text(&want, r, "term"));
            let what = |k: &str| format!("{} {} KR {k}", case.name, row.term);
            close(&what("F"), row.test.f, get(&want, r, "f"), 1e-4);
            close(
                &what("num df"),
                row.test.num_df,
                get(&want, r, "num_df"),
                1e-12,
            );
            close(
                &what("den df"),
                row.test.den_df,
                get(&want, r, "den_df"),
                1e-4,
            );
            close(&what("p"), row.test.p, get(&want, r, "p"), 1e-4);
        }
        let want = read(&format!("{}_kr_pairwise.csv", case.name));
        let got = case.fit.pairwise("condition", Adjust::None).unwrap();
        for (r, c) in got.iter().enumerate() {
            let what = |k: &str| format!("{} {} KR {k}", case.name, c.contrast);
            close(
                &what("se"),
                c.test.std_error,
                get(&want, r, "std_error"),
                1e-4,
            );
            close(&what("df"), c.test.df, get(&want, r, "df"), 1e-4);
            close(&what("p"), c.test.p, get(&want, r, "p"), 1e-4);
        }
    }
}
