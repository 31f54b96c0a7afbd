//! Response-surface statistics checked against their definitions: ANOVA identities,
//! PRESS against explicit leave-one-out refits, adequate precision, model reduction.

use dibble::batch::data::read_dataset;
use dibble::calibrate::design::{box_behnken, Factor};
use dibble::calibrate::rsm::{fit_full_quadratic, Reduction, RsmFit, Term};
use std::path::PathBuf;

fn paper_force_fit() -> RsmFit {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/zeng-2024/table3-bbd.csv");
    let factors: Vec<String> = ["A_coded", "B_coded", "C_coded", "D_coded"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let data = read_dataset(&path, &factors, &["impact_force_N".to_string()]).unwrap();
    let names: Vec<String> = ["A", "B", "C", "D"].iter().map(|s| s.to_string()).collect();
    fit_full_quadratic("impact_force_N", &names, &data.factors, &data.responses[0]).unwrap()
}

fn close(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance * (1.0 + b.abs())
}

#[test]
fn sums_of_squares_add_up() {
    let fit = paper_force_fit();
    let anova = &fit.anova;
    assert!(close(
        anova.model.sum_of_squares + anova.residual.sum_of_squares,
        anova.cor_total.sum_of_squares,
        1e-12
    ));
    let lack = anova.lack_of_fit.as_ref().unwrap();
    let pure = anova.pure_error.as_ref().unwrap();
    assert!(close(
        lack.sum_of_squares + pure.sum_of_squares,
        anova.residual.sum_of_squares,
        1e-12
    ));
    assert_eq!(lack.df + pure.df, anova.residual.df);
    assert_eq!(fit.summary.distinct_points, 25);
    let residual_sum: f64 = fit.residuals.iter().sum();
    assert!(
        residual_sum.abs() < 1e-10,
        "residuals of a model with intercept sum to 0"
    );
}

#[test]
fn partial_sum_of_squares_equals_drop_one_refit() {
    let fit = paper_force_fit();
    for term in [Term::Linear(2), Term::Square(1), Term::Interaction(0, 3)] {
        let others: Vec<Term> = fit.terms().into_iter().filter(|t| *t != term).collect();
        let without = fit.refit(&others).unwrap();
        let increase = without.anova.residual.sum_of_squares - fit.anova.residual.sum_of_squares;
        assert!(close(
            fit.term_row(term).unwrap().sum_of_squares,
            increase,
            1e-9
        ));
    }
}

#[test]
fn press_equals_explicit_leave_one_out() {
    let fit = paper_force_fit();
    let names = fit.factor_names.clone();
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/zeng-2024/table3-bbd.csv");
    let factors: Vec<String> = ["A_coded", "B_coded", "C_coded", "D_coded"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let data = read_dataset(&path, &factors, &["impact_force_N".to_string()]).unwrap();
    let y = &data.responses[0];
    let mut press = 0.0;
    for left_out in 0..y.len() {
        let x: Vec<Vec<f64>> = (0..y.len())
            .filter(|&i| i != left_out)
            .map(|i| data.factors[i].clone())
            .collect();
        let y_rest: Vec<f64> = (0..y.len())
            .filter(|&i| i != left_out)
            .map(|i| y[i])
            .collect();
        let model = fit_full_quadratic("y", &names, &x, &y_rest).unwrap();
        press += (y[left_out] - model.predict(&data.factors[left_out])).powi(2);
    }
    assert!(close(fit.summary.press.unwrap(), press, 1e-9));
    let expected_pred_r2 = 1.0 - press / fit.anova.cor_total.sum_of_squares;
    assert!(close(
        fit.summary.pred_r_squared.unwrap(),
        expected_pred_r2,
        1e-9
    ));
}

#[test]
fn adequate_precision_follows_its_definition() {
    let fit = paper_force_fit();
    let max = fit.fitted.iter().cloned().fold(f64::MIN, f64::max);
    let min = fit.fitted.iter().cloned().fold(f64::MAX, f64::min);
    let p = fit.coefficients.len() as f64;
    let n = fit.fitted.len() as f64;
    let expected = (max - min) / (p * fit.anova.residual.mean_square / n).sqrt();
    assert!(close(fit.summary.adeq_precision.unwrap(), expected, 1e-12));
    let mean_leverage: f64 = fit.leverage.iter().sum::<f64>() / n;
    assert!(
        close(mean_leverage, p / n, 1e-10),
        "trace of the hat matrix is p"
    );
}

#[test]
fn backward_elimination_leaves_only_significant_terms() {
    let fit = paper_force_fit();
    let (reduced, steps) = fit.reduce(Reduction::Backward, 0.05, false).unwrap();
    assert!(!steps.is_empty());
    assert!(reduced
        .anova
        .terms
        .iter()
        .all(|row| row.p_value.unwrap() <= 0.05));
    // The first term removed is the least significant of the full model (AB, p = 0.6895).
    assert_eq!(steps[0].removed, "AB");
}

#[test]
fn hierarchical_reductions_keep_parents_of_interactions() {
    let fit = paper_force_fit();
    let (one_shot, removed) = fit.reduce(Reduction::OneShot, 0.05, true).unwrap();
    assert!(
        one_shot.terms().contains(&Term::Linear(2)),
        "C is needed by AC, BC, CD"
    );
    assert!(removed.iter().all(|s| s.removed != "C"));
    let (backward, _) = fit.reduce(Reduction::Backward, 0.05, true).unwrap();
    for term in backward.terms() {
        for parent in term.parents() {
            assert!(
                backward.terms().contains(&parent),
                "{term:?} without {parent:?}"
            );
        }
    }
}

#[test]
fn design_without_replicates_has_no_lack_of_fit_test() {
    let factors: Vec<Factor> = (0..3)
        .map(|i| Factor::new(format!("x{i}"), 0.0, 1.0))
        .collect();
    let design = box_behnken(&factors, 1).unwrap();
    let x = design.coded_matrix();
    let y: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, r)| r[0] - r[1] * r[2] + 0.01 * (i as f64).sin())
        .collect();
    let names: Vec<String> = (0..3).map(|i| format!("x{i}")).collect();
    let fit = fit_full_quadratic("y", &names, &x, &y).unwrap();
    assert!(fit.anova.pure_error.is_none());
    assert!(fit.anova.lack_of_fit.is_none());
    assert!(fit.anova_text().contains("No replicated design points"));
}

#[test]
fn too_few_runs_is_an_error() {
    let names: Vec<String> = vec!["a".into(), "b".into()];
    let x = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![0.0, 1.0]];
    assert!(fit_full_quadratic("y", &names, &x, &[1.0, 2.0, 3.0]).is_err());
}
