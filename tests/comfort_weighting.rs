//! The frequency weightings against the standards' published weighting
//! factors and ISO 8041-1's tolerances.
//!
//! Sources of the values below:
//! - ISO 8041-1:2017 Annex B, Tables B.1–B.8: design-goal weighting factors
//!   at the exact one-third-octave centres 10^(n/10) Hz, 4 significant
//!   figures, as transcribed in the public repository jmrplens/phonometry,
//!   tests/reference_data/vibration.py (`ISO8041_1_ANNEX_B_FACTORS`).
//! - ISO 8041-1:2017 Table 1: Wc and Wd at the reference frequency 100 rad/s
//!   (same source).
//! - ISO 8041-1:2017 Tables 4 and 5: tolerance transition frequencies
//!   ft1..ft4 and the magnitude tolerances per region (same source).
//! - ISO 2631-1:1997 Table 3: Wk and Wd factors x 1000 at the nominal
//!   one-third-octave frequencies, 3 significant figures, as quoted in public
//!   Python code (weight tables of ride-comfort scripts found by search).

use biodyn::comfort::{ComfortError, Weighting};

/// ISO 8041-1:2017 Annex B factors: (weighting, first band number n, factors
/// for n, n+1, ...).
const ANNEX_B: &[(Weighting, i32, &[f64])] = &[
    (
        Weighting::Wb,
        -10,
        &[
            0.02494, 0.03941, 0.06198, 0.09645, 0.1464, 0.2113, 0.28, 0.3347, 0.3666, 0.3808,
            0.3853, 0.3864, 0.3916, 0.4168, 0.496, 0.6653, 0.885, 1.026, 1.054, 1.026, 0.9745,
            0.9042, 0.8144, 0.7088, 0.5973, 0.4906, 0.395, 0.3118, 0.2389, 0.1734, 0.1154, 0.06929,
            0.03818, 0.01999, 0.0102, 0.005154, 0.002591,
        ],
    ),
    (
        Weighting::Wc,
        -10,
        &[
            0.06238, 0.09858, 0.1551, 0.2415, 0.3669, 0.5302, 0.7042, 0.8442, 0.9292, 0.9716,
            0.991, 1.0, 1.006, 1.012, 1.017, 1.023, 1.024, 1.013, 0.9739, 0.8941, 0.7762, 0.6425,
            0.5166, 0.4098, 0.3236, 0.2549, 0.2002, 0.1557, 0.1182, 0.08538, 0.05665, 0.03394,
            0.01868, 0.009772, 0.004987, 0.002518, 0.001266,
        ],
    ),
    (
        Weighting::Wd,
        -10,
        &[
            0.06242, 0.09867, 0.1553, 0.242, 0.3682, 0.533, 0.7097, 0.854, 0.9443, 0.9914, 1.011,
            1.007, 0.9707, 0.8913, 0.7733, 0.6398, 0.5143, 0.4081, 0.3226, 0.255, 0.2017, 0.1597,
            0.1266, 0.1004, 0.07958, 0.06299, 0.04965, 0.03872, 0.02946, 0.0213, 0.01414, 0.008478,
            0.004668, 0.002442, 0.001246, 0.0006293, 0.0003164,
        ],
    ),
    (
        Weighting::We,
        -10,
        &[
            0.06252, 0.09893, 0.156, 0.2435, 0.3715, 0.5394, 0.7198, 0.8635, 0.9389, 0.9423,
            0.8798, 0.7683, 0.6372, 0.5127, 0.407, 0.3218, 0.2543, 0.2012, 0.1594, 0.1263, 0.1002,
            0.07954, 0.06314, 0.05011, 0.03975, 0.03147, 0.02481, 0.01935, 0.01473, 0.01065,
            0.007071, 0.004239, 0.002334, 0.001221, 0.0006232, 0.0003147, 0.0001582,
        ],
    ),
    (
        Weighting::Wf,
        -17,
        &[
            0.02407, 0.03803, 0.06021, 0.09619, 0.1575, 0.2675, 0.4537, 0.6951, 0.9, 1.004, 0.9928,
            0.8501, 0.6149, 0.3884, 0.2225, 0.1157, 0.05434, 0.02352, 0.009705, 0.003916, 0.001566,
        ],
    ),
    (
        Weighting::Wj,
        -10,
        &[
            0.03099, 0.04897, 0.07703, 0.1199, 0.1821, 0.263, 0.3489, 0.4176, 0.4585, 0.4776,
            0.4844, 0.4851, 0.4832, 0.4819, 0.4889, 0.5246, 0.6251, 0.7948, 0.947, 1.016, 1.03,
            1.026, 1.019, 1.012, 1.006, 1.0, 0.9911, 0.972, 0.9304, 0.8465, 0.7075, 0.5338, 0.37,
            0.2437, 0.1565, 0.09951, 0.06297,
        ],
    ),
    (
        Weighting::Wk,
        -10,
        &[
            0.03121, 0.04931, 0.07756, 0.1207, 0.1832, 0.2644, 0.3504, 0.4188, 0.4588, 0.4767,
            0.4825, 0.4846, 0.4935, 0.5308, 0.6335, 0.8071, 0.9648, 1.039, 1.054, 1.037, 0.9884,
            0.8989, 0.7743, 0.6373, 0.5103, 0.4031, 0.316, 0.2451, 0.1857, 0.1339, 0.08873,
            0.05311, 0.02922, 0.01528, 0.007795, 0.003935, 0.001978,
        ],
    ),
];

