//! Transmissibility as a frequency-domain target (issue 12.7): the M, C, K frequency response
//! against the state-space one (which tests/sim_reference.rs checks against simulated sines), H1 from random
//! records against the analytic response, recovery of known parameters from a curve the model
//! made, the ISO 5982:2001 fits as regression bounds, and the CLI's errors on bad curve files.

mod ipc_support;

use biodyn::dsp::spectrum::WelchOptions;
use biodyn::model::library::by_name;
use biodyn::model::Matrices;
use biodyn::sim::simulate;
use biodyn::transmissibility::{
    fit_curve, Curve, CurveFitOptions, SegmentTransmissibility, TrialRecord,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::path::Path;
use std::process::Command;

/// ISO 5982:2001 Annex C's mean seat-to-head curve: a copy of shared/real/ISO5982_STH.csv,
/// its source in the .md beside it.
const ISO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/iso5982/ISO5982_STH.csv"
);

fn iso_curve() -> Curve {
    Curve::read(Path::new(ISO)).expect("tests/fixtures/iso5982/ISO5982_STH.csv")
}

const MODELS: [&str; 5] = [
    "coermann-1dof",
    "wei-griffin-2dof",
    "suggs-3dof",
    "wan-schimmels-4dof",
    "boileau-rakheja-4dof",
];

#[test]
fn mck_response_equals_the_state_space_response() {
    for name in MODELS.iter().chain(&["qassem-11dof", "bump-2dof"]) {
        let model = by_name(name, None).unwrap();
        let mats = Matrices::new(&model, &model.values()).unwrap();
        let ss = mats.state_space().unwrap();
        for f in [0.3, 1.0, 4.5, 9.7, 20.0] {
            let h = mats.site_response(f).unwrap();
            for (s, (mag, ph)) in ss.frequency_response(f).unwrap().into_iter().enumerate() {
                assert!(
                    (h[s].norm() - mag).abs() < 1e-10 * mag.max(1.0),
                    "{name} {f} Hz"
                );
                assert!((h[s].arg().to_degrees() - ph).abs() < 1e-7, "{name} {f} Hz");
            }
        }
    }
}

#[test]
fn h1_of_random_vibration_through_a_model_is_its_response() {
    // Three 60 s trials of band-limited random seat input at 200 Hz through Boileau & Rakheja,
    // with independent head-sensor noise: H1 is unbiased by output noise, coherence drops with it.
    let model = by_name("boileau-rakheja-4dof", None).unwrap();
    let fs = 200.0;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let mut data = Vec::new();
    for len in [12000, 12000, 9000] {
        let u: Vec<f64> = (0..len).map(|_| normal.sample(&mut rng)).collect();
        let head = simulate(&model, fs, &u)
            .unwrap()
            .site("head")
            .unwrap()
            .to_vec();
        let noisy: Vec<f64> = head
            .iter()
            .map(|v| v + 0.3 * normal.sample(&mut rng))
            .collect();
        data.push((u, noisy));
    }
    let ids = ["S01/1", "S01/2", "S01/3"];
    let records: Vec<TrialRecord> = data
        .iter()
        .zip(ids)
        .map(|((u, y), id)| TrialRecord {
            id,
            input: u,
            output: y,
        })
        .collect();
    let opts = WelchOptions {
        nperseg: 800,
        noverlap: None,
    };
    let t =
        SegmentTransmissibility::estimate("head", &records, fs, &opts, 20.0, Some(&model)).unwrap();
    assert_eq!(t.trials.len(), 3);
    let segs: Vec<usize> = t.trials.iter().map(|x| x.curve.segments).collect();
    assert_eq!(segs, vec![29, 29, 21]);
    assert_eq!(t.average.segments, 79);
    let m = t.model.as_ref().unwrap();
    for (k, &f) in t.average.freq_hz.iter().enumerate() {
        if !(1.0..=20.0).contains(&f) {
            continue;
        }
        let want = m.magnitude[k];
        // Coherence = signal / (signal + noise) power at the head (input white, PSD 2/fs).
        let signal = want * want * 2.0 / fs;
        let expected = signal / (signal + 0.09 * 2.0 / fs);
        // Random error of γ²: √2 (1 − γ²) γ / √n (Bendat & Piersol, eq. 9.82); 4 of them allowed.
        let coh = t.average.coherence[k];
        let n = t.average.segments as f64 / 2.0;
        let tol = 4.0 * 2f64.sqrt() * (1.0 - expected) * expected.sqrt() / n.sqrt() + 0.01;
        assert!(
            (coh - expected).abs() < tol,
            "{f} Hz: coherence {coh} vs {expected}"
        );
        // Random error of |H1|: sqrt((1 − γ²) / (2 n γ²)) (Bendat & Piersol, eq. 9.90), n the
        // independent averages (half the 50 %-overlapped segments, to be safe); 4 of them allowed.
        let bound =
            |segments: usize| 4.0 * ((1.0 - expected) / (segments as f64 * expected)).sqrt() + 0.01;
        let h = t.average.magnitude[k];
        let tol = bound(t.average.segments);
        assert!(
            (h / want - 1.0).abs() < tol,
            "{f} Hz: H1 {h} vs {want} (±{tol})"
        );
        for x in &t.trials {
            let (h, tol) = (x.curve.magnitude[k], bound(x.curve.segments));
            assert!(
                (h / want - 1.0).abs() < tol,
                "{} {f} Hz: {h} vs {want}",
                x.id
            );
        }
    }
    let short = [TrialRecord {
        id: "S02/1",
        input: &data[0].0[..500],
        output: &data[0].1[..500],
    }];
    let e = SegmentTransmissibility::estimate("head", &short, fs, &opts, 20.0, None).unwrap_err();
    assert!(
        e.to_string()
            .contains("trial `S02/1`: 500 samples is shorter"),
        "{e}"
    );
}

