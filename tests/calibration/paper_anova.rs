//! Reproduces the response-surface analysis of Zeng et al. (2024), "Establishment of the
//! Interaction Simulation Model between Plug Seedlings and Soil", Agronomy 14, 4:
//! the ANOVA of Tables 5 and 6 from the Box–Behnken results of Table 3, the one-shot
//! reduced models of Formulas (16) and (17), and the predictions at the reported optimum.
//!
//! Expected values are the published figures; each is compared to the precision it is
//! printed with (|computed − printed| ≤ half a unit in the last printed digit).

use dibble::batch::data::read_dataset;
use dibble::calibrate::levels::read_factor_levels;
use dibble::calibrate::rsm::{fit_full_quadratic, Reduction, RsmFit, Term};
use std::path::PathBuf;

fn study_data(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios/zeng-2024")
        .join(file)
}

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// Full quadratic fits of (impact force, matrix loss rate) on the study's Table 3.
fn paper_fits() -> (RsmFit, RsmFit) {
    let dataset = read_dataset(
        &study_data("table3-bbd.csv"),
        &names(&["A_coded", "B_coded", "C_coded", "D_coded"]),
        &names(&["impact_force_N", "matrix_loss_pct"]),
    )
    .expect("Table 3 data must be readable");
    assert_eq!(dataset.factors.len(), 29);
    let factor_names = names(&["A", "B", "C", "D"]);
    let force = fit_full_quadratic(
        "impact_force_N",
        &factor_names,
        &dataset.factors,
        &dataset.responses[0],
    )
    .unwrap();
    let loss = fit_full_quadratic(
        "matrix_loss_pct",
        &factor_names,
        &dataset.factors,
        &dataset.responses[1],
    )
    .unwrap();
    (force, loss)
}

/// `printed` is a figure printed with `decimals` decimals.
fn assert_printed(what: &str, computed: f64, printed: f64, decimals: i32) {
    let half_unit = 0.5 * 10f64.powi(-decimals) + 1e-12;
    assert!(
        (computed - printed).abs() <= half_unit,
        "{what}: computed {computed}, published {printed} (to {decimals} decimals)"
    );
}

/// A published p-value: either "< 0.0001" or a number with some decimals.
#[derive(Clone, Copy)]
enum P {
    Below(f64),
    Printed(f64, i32),
}

fn assert_p(what: &str, computed: Option<f64>, published: P) {
    let computed = computed.unwrap_or_else(|| panic!("{what}: no p-value computed"));
    match published {
        P::Below(bound) => assert!(
            computed < bound,
            "{what}: p = {computed}, published < {bound}"
        ),
        P::Printed(value, decimals) => assert_printed(what, computed, value, decimals),
    }
}