/// ISO 2631-1:1997 Table 3 nominal frequencies 0.5 .. 80 Hz.
const NOMINAL: [f64; 23] = [
    0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0,
    25.0, 31.5, 40.0, 50.0, 63.0, 80.0,
];
/// ISO 2631-1:1997 Table 3, Wk x 1000 at `NOMINAL`.
const TABLE3_WK: [f64; 23] = [
    418.0, 459.0, 477.0, 482.0, 484.0, 494.0, 531.0, 631.0, 804.0, 967.0, 1039.0, 1054.0, 1036.0,
    988.0, 902.0, 768.0, 636.0, 513.0, 405.0, 314.0, 246.0, 186.0, 132.0,
];
/// ISO 2631-1:1997 Table 3, Wd x 1000 at `NOMINAL[3..]` (1 .. 80 Hz).
const TABLE3_WD: [f64; 20] = [
    1011.0, 1008.0, 968.0, 890.0, 776.0, 642.0, 512.0, 409.0, 323.0, 253.0, 212.0, 161.0, 125.0,
    100.0, 80.0, 63.2, 49.4, 38.8, 29.5, 21.1,
];

/// Half a unit in the last of `figures` significant figures of `v`.
fn half_unit(v: f64, figures: i32) -> f64 {
    0.5 * 10f64.powi(v.abs().log10().floor() as i32 - figures + 1)
}

#[test]
fn analog_weightings_reproduce_iso_8041_annex_b_to_its_printed_figures() {
    for (w, n0, factors) in ANNEX_B {
        for (i, &table) in factors.iter().enumerate() {
            let f = 10f64.powf((n0 + i as i32) as f64 / 10.0);
            let got = w.analog_magnitude(f);
            // The table prints 4 significant figures (0.28 is 0.2800).
            let tol = half_unit(table, 4) * 1.001;
            assert!(
                (got - table).abs() <= tol,
                "{w} at {f:.4} Hz: {got:.6} vs Annex B {table} (tolerance {tol:e})"
            );
        }
    }
}

#[test]
fn reference_frequency_factors_are_iso_8041_table_1() {
    let f_ref = 100.0 / (2.0 * std::f64::consts::PI);
    for (w, table) in [(Weighting::Wc, 0.5145), (Weighting::Wd, 0.1261)] {
        let got = w.analog_magnitude(f_ref);
        assert!((got - table).abs() <= half_unit(table, 4), "{w}: {got}");
    }
}

