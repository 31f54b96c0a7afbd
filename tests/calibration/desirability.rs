//! Desirability optimiser and feasible set on synthetic surfaces with known answers.

use dibble::calibrate::desirability::{
    feasible_set, maximise_desirability, Determination, FeasibleOptions, FnSurface, Goal,
    OptimizerOptions, ResponseGoal, ResponseSurface, SearchBox, TargetBand,
};

#[test]
fn maximising_a_quadratic_finds_its_peak() {
    let hill = FnSurface(|x: &[f64]| {
        3.0 - (x[0] - 0.3).powi(2) - 2.0 * (x[1] + 0.5).powi(2) - 0.5 * (x[2] - 0.1).powi(2)
    });
    let goals = [ResponseGoal {
        name: "y".into(),
        goal: Goal::Maximize {
            low: 0.0,
            high: 3.0,
            exponent: 1.0,
        },
        importance: 1.0,
    }];
    let surfaces: [&dyn ResponseSurface; 1] = [&hill];
    let optimum = maximise_desirability(
        &surfaces,
        &goals,
        &SearchBox::coded(3),
        &OptimizerOptions::default(),
    )
    .unwrap();
    for (found, expected) in optimum.coded.iter().zip([0.3, -0.5, 0.1]) {
        assert!((found - expected).abs() < 1e-3, "{:?}", optimum.coded);
    }
    assert!((optimum.overall - 1.0).abs() < 1e-6);
}

#[test]
fn two_targets_two_factors_meet_at_the_unique_solution() {
    let first = FnSurface(|x: &[f64]| x[0] + 0.5 * x[1]);
    let second = FnSurface(|x: &[f64]| x[0] - x[1] + 0.2 * x[0] * x[0]);
    // x = (0.2, 0.4) gives 0.4 and −0.192.
    let goals = [
        ResponseGoal {
            name: "first".into(),
            goal: Goal::target_within(0.4, 0.5),
            importance: 1.0,
        },
        ResponseGoal {
            name: "second".into(),
            goal: Goal::target_within(-0.192, 0.5),
            importance: 1.0,
        },
    ];
    let surfaces: [&dyn ResponseSurface; 2] = [&first, &second];
    let optimum = maximise_desirability(
        &surfaces,
        &goals,
        &SearchBox::coded(2),
        &OptimizerOptions::default(),
    )
    .unwrap();
    assert!((optimum.coded[0] - 0.2).abs() < 1e-3, "{:?}", optimum.coded);
    assert!((optimum.coded[1] - 0.4).abs() < 1e-3, "{:?}", optimum.coded);
    assert!(optimum.overall > 0.999);
}

#[test]
fn optimiser_finds_targets_outside_a_zero_desirability_plateau() {
    // The band is narrow and far from the box centre: most of the box has D = 0.
    let ridge = FnSurface(|x: &[f64]| x[0] + x[1]);
    let goals = [ResponseGoal {
        name: "y".into(),
        goal: Goal::target_within(1.9, 0.01),
        importance: 1.0,
    }];
    let surfaces: [&dyn ResponseSurface; 1] = [&ridge];
    let options = OptimizerOptions {
        screen_points: 20,
        starts: 2,
        ..OptimizerOptions::default()
    };
    let optimum = maximise_desirability(&surfaces, &goals, &SearchBox::coded(2), &options).unwrap();
    assert!(optimum.overall > 0.99, "{optimum:?}");
}

#[test]
fn feasible_set_of_an_underdetermined_problem_spans_the_true_manifold() {
    // Two responses of four factors: the targets fix x0 as a function of x2, and x1 as a
    // function of x0 and x3, while x2 and x3 are free.
    //   y0 = x0 + 0.3·x2²      target 0.3  → x0 = 0.3 − 0.3·x2² ∈ [0, 0.3]
    //   y1 = x1 + 0.2·x0·x3    target 0.1  → x1 = 0.1 − 0.2·x0·x3 ∈ [0.04, 0.16]
    let y0 = FnSurface(|x: &[f64]| x[0] + 0.3 * x[2] * x[2]);
    let y1 = FnSurface(|x: &[f64]| x[1] + 0.2 * x[0] * x[3]);
    let tolerance = 0.01;
    let targets = [
        TargetBand {
            name: "y0".into(),
            value: 0.3,
            tolerance,
        },
        TargetBand {
            name: "y1".into(),
            value: 0.1,
            tolerance,
        },
    ];
    let surfaces: [&dyn ResponseSurface; 2] = [&y0, &y1];
    let names: Vec<String> = (0..4).map(|i| format!("x{i}")).collect();
    let set = feasible_set(
        &surfaces,
        &targets,
        &names,
        &SearchBox::coded(4),
        &FeasibleOptions::default(),
    )
    .unwrap();
    assert!(
        set.points.len() > set.tried / 2,
        "{} of {}",
        set.points.len(),
        set.tried
    );
    for point in &set.points {
        assert!((y0.predict(point) - 0.3).abs() <= tolerance);
        assert!((y1.predict(point) - 0.1).abs() <= tolerance);
        assert!(point.iter().all(|v| (-1.0..=1.0).contains(v)));
    }
    // Extents of the true manifold, widened by what the tolerance band allows.
    let true_ranges = [(0.0, 0.3), (0.04, 0.16), (-1.0, 1.0), (-1.0, 1.0)];
    let slack = 0.03;
    for (extent, (low, high)) in set.extents.iter().zip(true_ranges) {
        assert!(
            extent.coded_min <= low + slack && extent.coded_min >= low - slack,
            "{extent:?}"
        );
        assert!(
            extent.coded_max >= high - slack && extent.coded_max <= high + slack,
            "{extent:?}"
        );
    }
    let verdicts: Vec<Determination> = set.extents.iter().map(|e| e.determination).collect();
    assert_eq!(
        verdicts,
        [
            Determination::Determined,
            Determination::Determined,
            Determination::NotDetermined,
            Determination::NotDetermined
        ]
    );
}

#[test]
fn unreachable_targets_give_no_feasible_point() {
    let flat = FnSurface(|x: &[f64]| x[0] * 0.1);
    let targets = [TargetBand {
        name: "y".into(),
        value: 5.0,
        tolerance: 0.1,
    }];
    let surfaces: [&dyn ResponseSurface; 1] = [&flat];
    let options = FeasibleOptions {
        samples: 50,
        ..FeasibleOptions::default()
    };
    let set = feasible_set(
        &surfaces,
        &targets,
        &["x".to_string()],
        &SearchBox::coded(1),
        &options,
    )
    .unwrap();
    assert!(set.points.is_empty());
    assert_eq!(set.extents[0].determination, Determination::NoFeasiblePoint);
}
