//! Design generators: run counts and structure of Box–Behnken, central composite and
//! factorial designs, and determinism and stratification of Latin hypercubes.

use dibble::calibrate::design::{
    box_behnken, central_composite, full_factorial, latin_hypercube, CcdAlpha, Factor,
};
use dibble::calibrate::rsm::fit_full_quadratic;
use std::collections::BTreeSet;

fn factors(k: usize) -> Vec<Factor> {
    (0..k)
        .map(|i| Factor::new(format!("X{i}"), 10.0 * i as f64, 10.0 * i as f64 + 4.0))
        .collect()
}

/// Checks the pairwise Box–Behnken structure: every edge run has exactly two coded
/// entries at ±1 and the rest 0, and every pair appears with all four sign combinations.
fn check_pairwise_box_behnken(k: usize, centre_points: usize) {
    let design = box_behnken(&factors(k), centre_points).unwrap();
    let pairs = k * (k - 1) / 2;
    assert_eq!(design.len(), 4 * pairs + centre_points, "k = {k}");
    let mut seen = BTreeSet::new();
    let mut centres = 0;
    for point in &design.points {
        let moving: Vec<usize> = (0..k).filter(|&i| point.coded[i] != 0.0).collect();
        if moving.is_empty() {
            centres += 1;
            continue;
        }
        assert_eq!(moving.len(), 2, "edge run {:?}", point.coded);
        for &i in &moving {
            assert!(point.coded[i] == 1.0 || point.coded[i] == -1.0);
        }
        let signs = (
            moving[0],
            moving[1],
            point.coded[moving[0]] as i32,
            point.coded[moving[1]] as i32,
        );
        assert!(seen.insert(signs), "duplicate edge run {:?}", point.coded);
    }
    assert_eq!(centres, centre_points);
    assert_eq!(seen.len(), 4 * pairs);
    for i in 0..k {
        for j in i + 1..k {
            for si in [-1, 1] {
                for sj in [-1, 1] {
                    assert!(
                        seen.contains(&(i, j, si, sj)),
                        "missing pair {i},{j} {si},{sj}"
                    );
                }
            }
        }
    }
}

#[test]
fn box_behnken_four_factors_has_24_edges_and_5_centres() {
    check_pairwise_box_behnken(4, 5);
    assert_eq!(box_behnken(&factors(4), 5).unwrap().len(), 29);
}

#[test]
fn box_behnken_three_and_five_factors() {
    check_pairwise_box_behnken(3, 3);
    check_pairwise_box_behnken(3, 0);
    check_pairwise_box_behnken(5, 6);
    assert_eq!(box_behnken(&factors(3), 3).unwrap().len(), 15);
    assert_eq!(box_behnken(&factors(5), 6).unwrap().len(), 46);
}

#[test]
fn box_behnken_rejects_two_factors() {
    assert!(box_behnken(&factors(2), 3).is_err());
}

#[test]
fn larger_box_behnken_designs_estimate_the_full_quadratic() {
    for (k, edges) in [(6, 48), (7, 56)] {
        let design = box_behnken(&factors(k), 3).unwrap();
        assert_eq!(design.len(), edges + 3);
        let names: Vec<String> = (0..k).map(|i| format!("X{i}")).collect();
        let x = design.coded_matrix();
        let y: Vec<f64> = x
            .iter()
            .map(|r| r.iter().sum::<f64>() + r[0] * r[0])
            .collect();
        fit_full_quadratic("y", &names, &x, &y).expect("full quadratic must be estimable");
    }
}

#[test]
fn actual_values_follow_unequal_spacing() {
    let friction = Factor::new("B", 0.75, 0.92).with_mid(0.84);
    let mut all = factors(2);
    all.insert(1, friction);
    let design = box_behnken(&all, 1).unwrap();
    for point in &design.points {
        let expected = match point.coded[1] as i32 {
            -1 => 0.75,
            0 => 0.84,
            _ => 0.92,
        };
        assert!((point.actual[1] - expected).abs() < 1e-12);
    }
}

#[test]
fn central_composite_counts_and_alpha() {
    let face = central_composite(&factors(3), CcdAlpha::FaceCentred, 6).unwrap();
    assert_eq!(face.len(), 8 + 6 + 6);
    let rotatable = central_composite(&factors(4), CcdAlpha::Rotatable, 5).unwrap();
    assert_eq!(rotatable.len(), 16 + 8 + 5);
    let largest = rotatable
        .points
        .iter()
        .flat_map(|p| p.coded.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        (largest - 2.0).abs() < 1e-12,
        "rotatable alpha for k = 4 is 2"
    );
}

#[test]
fn full_factorial_enumerates_every_combination() {
    let design = full_factorial(&factors(3), &[2, 3, 4]).unwrap();
    assert_eq!(design.len(), 24);
    let distinct: BTreeSet<Vec<i64>> = design
        .points
        .iter()
        .map(|p| {
            p.coded
                .iter()
                .map(|v| (v * 1000.0).round() as i64)
                .collect()
        })
        .collect();
    assert_eq!(distinct.len(), 24);
    assert!(full_factorial(&factors(2), &[1, 3]).is_err());
}

#[test]
fn latin_hypercube_is_deterministic_per_seed() {
    let a = latin_hypercube(&factors(4), 17, 42).unwrap();
    let b = latin_hypercube(&factors(4), 17, 42).unwrap();
    let c = latin_hypercube(&factors(4), 17, 43).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.coded_matrix(), c.coded_matrix());
}

#[test]
fn latin_hypercube_has_one_point_per_stratum() {
    let runs = 23;
    let design = latin_hypercube(&factors(5), runs, 7).unwrap();
    for factor in 0..5 {
        let mut strata: Vec<usize> = design
            .points
            .iter()
            .map(|p| {
                let unit = (p.coded[factor] + 1.0) / 2.0;
                assert!((0.0..1.0).contains(&unit));
                (unit * runs as f64).floor() as usize
            })
            .collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..runs).collect::<Vec<_>>(), "factor {factor}");
    }
}

#[test]
fn design_csv_has_coded_and_actual_columns() {
    let design = box_behnken(&factors(3), 1).unwrap();
    let text = design.to_csv_string();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "run,X0_coded,X1_coded,X2_coded,X0,X1,X2"
    );
    assert_eq!(lines.next().unwrap(), "1,-1,-1,0,0,10,22");
    assert_eq!(text.lines().count(), 1 + 13);
}
