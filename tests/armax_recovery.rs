//! Recovery of known ARMAX systems from simulated multi-trial data: order selection by BIC over a
//! small grid, coefficients inside their standard errors, transmissibility peak, robust criterion.

mod armax_support;

use armax_support::simulate_trials;
use biodyn::armax::search::{common_start, grid, rank, Criterion};
use biodyn::armax::{fit, ArmaxData, ArmaxFit, ArmaxModel, ArmaxOptions, Orders};

fn systems() -> Vec<(&'static str, ArmaxModel)> {
    vec![
        (
            "ARMAX(2,2,1,1)",
            ArmaxModel {
                a: vec![-1.5, 0.7],
                b: vec![1.0, 0.5],
                c: vec![0.5],
                nk: 1,
            },
        ),
        (
            "ARMAX(2,1,2,0), direct feed-through",
            ArmaxModel {
                a: vec![-0.8, 0.15],
                b: vec![0.6],
                c: vec![-0.4, 0.3],
                nk: 0,
            },
        ),
        (
            "ARX(2,2,0,3)",
            ArmaxModel {
                a: vec![-1.2, 0.5],
                b: vec![0.4, -0.3],
                c: vec![],
                nk: 3,
            },
        ),
    ]
}

#[test]
fn bic_search_returns_the_true_orders_and_covers_the_coefficients() {
    let orders = grid(1..=3, 1..=3, 0..=2, 0..=3);
    let options = ArmaxOptions {
        start: Some(common_start(&orders)),
        ..ArmaxOptions::default()
    };
    let (mut within_2se, mut total) = (0, 0);
    for (seed, (name, truth)) in systems().into_iter().enumerate() {
        let data = simulate_trials(&truth, 3, 1000, 0.3, 100 + seed as u64);
        let fits: Vec<ArmaxFit> = orders
            .iter()
            .map(|&o| fit(&data, o, &options).unwrap())
            .collect();
        let ranking = rank(&fits, Criterion::Bic).unwrap();
        assert_eq!(
            ranking[0].orders,
            truth.orders(),
            "{name}: BIC picked {}",
            ranking[0].orders
        );
        let best = &fits[ranking[0].index];
        let true_theta: Vec<f64> = [truth.a.clone(), truth.b.clone(), truth.c.clone()].concat();
        for (i, ((est, se), t)) in best
            .parameters
            .iter()
            .zip(&best.std_errors)
            .zip(&true_theta)
            .enumerate()
        {
            let z = (est - t) / se;
            println!("{name}: θ[{i}] = {est:.4} ± {se:.4} (true {t}), z = {z:+.2}");
            assert!(z.abs() < 3.0, "{name}: θ[{i}] off by {z} standard errors");
            assert!(
                *se < 0.05,
                "{name}: θ[{i}] standard error {se} too large to mean anything"
            );
            within_2se += usize::from(z.abs() < 2.0);
            total += 1;
        }
        // A 99 % band over 50 lags: a white residual leaves about one lag in two outside.
        let (auto, cross) = (
            best.residuals.autocorrelation_exceedances(),
            best.residuals.cross_correlation_exceedances(),
        );
        assert!(
            auto <= 3 && cross <= 3,
            "{name}: {auto} autocorrelation and {cross} cross-correlation lags outside"
        );
        // The noise variance estimates sigma^2 = 0.09.
        assert!(
            (best.noise_variance - 0.09).abs() < 0.01,
            "{name}: {}",
            best.noise_variance
        );
    }
    // About 95 % should fall within two standard errors; 16 coefficients, allow two outside.
    assert!(
        within_2se + 2 >= total,
        "{within_2se} of {total} within 2 SE"
    );
}

#[test]
fn transmissibility_peak_of_a_resonant_system_is_recovered() {
    // Poles 0.95 e^{±jπ/10} at fs = 62.5 Hz: a resonance near 62.5/20 = 3.1 Hz (seed 003's range).
    let (r, w): (f64, f64) = (0.95, std::f64::consts::PI / 10.0);
    let truth = ArmaxModel {
        a: vec![-2.0 * r * w.cos(), r * r],
        b: vec![0.05, 0.04],
        c: vec![0.4],
        nk: 2,
    };
    let fs = 62.5;
    let data = simulate_trials(&truth, 3, 3750, 0.05, 7);
    let est = fit(&data, truth.orders(), &ArmaxOptions::default()).unwrap();
    let true_peak = truth.bode(fs, 2001).unwrap().peak().unwrap();
    let est_bode = est.model.bode(fs, 2001).unwrap();
    let peak = est_bode.peak().unwrap();
    println!("peak {peak:?} vs true {true_peak:?}");
    assert_eq!(est_bode.freq_hz.last(), Some(&31.25));
    assert!(
        (peak.freq_hz - true_peak.freq_hz).abs() < 0.05,
        "{peak:?} vs {true_peak:?}"
    );
    assert!((peak.magnitude / true_peak.magnitude - 1.0).abs() < 0.05);
    assert!((peak.phase_deg - true_peak.phase_deg).abs() < 5.0);
    // A resonance: the peak is inside the band, well above the static gain.
    assert!(
        peak.freq_hz > 2.5 && peak.freq_hz < 3.5 && peak.magnitude > 2.0 * est_bode.magnitude[0]
    );
}

