//! Bad ARMAX requests are refused with errors that name the problem (no panics).

mod armax_support;

use armax_support::simulate_trials;
use biodyn::armax::search::{rank, Criterion};
use biodyn::armax::{fit, ArmaxData, ArmaxError, ArmaxModel, ArmaxOptions, Orders};

fn orders(na: usize, nb: usize, nc: usize, nk: usize) -> Orders {
    Orders { na, nb, nc, nk }
}

fn data(len: usize) -> Vec<ArmaxData> {
    let truth = ArmaxModel {
        a: vec![-0.5],
        b: vec![1.0],
        c: vec![0.2],
        nk: 1,
    };
    simulate_trials(&truth, 1, len, 0.1, 1)
}

#[test]
fn trial_shorter_than_the_orders_need() {
    let mut trials = data(200);
    trials.extend(data(8));
    let err = fit(&trials, orders(8, 8, 3, 2), &ArmaxOptions::default()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "trial 1 has 8 samples but orders [8 8 3 2] need at least 10"
    );
}

#[test]
fn more_parameters_than_prediction_errors() {
    // 25 samples, start 9: 16 prediction errors for 19 parameters.
    let err = fit(&data(25), orders(8, 8, 3, 2), &ArmaxOptions::default()).unwrap_err();
    assert_eq!(
        err,
        ArmaxError::TooManyParameters {
            orders: "[8 8 3 2]".into(),
            parameters: 19,
            samples: 16
        }
    );
    assert!(err
        .to_string()
        .contains("19 parameters but the data leave only 16 prediction errors"));
}

#[test]
fn no_trials_no_parameters_and_bad_options() {
    let opts = ArmaxOptions::default();
    assert_eq!(
        fit(&[], orders(1, 1, 1, 1), &opts).unwrap_err(),
        ArmaxError::NoData
    );
    assert!(matches!(
        fit(&data(50), orders(0, 0, 0, 3), &opts),
        Err(ArmaxError::NoParameters { .. })
    ));
    let bad_tol = ArmaxOptions {
        tolerance_percent: f64::NAN,
        ..opts.clone()
    };
    assert!(matches!(
        fit(&data(50), orders(1, 1, 1, 1), &bad_tol),
        Err(ArmaxError::InvalidOption {
            name: "tolerance_percent",
            ..
        })
    ));
    let bad_limit = ArmaxOptions {
        limit_error: -1.0,
        ..opts.clone()
    };
    assert!(matches!(
        fit(&data(50), orders(1, 1, 1, 1), &bad_limit),
        Err(ArmaxError::InvalidOption {
            name: "limit_error",
            ..
        })
    ));
    let early = ArmaxOptions {
        start: Some(1),
        ..opts
    };
    let err = fit(&data(50), orders(2, 1, 1, 1), &early).unwrap_err();
    assert_eq!(
        err.to_string(),
        "start = 1: expected at least max(na, nb + nk - 1, nc) of the orders"
    );
}

#[test]
fn non_finite_samples_and_dead_input() {
    let err = ArmaxData::from_channels(vec![0.0, f64::INFINITY, 1.0], vec![0.0; 3]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "u[1] = inf is not finite: expected finite samples"
    );
    let silent =
        ArmaxData::from_channels(vec![0.0; 100], (0..100).map(|t| (t as f64).sin()).collect())
            .unwrap();
    assert_eq!(
        fit(
            std::slice::from_ref(&silent),
            orders(1, 1, 0, 1),
            &ArmaxOptions::default()
        )
        .unwrap_err(),
        ArmaxError::InputNotExciting { nb: 1 }
    );
    // Without B the same trial is an ARMA problem and fits.
    assert!(fit(&[silent], orders(2, 0, 1, 0), &ArmaxOptions::default()).is_ok());
}

#[test]
fn ranking_needs_comparable_candidates() {
    let trials = data(300);
    let small = fit(&trials, orders(1, 1, 0, 1), &ArmaxOptions::default()).unwrap();
    let big = fit(&trials, orders(3, 1, 0, 1), &ArmaxOptions::default()).unwrap();
    // Different default starts (1 and 3) leave different numbers of prediction errors.
    let err = rank(&[small.clone(), big], Criterion::Bic).unwrap_err();
    assert!(err
        .to_string()
        .contains("candidate 1 (orders [3 1 0 1]) has 297 prediction errors, candidate 0 has 299"));
    assert_eq!(
        rank(&[small], Criterion::HeldOut).unwrap_err().to_string(),
        "candidate 0 (orders [1 1 0 1]) has no held-out loss: call ArmaxFit::with_held_out first"
    );
}