/// One published term row: label, sum of squares (2 decimals), F (2 decimals), p.
type TermRow = (&'static str, Term, f64, f64, P);

fn check_terms(fit: &RsmFit, table: &str, rows: &[TermRow]) {
    assert_eq!(fit.anova.terms.len(), rows.len());
    for &(label, term, ss, f_value, p) in rows {
        let row = fit.term_row(term).unwrap();
        assert_eq!(row.source, label);
        assert_eq!(row.df, 1);
        assert_printed(&format!("{table} {label} SS"), row.sum_of_squares, ss, 2);
        assert_printed(
            &format!("{table} {label} F"),
            row.f_value.unwrap(),
            f_value,
            2,
        );
        assert_p(&format!("{table} {label} p"), row.p_value, p);
    }
}

const A: usize = 0;
const B: usize = 1;
const C: usize = 2;
const D: usize = 3;

#[test]
fn table5_anova_of_impact_force_reproduces() {
    let (force, _) = paper_fits();
    let anova = &force.anova;
    // Table 5, row "Model": 101.57, 14, 7.26, 44.35, < 0.0001.
    assert_printed("T5 model SS", anova.model.sum_of_squares, 101.57, 2);
    assert_eq!(anova.model.df, 14);
    assert_printed("T5 model MS", anova.model.mean_square, 7.26, 2);
    assert_printed("T5 model F", anova.model.f_value.unwrap(), 44.35, 2);
    assert_p("T5 model p", anova.model.p_value, P::Below(1e-4));
    // Table 5, rows A … D².
    check_terms(
        &force,
        "T5",
        &[
            ("A", Term::Linear(A), 4.75, 29.04, P::Below(1e-4)),
            ("B", Term::Linear(B), 8.15, 49.82, P::Below(1e-4)),
            ("C", Term::Linear(C), 0.39, 2.38, P::Printed(0.1455, 4)),
            ("D", Term::Linear(D), 47.20, 288.53, P::Below(1e-4)),
            (
                "AB",
                Term::Interaction(A, B),
                0.03,
                0.17,
                P::Printed(0.6895, 4),
            ),
            ("AC", Term::Interaction(A, C), 4.97, 30.40, P::Below(1e-4)),
            ("AD", Term::Interaction(A, D), 9.99, 61.04, P::Below(1e-4)),
            (
                "BC",
                Term::Interaction(B, C),
                2.53,
                15.45,
                P::Printed(0.0015, 4),
            ),
            (
                "BD",
                Term::Interaction(B, D),
                0.92,
                5.63,
                P::Printed(0.0325, 4),
            ),
            (
                "CD",
                Term::Interaction(C, D),
                2.10,
                12.85,
                P::Printed(0.003, 3),
            ),
            ("A²", Term::Square(A), 4.64, 28.37, P::Printed(0.0001, 4)),
            ("B²", Term::Square(B), 0.30, 1.80, P::Printed(0.2005, 4)),
            ("C²", Term::Square(C), 0.51, 3.12, P::Printed(0.0992, 4)),
            ("D²", Term::Square(D), 15.43, 94.29, P::Below(1e-4)),
        ],
    );
    // Table 5, rows "Residual" 2.29 / 14 / 0.16, "Lack-of-Fit" 1.19 / 10 / 0.12 / 0.43 /
    // 0.8717, "Pure Error" 1.10 / 4 / 0.28, "Cor Total" 103.86 / 28.
    assert_printed("T5 residual SS", anova.residual.sum_of_squares, 2.29, 2);
    assert_eq!(anova.residual.df, 14);
    assert_printed("T5 residual MS", anova.residual.mean_square, 0.16, 2);
    let lack = anova.lack_of_fit.as_ref().unwrap();
    assert_printed("T5 lack of fit SS", lack.sum_of_squares, 1.19, 2);
    assert_eq!(lack.df, 10);
    assert_printed("T5 lack of fit MS", lack.mean_square, 0.12, 2);
    assert_printed("T5 lack of fit F", lack.f_value.unwrap(), 0.43, 2);
    assert_p("T5 lack of fit p", lack.p_value, P::Printed(0.8717, 4));
    let pure = anova.pure_error.as_ref().unwrap();
    assert_printed("T5 pure error SS", pure.sum_of_squares, 1.10, 2);
    assert_eq!(pure.df, 4);
    assert_printed("T5 pure error MS", pure.mean_square, 0.28, 2);
    assert_printed("T5 cor total SS", anova.cor_total.sum_of_squares, 103.86, 2);
    assert_eq!(anova.cor_total.df, 28);
    // Table 5 "R2" and section 3.2: R² = 0.9779, Adj-R² = 0.9559.
    assert_printed("T5 R²", force.summary.r_squared, 0.9779, 4);
    assert_printed("T5 adj R²", force.summary.adj_r_squared.unwrap(), 0.9559, 4);
}

#[test]
fn table6_anova_of_matrix_loss_reproduces() {
    let (_, loss) = paper_fits();
    let anova = &loss.anova;
    // Table 6, row "Model": 66.72, 14, 4.77, 21.43, < 0.0001.
    assert_printed("T6 model SS", anova.model.sum_of_squares, 66.72, 2);
    assert_eq!(anova.model.df, 14);
    assert_printed("T6 model MS", anova.model.mean_square, 4.77, 2);
    assert_printed("T6 model F", anova.model.f_value.unwrap(), 21.43, 2);
    assert_p("T6 model p", anova.model.p_value, P::Below(1e-4));
    // Table 6, rows A … D².
    check_terms(
        &loss,
        "T6",
        &[
            ("A", Term::Linear(A), 1.67, 7.52, P::Printed(0.0159, 4)),
            ("B", Term::Linear(B), 7.62, 34.24, P::Below(1e-4)),
            ("C", Term::Linear(C), 0.82, 3.69, P::Printed(0.0752, 4)),
            ("D", Term::Linear(D), 30.78, 138.41, P::Below(1e-4)),
            (
                "AB",
                Term::Interaction(A, B),
                0.12,
                0.55,
                P::Printed(0.4703, 4),
            ),
            (
                "AC",
                Term::Interaction(A, C),
                3.92,
                17.63,
                P::Printed(0.0009, 4),
            ),
            (
                "AD",
                Term::Interaction(A, D),
                1.35,
                6.05,
                P::Printed(0.0275, 4),
            ),
            (
                "BC",
                Term::Interaction(B, C),
                2.37,
                10.66,
                P::Printed(0.0056, 4),
            ),
            (
                "BD",
                Term::Interaction(B, D),
                0.21,
                0.95,
                P::Printed(0.3459, 4),
            ),
            (
                "CD",
                Term::Interaction(C, D),
                1.59,
                7.14,
                P::Printed(0.0182, 4),
            ),
            ("A²", Term::Square(A), 3.39, 15.23, P::Printed(0.0016, 4)),
            ("B²", Term::Square(B), 1.12, 5.03, P::Printed(0.0417, 4)),
            ("C²", Term::Square(C), 0.38, 1.71, P::Printed(0.2117, 4)),
            ("D²", Term::Square(D), 12.36, 55.55, P::Below(1e-4)),
        ],
    );
    // Table 6, rows "Residual" 3.11 / 14 / 0.22, "Lack-of-Fit" 2.86 / 10 / 0.29 / 4.41 /
    // 0.0826, "Pure Error" 0.26 / 4 / 0.065, "Cor Total" 69.83 / 28.
    assert_printed("T6 residual SS", anova.residual.sum_of_squares, 3.11, 2);
    assert_eq!(anova.residual.df, 14);
    assert_printed("T6 residual MS", anova.residual.mean_square, 0.22, 2);
    let lack = anova.lack_of_fit.as_ref().unwrap();
    assert_printed("T6 lack of fit SS", lack.sum_of_squares, 2.86, 2);
    assert_eq!(lack.df, 10);
    assert_printed("T6 lack of fit MS", lack.mean_square, 0.29, 2);
    assert_printed("T6 lack of fit F", lack.f_value.unwrap(), 4.41, 2);
    assert_p("T6 lack of fit p", lack.p_value, P::Printed(0.0826, 4));
    let pure = anova.pure_error.as_ref().unwrap();
    assert_printed("T6 pure error SS", pure.sum_of_squares, 0.26, 2);
    assert_eq!(pure.df, 4);
    assert_printed("T6 pure error MS", pure.mean_square, 0.065, 3);
    assert_printed("T6 cor total SS", anova.cor_total.sum_of_squares, 69.83, 2);
    assert_eq!(anova.cor_total.df, 28);
    // Table 6 "R2" and section 3.2: R² = 0.9554, Adj-R² = 0.9108.
    assert_printed("T6 R²", loss.summary.r_squared, 0.9554, 4);
    assert_printed("T6 adj R²", loss.summary.adj_r_squared.unwrap(), 0.9108, 4);
}

/// Coefficients of a reduced model compared with a published formula within 0.01.
fn check_formula(fit: &RsmFit, formula: &str, published: &[(Term, f64)]) {
    assert_eq!(
        fit.coefficients.len(),
        published.len(),
        "{formula}: terms {:?}",
        fit.terms()
    );
    for &(term, value) in published {
        let computed = fit.coefficient(term);
        assert!(
            (computed - value).abs() <= 0.01,
            "{formula} {term:?}: computed {computed}, published {value}"
        );
    }
}

// Formula (16): F = 4.69 − 0.63A − 0.82B − 1.98D − 1.12AC + 1.58AD + 0.79BC + 0.48BD
// + 0.73CD + 0.86A² + 1.55D² (the signs are lost in the stored text; they follow from
// the full-model coefficients and Table 5).
const FORMULA_16: [(Term, f64); 11] = [
    (Term::Intercept, 4.69),
    (Term::Linear(A), -0.63),
    (Term::Linear(B), -0.82),
    (Term::Linear(D), -1.98),
    (Term::Interaction(A, C), -1.12),
    (Term::Interaction(A, D), 1.58),
    (Term::Interaction(B, C), 0.79),
    (Term::Interaction(B, D), 0.48),
    (Term::Interaction(C, D), 0.73),
    (Term::Square(A), 0.86),
    (Term::Square(D), 1.55),
];

// Formula (17): P1 = 2.55 − 0.37A − 0.80B − 1.60D − 0.99AC + 0.58AD + 0.77BC + 0.63CD
// + 0.77A² + 0.46B² + 1.43D².
const FORMULA_17: [(Term, f64); 11] = [
    (Term::Intercept, 2.55),
    (Term::Linear(A), -0.37),
    (Term::Linear(B), -0.80),
    (Term::Linear(D), -1.60),
    (Term::Interaction(A, C), -0.99),
    (Term::Interaction(A, D), 0.58),
    (Term::Interaction(B, C), 0.77),
    (Term::Interaction(C, D), 0.63),
    (Term::Square(A), 0.77),
    (Term::Square(B), 0.46),
    (Term::Square(D), 1.43),
];

#[test]
fn one_shot_reduction_reproduces_formulas_16_and_17() {
    let (force, loss) = paper_fits();
    // The study kept AC, BC, CD without C: the reduction is not hierarchical.
    let (force_reduced, force_removed) = force.reduce(Reduction::OneShot, 0.05, false).unwrap();
    let removed: Vec<&str> = force_removed.iter().map(|s| s.removed.as_str()).collect();
    assert_eq!(removed, ["C", "AB", "B²", "C²"]);
    check_formula(&force_reduced, "Formula (16)", &FORMULA_16);

    let (loss_reduced, loss_removed) = loss.reduce(Reduction::OneShot, 0.05, false).unwrap();
    let removed: Vec<&str> = loss_removed.iter().map(|s| s.removed.as_str()).collect();
    assert_eq!(removed, ["C", "AB", "BD", "C²"]);
    check_formula(&loss_reduced, "Formula (17)", &FORMULA_17);
}

fn formula_value(formula: &[(Term, f64)], coded: &[f64]) -> f64 {
    formula.iter().map(|(t, b)| b * t.value(coded)).sum()
}

#[test]
fn reported_optimum_predicts_the_measured_targets() {
    let (force, loss) = paper_fits();
    let (force_reduced, _) = force.reduce(Reduction::OneShot, 0.05, false).unwrap();
    let (loss_reduced, _) = loss.reduce(Reduction::OneShot, 0.05, false).unwrap();
    let levels = read_factor_levels(&study_data("factor-levels.csv")).unwrap();
    assert_eq!(levels.len(), 4);
    // Section 3.3: restitution 0.31, static friction 0.88, rolling friction 0.35,
    // surface energy 1.07 J/m²; targets 7.87 N and 5.02 %.
    let optimum_actual = [0.31, 0.88, 0.35, 1.07];
    let coded: Vec<f64> = levels
        .iter()
        .zip(optimum_actual)
        .map(|(l, value)| l.factor.to_coded(value))
        .collect();
    // Static friction is unequally spaced (0.75 / 0.84 / 0.92): 0.88 codes to 0.5.
    assert!((coded[1] - 0.5).abs() < 1e-12);
    let within_one_percent = |what: &str, value: f64, target: f64| {
        assert!(
            ((value - target) / target).abs() < 0.01,
            "{what}: {value} vs {target}"
        );
    };
    // With the design's own coding (B = 0.5) the refitted models give 7.886 N (+0.20 %)
    // and 5.021 % (+0.02 %); the rounded Formulas (16) and (17) give 7.885 N (+0.19 %)
    // and 5.018 % (−0.03 %). A single linear coding of B, (0.88 − 0.835)/0.085 = 0.529,
    // would give 7.826 N (−0.56 %) and 4.989 % (−0.62 %), also within 1 %.
    within_one_percent("refitted F", force_reduced.predict(&coded), 7.87);
    within_one_percent("refitted P1", loss_reduced.predict(&coded), 5.02);
    within_one_percent("Formula (16)", formula_value(&FORMULA_16, &coded), 7.87);
    within_one_percent("Formula (17)", formula_value(&FORMULA_17, &coded), 5.02);
}
