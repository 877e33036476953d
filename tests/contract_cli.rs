//! The data–model contract on a ride laid out by another lab: its channel
//! `lower_torso` records the mass the model calls `pelvis`, its segments
//! carry that lab's names (one the model lacks), and its roads sit in
//! fields of its own. The default fit must say all of it (unknown segment,
//! mass mismatch, placement hint, no road grouping) and call no parameter
//! at a bound determined; with the `--sites` the hint prints, every
//! channel must fit as well as the key's own parameters do (PCC within
//! 0.001 of the truth's, run by run) and the parameters it calls determined,
//! k1 and c1 among them, must lie within 5 % of the key's truth.

mod ipc_support;

use biodyn::contract::{rename_store, SiteMap};
use biodyn::fit::{ModelSpec, TargetStore};
use biodyn::metrics::pcc;
use biodyn::preprocess::Align;
use biodyn::sim::simulate_with;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(ipc_support::build_binaries().join(bin))
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(0), "{err}");
    String::from_utf8_lossy(&out.stdout).into_owned() + &err
}

/// `datasets generate road30` with the layout options `layout` into
/// `dir/name`: the dataset directory and its key.
fn road30(dir: &Path, name: &str, layout: &[&str]) -> (std::path::PathBuf, Value) {
    let data = dir.join(name);
    let key = dir.join(format!("{name}.key.json"));
    let mut args = vec!["generate", "road30", "--out", data.to_str().unwrap()];
    args.extend(["--key", key.to_str().unwrap()]);
    args.extend(layout);
    ok(&run("datasets", &args));
    let key = serde_json::from_slice(&std::fs::read(&key).unwrap()).unwrap();
    (data, key)
}

/// PCC per (run, channel) of the key's per-run parameters on the dataset
/// `dir` joined by `sites` (the fit's preprocessing).
fn truth_scores(dir: &Path, key: &Value, sites: &str) -> BTreeMap<(String, String), f64> {
    let model = "boileau-rakheja-4dof";
    let (mut store, _) = TargetStore::load(dir, true, Align::Auto).unwrap();
    rename_store(&mut store, &sites.parse::<SiteMap>().unwrap(), model).unwrap();
    let view = store.view();
    let mut out = BTreeMap::new();
    for (t, meta) in view.index.targets.iter().enumerate() {
        let run = key["trials"]
            .as_array()
            .unwrap()
            .iter()
            .find(|k| format!("{}/{}", k["subject"].as_str().unwrap(), k["trial"]) == meta.id)
            .unwrap();
        let mut m = ModelSpec::named(model).build(&view, t).unwrap();
        for (name, v) in run["params"].as_object().unwrap() {
            m.set_param(name, v.as_f64().unwrap()).unwrap();
        }
        let sim = simulate_with(&m, &m.values(), view.index.fs_hz, view.input(t).unwrap()).unwrap();
        for (c, ch) in view.index.channels.iter().enumerate() {
            let r = pcc(view.output(t, c).unwrap(), sim.site(ch).unwrap()).unwrap();
            out.insert((meta.id.clone(), ch.clone()), r);
        }
    }
    out
}

fn fit(dir: &Path, out: &Path, extra: &[&str]) -> (String, Value) {
    let mut args = vec!["fit", "--dataset", dir.to_str().unwrap()];
    args.extend(["--model", "boileau-rakheja-4dof", "--workers", "2"]);
    args.extend(["--out", out.to_str().unwrap()]);
    args.extend(extra);
    let text = ok(&run("coordinator", &args));
    let json = serde_json::from_slice(&std::fs::read(out).unwrap()).unwrap();
    (text, json)
}