#[test]
fn robust_criterion_resists_innovation_outliers() {
    // Heavy-tailed innovations (what a robustified criterion is for): every 40th innovation gets a
    // spike of ±8 (27 noise standard deviations), alternating in sign.
    let truth = ArmaxModel {
        a: vec![-1.5, 0.7],
        b: vec![1.0, 0.5],
        c: vec![0.5],
        nk: 1,
    };
    let clean = simulate_trials(&truth, 2, 1500, 0.3, 11);
    let data: Vec<ArmaxData> = clean
        .iter()
        .enumerate()
        .map(|(trial, x)| {
            // Recover the innovations of the clean trial, then add spikes and simulate again.
            let mut e = truth.residuals(x, 0);
            for (t, v) in e.iter_mut().enumerate() {
                if t % 40 == 20 {
                    *v += if (t / 40 + trial) % 2 == 0 { 8.0 } else { -8.0 };
                }
            }
            let y = truth.simulate_with_noise(x.u(), &e).unwrap();
            ArmaxData::from_channels(x.u().to_vec(), y).unwrap()
        })
        .collect();
    let true_theta: Vec<f64> = [truth.a.clone(), truth.b.clone(), truth.c.clone()].concat();
    let error = |f: &ArmaxFit| {
        f.parameters
            .iter()
            .zip(&true_theta)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let quadratic = fit(&data, truth.orders(), &ArmaxOptions::default()).unwrap();
    let robust = fit(
        &data,
        truth.orders(),
        &ArmaxOptions {
            limit_error: 1.6,
            ..ArmaxOptions::default()
        },
    )
    .unwrap();
    println!(
        "parameter error: quadratic {:.4}, robust {:.4}",
        error(&quadratic),
        error(&robust)
    );
    assert!(error(&robust) < 0.5 * error(&quadratic));
}

#[test]
fn trials_are_not_stitched_and_fits_are_deterministic() {
    let truth = ArmaxModel {
        a: vec![-0.8, 0.15],
        b: vec![0.6],
        c: vec![-0.4, 0.3],
        nk: 0,
    };
    let data = simulate_trials(&truth, 3, 400, 0.3, 3);
    let orders = truth.orders();
    let a = fit(&data, orders, &ArmaxOptions::default()).unwrap();
    let b = fit(&data, orders, &ArmaxOptions::default()).unwrap();
    assert_eq!(a, b);
    // Each trial loses its own first max(na, nb + nk - 1, nc) = 2 samples.
    assert_eq!(a.n_samples, 3 * (400 - 2));
    assert_eq!(a.fit_percent_prediction.len(), 3);
    // Concatenating the trials into one would predict across the joins: a different estimate.
    let (u, y): (Vec<f64>, Vec<f64>) = data
        .iter()
        .flat_map(|x| x.u().iter().copied().zip(x.y().iter().copied()))
        .unzip();
    let joined = fit(
        &[ArmaxData::from_channels(u, y).unwrap()],
        orders,
        &ArmaxOptions::default(),
    )
    .unwrap();
    assert_eq!(joined.n_samples, 1200 - 2);
    assert_ne!(joined.parameters, a.parameters);
}

#[test]
fn held_out_ranking_prefers_the_true_orders_over_an_underfit() {
    let truth = ArmaxModel {
        a: vec![-1.5, 0.7],
        b: vec![1.0, 0.5],
        c: vec![0.5],
        nk: 1,
    };
    let train = simulate_trials(&truth, 2, 800, 0.3, 21);
    let test = simulate_trials(&truth, 1, 800, 0.3, 22);
    let candidates = [
        Orders {
            na: 1,
            nb: 1,
            nc: 0,
            nk: 1,
        },
        truth.orders(),
        Orders {
            na: 1,
            nb: 2,
            nc: 1,
            nk: 1,
        },
    ];
    let fits: Vec<ArmaxFit> = candidates
        .iter()
        .map(|&o| {
            fit(&train, o, &ArmaxOptions::default())
                .unwrap()
                .with_held_out(&test)
                .unwrap()
        })
        .collect();
    let ranking = rank(&fits, Criterion::HeldOut).unwrap();
    assert_eq!(ranking[0].orders, truth.orders());
    assert!(ranking.windows(2).all(|w| w[0].score <= w[1].score));
    // Held-out loss of the true model is near the innovation variance.
    assert!(
        (ranking[0].score - 0.09).abs() < 0.015,
        "{}",
        ranking[0].score
    );
}
