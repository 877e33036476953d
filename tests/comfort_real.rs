//! The comfort assessment on real recordings: `../shared/real/` (relative to
//! the repository root; `BIODYN_SHARED` overrides the shared directory),
//! floor accelerations of a tram ride and of a bus standing still with its
//! engine running (500 Hz, space-separated `x y z`, m/s², gravity included,
//! no time column; see shared/real/README.md). Ignored by the plain test
//! command (a clone without `../shared` must still pass it); `.ci/run` runs
//! them with `-- --ignored` as a step of its own, and there a missing
//! directory fails every test, naming the path: the checks never pass
//! without the recordings.

use biodyn::comfort::{assess, assess_dataset, channel_weightings, Weighting, WeightingChoice};
use biodyn::dataset::{Dataset, Manifest, Trial};
use serde_json::{json, Value};
use std::path::PathBuf;

const FS: f64 = 500.0;

fn shared_real() -> PathBuf {
    let shared = std::env::var_os("BIODYN_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let real = shared.join("real");
    assert!(
        real.is_dir(),
        "{} not found: the real recordings live in shared/real next to the repository \
         (set BIODYN_SHARED to the shared directory if it is elsewhere)",
        real.display()
    );
    real
}

/// Reads one recording's columns x, y, z; any malformed line is a panic
/// naming file and line (test helper).
fn read_xyz(name: &str, real: &std::path::Path) -> [Vec<f64>; 3] {
    let path = real.join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(
        lines.next().map(str::trim),
        Some("x y z"),
        "{}: header",
        path.display()
    );
    let mut cols = [Vec::new(), Vec::new(), Vec::new()];
    for (i, line) in lines.enumerate() {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|s| {
                s.parse().unwrap_or_else(|_| {
                    panic!("{}:{}: `{s}` is not a number", path.display(), i + 2)
                })
            })
            .collect();
        assert_eq!(
            v.len(),
            3,
            "{}:{}: expected 3 columns",
            path.display(),
            i + 2
        );
        for (c, x) in cols.iter_mut().zip(v) {
            c.push(x);
        }
    }
    cols
}

fn fixture() -> Value {
    let path = format!(
        "{}/tests/fixtures/comfort_reference.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
#[ignore = "needs the real recordings in ../shared/real: .ci/run runs it"]
fn whole_recordings_match_the_scipy_reference() {
    // tests/fixtures/make_comfort_reference.py computed these metrics of the
    // same files with scipy; here the files are read afresh.
    let real = shared_real();
    let fx = fixture();
    let recs = fx["recordings"].as_array().unwrap();
    assert_eq!(recs.len(), 4);
    for r in recs {
        let file = r["file"].as_str().unwrap();
        let axis = match r["axis"].as_str().unwrap() {
            "x" => 0,
            "y" => 1,
            _ => 2,
        };
        let w: Weighting = r["weighting"].as_str().unwrap().parse().unwrap();
        let x = &read_xyz(file, &real)[axis];
        let a = assess(x, FS, w).unwrap();
        eprintln!("{file} {} {w}: {:?} {:?}", r["axis"], a.metrics, a.comfort);
        let m = a.metrics;
        for (what, got) in [
            ("a_w", m.a_w),
            ("vdv", m.vdv),
            ("mtvv", m.mtvv),
            ("crest_factor", m.crest_factor.unwrap()),
        ] {
            let want = r[what].as_f64().unwrap();
            assert!(
                (got - want).abs() < 1e-8 * want,
                "{file} {w} {what}: {got} vs scipy {want}"
            );
        }
        // Bands are those Annex C assigns to a_w.
        assert!(!a.comfort.is_empty());
        assert!(a.comfort.iter().all(|b| b.contains(m.a_w)));
    }
}

#[test]
#[ignore = "needs the real recordings in ../shared/real: .ci/run runs it"]
fn gravity_in_the_recording_does_not_change_the_metrics() {
    let real = shared_real();
    let [_, _, z] = read_xyz("L9_Lanfranconi_Riviera.csv", &real);
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    assert!(
        (mean - 10.16).abs() < 0.01,
        "README: mean z 10.16, got {mean}"
    );
    let without: Vec<f64> = z.iter().map(|v| v - mean).collect();
    let (a, b) = (
        assess(&z, FS, Weighting::Wk).unwrap().metrics,
        assess(&without, FS, Weighting::Wk).unwrap().metrics,
    );
    for (x, y) in [(a.a_w, b.a_w), (a.vdv, b.vdv), (a.mtvv, b.mtvv)] {
        assert!((x - y).abs() < 1e-9 * y, "{x} vs {y}");
    }
}

#[test]
#[ignore = "needs the real recordings in ../shared/real: .ci/run runs it"]
fn the_fixture_tram_segment_is_the_recording() {
    // Ties tests/fixtures/comfort_reference.json's stored segment (and so
    // its scipy metrics) to the file it claims to come from.
    let real = shared_real();
    let [_, _, z] = read_xyz("L9_Lanfranconi_Riviera.csv", &real);
    let path = format!(
        "{}/tests/fixtures/comfort_reference.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let fx: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let seg: Vec<f64> = fx["signals"]["tram"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(seg, z[20_000..25_000]);
}

#[test]
#[ignore = "needs the real recordings in ../shared/real: .ci/run runs it"]
fn dataset_assessment_of_the_recordings_as_floor_channels() {
    // What `coordinator comfort` runs, on the two recordings as one dataset
    // with channels floor (z, Wk) and lateral (y, Wd).
    let real = shared_real();
    let [_, tram_y, tram_z] = read_xyz("L9_Lanfranconi_Riviera.csv", &real);
    let [_, bus_y, bus_z] = read_xyz("L35_1915_Most_Kutiky_neutral.csv", &real);
    let manifest: Manifest = serde_json::from_value(json!({
        "format": "wbv-dataset/1", "name": "real", "sample_rate_hz": FS, "units": "m/s^2",
        "input": "floor", "channels": ["floor", "lateral"], "excitation": {"kind": "road"},
        "filtered": null, "subjects": [{"id": "tram", "mass_kg": 75.0}, {"id": "bus", "mass_kg": 75.0}],
        "trials": [{"subject": "tram", "trial": 1, "file": "a.csv"},
                   {"subject": "bus", "trial": 1, "file": "b.csv"}],
    }))
    .unwrap();
    let ds = Dataset {
        trials: vec![
            Trial {
                subject: "tram".into(),
                trial: 1,
                t0_s: 0.0,
                channels: vec![tram_z.clone(), tram_y],
            },
            Trial {
                subject: "bus".into(),
                trial: 1,
                t0_s: 0.0,
                channels: vec![bus_z, bus_y],
            },
        ],
        manifest,
    };
    let choice: WeightingChoice = "lateral=Wd".parse().unwrap();
    let w = channel_weightings(&ds.manifest, &[choice]).unwrap();
    assert_eq!(w["floor"], Weighting::Wk);
    assert_eq!(w["lateral"], Weighting::Wd);
    let report = assess_dataset(&ds, &w).unwrap();
    eprint!("{}", report.to_table());
    let floor = &report.trials[0].channels["floor"];
    assert_eq!(floor, &assess(&tram_z, FS, Weighting::Wk).unwrap());
    assert_eq!(
        report.trials[1].channels["lateral"].weighting,
        Weighting::Wd
    );
}