#[test]
fn fit_recovers_known_parameters_from_a_curve_the_model_made() {
    for (name, factors) in [
        ("suggs-3dof", vec![1.3, 0.8, 1.2, 0.7, 0.9, 1.25]),
        (
            "boileau-rakheja-4dof",
            vec![1.2, 0.85, 0.9, 1.15, 1.1, 0.8, 0.75, 1.3],
        ),
    ] {
        let model = by_name(name, None).unwrap();
        let free = model.free_indices();
        let mut truth = model.clone();
        for (&i, f) in free.iter().zip(&factors) {
            truth.params[i].value *= f;
        }
        let freq_hz: Vec<f64> = (2..=80).map(|k| k as f64 * 0.25).collect();
        let r = truth.transmissibility("head", &freq_hz).unwrap();
        let curve = Curve {
            freq_hz,
            magnitude: r.iter().map(|v| v.0).collect(),
            phase_deg: Some(r.iter().map(|v| v.1).collect()),
        };
        let fit = fit_curve(
            &model,
            "head",
            &curve,
            "made.csv",
            &CurveFitOptions::default(),
        )
        .unwrap();
        assert!(
            fit.fitted.rms_magnitude_error < 1e-6,
            "{name}: {:?}",
            fit.fitted
        );
        for (p, &i) in fit.parameters.iter().zip(&free) {
            let want = truth.params[i].value;
            assert!(
                (p.fitted / want - 1.0).abs() < 1e-4,
                "{name} {}: {} vs {want}",
                p.name,
                p.fitted
            );
        }
    }
}

#[test]
fn iso_5982_fits_stay_within_their_regression_bounds() {
    // Bounds: the RMS magnitude error over 0.5–20 Hz and the peak of each fit to ISO 5982's
    // mean seat-to-head curve (README "Transmissibility"), with a margin of 10 % on the error.
    // Wei & Griffin's head is one mass on the seat, so it cannot beat Coermann's 1-DOF.
    let curve = iso_curve();
    let (peak_hz, peak) = curve.peak();
    assert_eq!((peak_hz, peak), (4.5, 1.50173));
    for (name, rms_bound) in [
        ("coermann-1dof", 0.1218),
        ("wei-griffin-2dof", 0.1218),
        ("suggs-3dof", 0.0107),
        ("wan-schimmels-4dof", 0.0126),
        ("boileau-rakheja-4dof", 0.0561),
    ] {
        let model = by_name(name, None).unwrap();
        let fit = fit_curve(&model, "head", &curve, ISO, &CurveFitOptions::default()).unwrap();
        let q = &fit.fitted;
        println!(
            "{name}: peak {:.3} at {:.3} Hz, RMS {:.4}",
            q.peak_gain, q.peak_hz, q.rms_magnitude_error
        );
        assert!(q.rms_magnitude_error < 1.1 * rms_bound, "{name}: {q:?}");
        assert!(
            q.rms_magnitude_error < fit.published.rms_magnitude_error,
            "{name}"
        );
        if rms_bound < 0.02 {
            // The 3- and 4-DOF chains reproduce the peak itself.
            assert!(
                (q.peak_hz - 4.5).abs() < 0.2 && (q.peak_gain - peak).abs() < 0.03,
                "{name}: {q:?}"
            );
        }
    }
}

fn coordinator(args: &[&str]) -> std::process::Output {
    Command::new(ipc_support::build_binaries().join("coordinator"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn cli_fits_the_iso_curve_and_refuses_bad_files_writing_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fit.json");
    let o = coordinator(&[
        "fit",
        "--transmissibility",
        ISO,
        "--model",
        "suggs-3dof",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(json["schema"], "biodyn-transmissibility-fit/1");
    assert_eq!(json["points"], 79);
    // The site the curve is compared with, the dof it reads, the masses used.
    let dm = &json["data_model"];
    assert_eq!(dm["sites"][0]["site"], json["site"], "{dm:#}");
    assert!(
        !dm["sites"][0]["dofs"].as_array().unwrap().is_empty(),
        "{dm:#}"
    );
    assert_eq!(dm["masses"][0]["source"]["kind"], "published", "{dm:#}");
    assert_eq!(json["parameters"].as_array().unwrap().len(), 6);
    let good = std::fs::read_to_string(ISO).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    let with = |i: usize, row: &str| {
        let mut l = lines.clone();
        l[i] = row;
        l.join("\n")
    };
    let cases = [
        (
            with(5, "0.50,1.0,-0.5"),
            "line 6: freq_hz 0.5 repeats line 2",
        ),
        (with(5, "0.60,1.0,-0.5"), "line 6: freq_hz 0.6 after 1.25"),
        (
            with(5, "1.50,-1.0,-0.5"),
            "line 6: magnitude -1 is negative",
        ),
        (
            with(5, "1.50,one,-0.5"),
            "line 6: magnitude `one` is not a number",
        ),
        (
            with(1, "0.25,1.0,-0.1"),
            "band 0.25–20 Hz is outside model `suggs-3dof`'s range 0.5–20 Hz",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("bad{i}.csv"));
        std::fs::write(&file, text).unwrap();
        let report = dir.path().join(format!("bad{i}.json"));
        let o = coordinator(&[
            "fit",
            "--transmissibility",
            file.to_str().unwrap(),
            "--model",
            "suggs-3dof",
            "--out",
            report.to_str().unwrap(),
        ]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains(file.to_str().unwrap()) && e.contains(want),
            "{want}: {e}"
        );
        assert!(!report.exists(), "{want}: a report was written");
    }
}
