//! `biodyn::preprocess` on trials whose noise is a real floor recording
//! (1.5 s of the L9 tram z acceleration at 500 Hz, minus its mean, stored in
//! tests/fixtures/butterworth.json by make_butterworth.py) with a known
//! half-sine bump at a known, jittered sample.

use biodyn::dataset::{Dataset, Manifest, Trial};
use biodyn::preprocess::{preprocess, PreprocessOptions};
use serde_json::{json, Value};

const FS: f64 = 500.0;
const JITTER: [usize; 8] = [0, 9, 17, 3, 12, 20, 6, 14];

fn real_noise() -> Vec<f64> {
    let path = format!(
        "{}/tests/fixtures/butterworth.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let fx: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let sig = &fx["signals"][1];
    assert_eq!(sig["name"], "real_L9_z");
    sig["x"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

fn bump(n: usize, at: usize, amp: f64) -> f64 {
    // 80 ms half-sine at 500 Hz: 40 samples.
    if n >= at && n < at + 40 {
        amp * (std::f64::consts::PI * (n - at) as f64 / 40.0).sin()
    } else {
        0.0
    }
}

fn dataset() -> Dataset {
    let noise = real_noise();
    let len = noise.len();
    let manifest: Manifest = serde_json::from_value(json!({
        "format": "wbv-dataset/1", "name": "real-noise", "sample_rate_hz": FS, "units": "m/s^2",
        "input": "seat", "channels": ["seat", "head"], "excitation": {"kind": "speed-bump"},
        "filtered": null, "subjects": [{"id": "S01", "mass_kg": 80.0}, {"id": "S02", "mass_kg": 75.0}],
        "trials": (0..8).map(|i| json!({"subject": if i < 4 {"S01"} else {"S02"},
            "trial": i % 4 + 1, "file": format!("t{i}.csv")})).collect::<Vec<_>>(),
    }))
    .unwrap();
    let trials = (0..8)
        .map(|i| {
            let at = 300 + JITTER[i];
            // A different stretch of the real noise for each trial and channel.
            let seat_noise = |n: usize| noise[(n + 97 * i) % len];
            let head_noise = |n: usize| 0.5 * noise[(n + 331 + 53 * i) % len];
            Trial {
                subject: manifest.trials[i].subject.clone(),
                trial: manifest.trials[i].trial,
                t0_s: 0.0,
                channels: vec![
                    (0..len)
                        .map(|n| 0.2 * i as f64 + bump(n, at, 3.0) + seat_noise(n))
                        .collect(),
                    (0..len)
                        .map(|n| -0.4 + bump(n, at + 10, 1.5) + head_noise(n))
                        .collect(),
                ],
            }
        })
        .collect();
    Dataset { manifest, trials }
}

/// Onset minus the true bump start, per trial; and their spread (max − min).
fn onset_errors(opts: &PreprocessOptions) -> (Vec<i64>, i64) {
    let p = preprocess(&dataset(), opts).unwrap();
    let e: Vec<i64> = p
        .trials
        .iter()
        .zip(JITTER)
        .map(|(t, j)| t.onset as i64 - 300 - j as i64)
        .collect();
    let spread = e.iter().max().unwrap() - e.iter().min().unwrap();
    (e, spread)
}

// The tram noise is in the bump's band (15 Hz low-pass keeps 87 % of its
// RMS), so alignment is noise-limited. Measured when written: threshold
// errors [3, 4, 3, -1, 7, -3, 3, 2] samples, refined [2, 3, 2, 2, 3, 0, 3, 2].
#[test]
fn threshold_onsets_follow_the_jitter_in_real_noise() {
    let opts = PreprocessOptions {
        xcorr_max_lag_s: None,
        ..PreprocessOptions::default()
    };
    let (e, spread) = onset_errors(&opts);
    // Errors within -6 ..= 10 samples (-12 ..= +20 ms), spread <= 12 samples.
    assert!(
        spread <= 12 && e.iter().all(|v| (-6..=10).contains(v)),
        "{e:?}"
    );
}

#[test]
fn xcorr_refined_onsets_scatter_less_than_threshold_ones() {
    let (e, spread) = onset_errors(&PreprocessOptions::default());
    let (_, threshold_spread) = onset_errors(&PreprocessOptions {
        xcorr_max_lag_s: None,
        ..PreprocessOptions::default()
    });
    assert!(
        spread <= 4 && spread < threshold_spread,
        "{e:?}, threshold spread {threshold_spread}"
    );
}

#[test]
fn bias_is_removed_and_scatter_is_the_noise() {
    let p = preprocess(&dataset(), &PreprocessOptions::default()).unwrap();
    for (i, t) in p.trials.iter().enumerate() {
        // The real noise has mean ~0 over any long stretch, so the pre-event
        // mean is the injected bias to within the noise's local mean.
        assert!(
            (t.bias[0] - 0.2 * i as f64).abs() < 0.05,
            "trial {i}: {}",
            t.bias[0]
        );
        assert!((t.bias[1] + 0.4).abs() < 0.05, "trial {i}: {}", t.bias[1]);
    }
    let population = p.population.as_ref().expect("a speed bump is averaged");
    let head = &population.channels[1];
    let n = population.n_trials as f64;
    for (sd, se) in head.sd.iter().zip(&head.se) {
        assert_eq!(*se, sd / n.sqrt());
    }
    // Before the event the scatter across trials is the head noise: half the
    // tram noise, whose 15 Hz low-passed RMS is 0.138 m/s^2.
    let quiet = &head.sd[..p.header.pre - 25];
    let rms_sd = (quiet.iter().map(|s| s * s).sum::<f64>() / quiet.len() as f64).sqrt();
    assert!((0.045..0.1).contains(&rms_sd), "pre-event scatter {rms_sd}");
    let peak = head.mean.iter().cloned().fold(f64::MIN, f64::max);
    assert!(peak > 1.0, "head peak {peak}");
    // Deterministic: same input, bit-identical output.
    assert_eq!(
        p,
        preprocess(&dataset(), &PreprocessOptions::default()).unwrap()
    );
}