#[test]
fn a_sensor_on_another_mass_is_warned_about_and_sites_recover_the_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, key) = road30(
        tmp.path(),
        "lab",
        &[
            "--lab-names",
            "pelvis=lower_torso,lower_torso=abdomen",
            "--roads",
            "other-lab",
        ],
    );
    let truth = &key["subjects"][0]["params"];

    let (text, report) = fit(&data, &tmp.path().join("default.json"), &[]);
    let warnings: Vec<&str> = report["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let has = |s: &str| warnings.iter().any(|w| w.contains(s));
    assert!(has("segments_kg `abdomen` is no mass"), "{warnings:#?}");
    assert!(has("masses add up to 59.1 kg"), "{warnings:#?}");
    assert!(has("matches site pelvis clearly better"), "{warnings:#?}");
    assert!(has("no road grouping found"), "{warnings:#?}");
    assert!(text.contains("warning: placement hint: rerun with --sites lower_torso=pelvis"));
    let dm = &report["data_model"];
    assert_eq!(dm["sites"][0]["channel"], "lower_torso");
    assert_eq!(dm["sites"][0]["site"], "lower_torso");
    assert_eq!(dm["suggested_sites"]["lower_torso"], "pelvis", "{dm:#}");
    let roads = &dm["roads"];
    assert!(
        roads["source"].is_null()
            && roads["excitation_fields"]
                .to_string()
                .contains("road_of_trial")
    );
    for (name, p) in report["subjects"]["S01"]["parameters"].as_object().unwrap() {
        if !p["at_bound"].is_null() {
            assert_eq!(
                p["determined"], false,
                "{name} at a bound called determined: {p}"
            );
        }
    }

    let hint = dm["suggested_sites"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(a, b)| format!("{a}={}", b.as_str().unwrap()))
        .collect::<Vec<_>>()
        .join(",");
    let (_, report) = fit(&data, &tmp.path().join("sites.json"), &["--sites", &hint]);
    let dm = &report["data_model"];
    assert_eq!(dm["sites"][0]["site"], "pelvis");
    assert_eq!(dm["sites"][0]["by"], "by-sites");
    assert_eq!(dm["masses"][0]["source"]["kind"], "segment", "{dm:#}");
    // Each run and channel fits as well as the truth does: the key's own
    // per-run parameters, simulated on the same preprocessed seat input,
    // leave the PCC that sensor noise and the run's scatter allow.
    let truth_pcc = truth_scores(&data, &key, &hint);
    let mut seen = 0;
    for t in report["assessment"][1]["trials"].as_array().unwrap() {
        let run = t["trial"].as_str().unwrap();
        for (ch, r) in t["pcc"].as_object().unwrap() {
            let (r, best) = (
                r.as_f64().unwrap(),
                truth_pcc[&(run.to_string(), ch.clone())],
            );
            println!("{run} {ch}: PCC {r:.5}, the truth's {best:.5}");
            assert!(
                r >= best - 1e-3 && r >= 0.995,
                "{run} {ch}: PCC {r}, the truth's {best}"
            );
            seen += 1;
        }
    }
    assert_eq!(seen, 27, "9 runs × 3 channels");
    let params = report["subjects"]["S01"]["parameters"].as_object().unwrap();
    for name in ["k1", "c1"] {
        assert_eq!(params[name]["determined"], true, "{name}: {}", params[name]);
    }
    for (name, p) in params {
        let err = p["value"].as_f64().unwrap() / truth[name].as_f64().unwrap() - 1.0;
        println!(
            "{name}: {:+.1} % of the truth, determined {}",
            100.0 * err,
            p["determined"]
        );
        if p["determined"] == true {
            assert!(
                err.abs() < 0.05,
                "{name} determined but {:+.1} % off",
                100.0 * err
            );
        }
    }
}

#[test]
fn data_that_came_filtered_are_not_filtered_again_and_the_noise_model_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, _) = road30(tmp.path(), "filtered", &["--prefilter-hz", "10"]);
    let manifest: Value =
        serde_json::from_slice(&std::fs::read(data.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["filtered"]["cutoff_hz"], 10.0, "{manifest:#}");
    let out = tmp.path().join("armax.json");
    let text = ok(&run(
        "coordinator",
        &[
            "armax",
            "--dataset",
            data.to_str().unwrap(),
            "--na",
            "2",
            "--nb",
            "2",
            "--nc",
            "1",
            "--nk",
            "1",
            "--workers",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
    ));
    let report: Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    // The lab's filter is the only one: none applied again.
    assert!(
        report["lowpass"]["cutoff_hz"].is_null(),
        "{}",
        report["lowpass"]
    );
    let warnings = report["warnings"].to_string();
    assert!(
        warnings.contains("the data came filtered"),
        "{warnings}\n{text}"
    );
}
