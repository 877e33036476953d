//! The diagnosis on continuous excitation (issue 13, item 6): road rides
//! made by the independent occupant physics (`datasets generate road30
//! --physics independent`: within-subject scatter, preloaded foam, sensor
//! mounting), held out by runs. `none` must give the verdict `none`, a
//! withheld `trunk-flexibility` (default strength) must be named; a set
//! with one run per road is refused, saying what would work.
//!
//! Two subjects × 9 runs of 64 s and the two linear candidates keep it
//! near a minute and a half on two cores.

mod diagnose_support;

use diagnose_support::{cargo_run, generate_independent_campaign};
use serde_json::Value;
use std::path::Path;

const SUBJECTS: usize = 2;

fn diagnose(data: &Path, out: &Path) -> std::process::Output {
    cargo_run(
        "coordinator",
        &[
            "diagnose",
            "--dataset",
            data.to_str().unwrap(),
            "--candidates",
            "trunk-flexibility,head-rotation",
            "--workers",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
    )
}

fn verdict_of(dir: &Path, effect: Option<&str>) -> Value {
    let tag = effect.unwrap_or("none");
    let data = dir.join(tag);
    let key = dir.join(format!("{tag}.key.json"));
    let out = dir.join(format!("{tag}.json"));
    generate_independent_campaign("road30", &data, &key, effect, 1, SUBJECTS);
    let d = diagnose(&data, &out);
    assert!(d.status.success(), "{}", String::from_utf8_lossy(&d.stderr));
    serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

#[test]
#[ignore = "heavy (2-4 min on 2 cores): its own .ci/run step, `-- --ignored`"]
fn road_rides_none_and_trunk_flexibility() {
    let dir = tempfile::tempdir().unwrap();
    let none = verdict_of(dir.path(), None);
    assert_eq!(none["preprocessing"]["mode"], "continuous", "{none:#}");
    assert_eq!(none["floor"]["source"], "incoherent-output");
    // Every road is fitted and scored: 3 roads × (2 fit, 1 test) runs.
    let roads = none["subjects"]["S01"].as_array().unwrap();
    assert_eq!(roads.len(), 3, "{none:#}");
    for r in roads {
        assert_eq!(r["fit"].as_array().unwrap().len(), 2);
        assert_eq!(r["test"].as_array().unwrap().len(), 1);
    }
    assert_eq!(none["verdict"], "none", "{none:#}");

    let tf = verdict_of(dir.path(), Some("trunk-flexibility"));
    assert_eq!(tf["verdict"], "trunk-flexibility", "{tf:#}");
    let base_significant = tf["base"]
        .as_object()
        .unwrap()
        .values()
        .any(|c| c["significant"] == true);
    assert!(base_significant, "{tf:#}");
}

#[test]
fn a_road_with_one_run_is_refused_saying_what_would_work() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("road");
    let key = dir.path().join("road.key.json");
    generate_independent_campaign("road30", &data, &key, None, 2, 1);
    // Keep one run per road: trials 1 (class C), 4 (B) and 7 (A).
    let path = data.join("manifest.json");
    let mut m: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["trials"]
        .as_array_mut()
        .unwrap()
        .retain(|t| [1, 4, 7].contains(&t["trial"].as_u64().unwrap()));
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let out = dir.path().join("road.json");
    let d = diagnose(&data, &out);
    assert!(!d.status.success());
    let err = String::from_utf8_lossy(&d.stderr);
    assert!(
        err.contains("two runs on each road") && err.contains("road `C` has 1 run"),
        "{err}"
    );
    assert!(err.contains("record at least two runs per road"), "{err}");
    assert!(!out.exists(), "nothing written on an error");
}