#[test]
fn wk_and_wd_reproduce_iso_2631_1_table_3_at_nominal_frequencies() {
    let check = |w: Weighting, freqs: &[f64], table: &[f64]| {
        for (&f, &t) in freqs.iter().zip(table) {
            if w == Weighting::Wd && f == 10.0 {
                // The quoted table's 212 is 5 % off the parameters' 201.7 and
                // out of line with its neighbours (253 at 8 Hz, 161 at
                // 12.5 Hz, a -20 dB/decade slope gives 202); ISO 8041-1
                // Annex B prints 0.2017 at 10 Hz (checked above). Not checked.
                continue;
            }
            let got = 1000.0 * w.analog_magnitude(f);
            // 3 significant figures; the table was computed at the nominal
            // frequency, with 0.1 % allowed for its own rounding of inputs.
            let tol = half_unit(t, 3) + 1e-3 * t;
            assert!((got - t).abs() <= tol, "{w} at {f} Hz: {got:.2} vs {t}");
        }
    };
    check(Weighting::Wk, &NOMINAL, &TABLE3_WK);
    check(Weighting::Wd, &NOMINAL[3..], &TABLE3_WD);
}

/// ISO 8041-1:2017 Table 5 (upper, lower) tolerance as fractions at `f` for
/// the Table 4 transitions of `w`.
fn tolerance(w: Weighting, f: f64) -> (f64, f64) {
    let ft: [f64; 4] = match w {
        Weighting::Wf => [-1.3, -0.9, -0.4, 0.0],
        _ => [-0.6, -0.2, 1.8, 2.2],
    }
    .map(|e| 10f64.powf(e));
    if f >= ft[1] && f <= ft[2] {
        (0.12, 0.11)
    } else if f > ft[0] && f < ft[3] {
        (0.26, 0.21)
    } else {
        (0.26, 1.0)
    }
}

/// Largest share of the Table 5 tolerance the digital weighting uses at the
/// Annex B band centres `f <= f_max`.
fn worst_tolerance_use(w: Weighting, fs: f64, f_max: f64) -> f64 {
    let filter = w.design(fs).unwrap();
    let (_, n0, factors) = ANNEX_B.iter().find(|(x, _, _)| *x == w).unwrap();
    let mut worst = 0.0_f64;
    for (i, &table) in factors.iter().enumerate() {
        let f = 10f64.powf((n0 + i as i32) as f64 / 10.0);
        if f > f_max * 1.001 || f >= fs / 2.0 {
            continue;
        }
        let r = filter.magnitude(f) / table - 1.0;
        let (up, down) = tolerance(w, f);
        let used = if r > 0.0 { r / up } else { -r / down };
        assert!(
            used <= 1.0,
            "{w} at fs {fs} Hz, {f:.3} Hz: {:+.1} % vs Annex B, outside ISO 8041-1 Table 5 (+{}/-{} %)",
            100.0 * r,
            100.0 * up,
            100.0 * down
        );
        worst = worst.max(used);
    }
    worst
}

#[test]
fn digital_weightings_at_the_lowest_accepted_rate_are_within_iso_8041_tolerances_over_their_range()
{
    for w in Weighting::ALL {
        let top = w.nominal_range_hz().1;
        let used = worst_tolerance_use(w, w.min_sample_rate_hz(), top);
        // Derived (tests/fixtures/make_comfort_reference.py): at most 0.78.
        assert!(used < 0.8, "{w}: {used}");
    }
}

#[test]
fn digital_weightings_at_1_khz_are_within_iso_8041_tolerances_up_to_400_hz() {
    for w in Weighting::ALL {
        worst_tolerance_use(w, 1000.0, 400.0);
    }
}

#[test]
fn a_rate_too_low_for_the_band_is_refused() {
    for w in Weighting::ALL {
        let min = w.min_sample_rate_hz();
        match w.design(0.99 * min) {
            Err(ComfortError::RateTooLow { min_hz, .. }) => assert_eq!(min_hz, min),
            other => panic!("{w} at {} Hz: {other:?}", 0.99 * min),
        }
    }
    assert_eq!(Weighting::Wk.min_sample_rate_hz(), 400.0);
}
