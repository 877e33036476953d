//! `biodyn::dsp` against values scipy computed once (tests/fixtures/make_butterworth.py,
//! tests/fixtures/make_spectrum.py). "Relative" error below is
//! max |rust − scipy| / max |scipy| over the compared array.

use biodyn::dsp::spectrum::{cross_spectra, welch, PeakOptions, Spectrum, WelchOptions};
use biodyn::dsp::Butterworth;
use serde_json::Value;

fn load(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn rel_err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    got.iter()
        .zip(want)
        .fold(0.0f64, |m, (g, w)| m.max((g - w).abs()))
        / scale
}

#[test]
fn butterworth_filtfilt_matches_scipy() {
    let fx = load("butterworth.json");
    let mut worst = 0.0f64;
    for sig in fx["signals"].as_array().unwrap() {
        let fs = sig["fs"].as_f64().unwrap();
        let x = floats(&sig["x"]);
        for case in sig["cases"].as_array().unwrap() {
            let order = case["order"].as_u64().unwrap() as usize;
            let fc = case["cutoff_hz"].as_f64().unwrap();
            let f = Butterworth::lowpass(order, fc, fs).unwrap();
            let label = format!(
                "{} order {order} fc {fc} ({})",
                sig["name"], case["reference"]
            );
            assert_eq!(
                f.padlen() as u64,
                case["padlen"].as_u64().unwrap(),
                "{label}"
            );

            let y = f.filtfilt(&x).unwrap();
            let e = rel_err(&y, &floats(&case["y"]));
            assert!(e < 1e-9, "{label}: filtfilt relative error {e:e}");
            println!("{label}: relative error {e:.1e}");
            worst = worst.max(e);

            // The design itself: (b, a) against scipy's `butter`, where the
            // expanded polynomial is well conditioned enough to compare.
            let (b, a) = f.ba();
            if case["reference"] == "filtfilt" {
                let eb = rel_err(&b, &floats(&case["b"]));
                let ea = rel_err(&a, &floats(&case["a"]));
                assert!(eb < 1e-9 && ea < 1e-12, "{label}: b {eb:e}, a {ea:e}");
            }
        }
    }
    println!("worst filtfilt relative error vs scipy: {worst:e}");
}

#[test]
fn welch_csd_coherence_match_scipy() {
    let fx = load("spectrum.json");
    let w = &fx["welch"];
    let fs = w["fs"].as_f64().unwrap();
    let (x, y) = (floats(&w["x"]), floats(&w["y"]));
    for case in w["cases"].as_array().unwrap() {
        let opts = WelchOptions {
            nperseg: case["nperseg"].as_u64().unwrap() as usize,
            noverlap: case["noverlap"].as_u64().map(|v| v as usize),
        };
        let p = welch(&x, fs, &opts).unwrap();
        assert!(rel_err(&p.freq_hz, &floats(&case["freq_hz"])) < 1e-15);
        let c = cross_spectra(&x, &y, fs, &opts).unwrap();
        let checks = [
            ("welch pxx", p.psd.clone(), "pxx"),
            ("pxx", c.pxx.clone(), "pxx"),
            ("pyy", c.pyy.clone(), "pyy"),
            ("pxy re", c.pxy.iter().map(|v| v.re).collect(), "pxy_re"),
            ("pxy im", c.pxy.iter().map(|v| v.im).collect(), "pxy_im"),
            ("coherence", c.coherence(), "coherence"),
        ];
        for (what, got, key) in checks {
            let e = rel_err(&got, &floats(&case[key]));
            println!("{opts:?} {what}: relative error {e:e}");
            assert!(e < 1e-12, "{opts:?} {what}: relative error {e:e}");
        }
    }
}

#[test]
fn peak_selection_matches_scipy_find_peaks() {
    let fx = load("spectrum.json");
    let p = &fx["peaks"];
    let fs = p["fs"].as_f64().unwrap();
    let x = floats(&p["x"]);
    let s = biodyn::dsp::spectrum::amplitude_spectrum(&x, fs, &Default::default()).unwrap();
    let want = floats(&p["magnitude"]);
    assert!(rel_err(&s.magnitude, &want) < 1e-12);

    // Select on scipy's own magnitudes so only the selection is compared.
    let spectrum = Spectrum {
        freq_hz: s.freq_hz.clone(),
        magnitude: want.clone(),
    };
    let band_max = want.iter().fold(0.0f64, |m, v| m.max(*v));
    let df = s.freq_hz[1];
    let distance = p["distance_bins"].as_f64().unwrap();
    let opts = PeakOptions {
        min_prominence: p["prominence_abs"].as_f64().unwrap() / band_max,
        // Just under `distance` bins, so the bin count is exactly `distance`.
        min_distance_hz: (distance - 0.5) * df,
        ..PeakOptions::default()
    };
    let peaks = spectrum.peaks(&opts);
    let bins: Vec<u64> = peaks.iter().map(|q| q.bin as u64).collect();
    let want_bins: Vec<u64> = p["indices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(bins, want_bins);
    let prom: Vec<f64> = peaks.iter().map(|q| q.prominence).collect();
    assert!(rel_err(&prom, &floats(&p["prominences"])) < 1e-15);
}
