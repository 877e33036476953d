//! Continuous records end to end with the real binaries (issue 12): `coordinator assess` on a
//! generated `road30` set (seed 002's table and JSON for its three models, published and
//! fitted), the bias option (`--bias mean|highpass:F`) as the reports state it, and bad input —
//! each a clear error naming the file (and line), nothing written.

mod ipc_support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MODELS: [&str; 3] = ["wan-schimmels-4dof", "boileau-rakheja-4dof", "qassem-11dof"];

fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(ipc_support::build_binaries().join(bin))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn ok(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    text(&out.stdout)
}

/// The failure's stderr, after checking its exit code.
fn failed(out: &Output, code: i32) -> String {
    assert_eq!(out.status.code(), Some(code), "{}", text(&out.stdout));
    text(&out.stderr)
}

fn read_json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A copy of the bundled 62.5 Hz set (three 8 s runs, seat and head) in `dir`, `edit`ed.
fn sth62_copy(dir: &Path, edit: impl Fn(&str, String) -> String) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/sth62");
    let dst = dir.join("sth62");
    std::fs::create_dir_all(&dst).unwrap();
    for entry in std::fs::read_dir(&src).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name().into_string().unwrap();
        let body = std::fs::read_to_string(entry.path()).unwrap();
        std::fs::write(dst.join(&name), edit(&name, body)).unwrap();
    }
    dst
}

/// `coordinator assess --dataset DATA ARGS…`.
fn assess(data: &Path, args: &[&str]) -> Output {
    let mut all = vec!["assess", "--dataset", s(data)];
    all.extend_from_slice(args);
    run("coordinator", &all)
}

/// `coordinator armax` of one small candidate, `[2 2 1 2]`, on whole records, one worker.
fn armax(data: &Path, args: &[&str]) -> Output {
    let mut all = vec![
        "armax",
        "--dataset",
        s(data),
        "--align",
        "none",
        "--workers",
        "1",
    ];
    all.extend_from_slice(&["--na", "2", "--nb", "2", "--nc", "1", "--nk", "2"]);
    all.extend_from_slice(args);
    run("coordinator", &all)
}

#[test]
fn assess_prints_and_writes_seed_002_tables_published_and_fitted() {
    let dir = tempfile::tempdir().unwrap();
    let (data, key) = (dir.path().join("road30"), dir.path().join("key.json"));
    ok(&run(
        "datasets",
        &["generate", "road30", "--key", s(&key), "--out", s(&data)],
    ));
    let report = dir.path().join("published.json");
    let stdout = ok(&assess(&data, &["--no-fit", "--out", s(&report)]));
    let json = read_json(&report);
    assert_eq!(json["schema"], "biodyn-assessment/1");
    assert_eq!(json["preprocessing"]["mode"], "continuous");
    assert_eq!(json["bias"], "mean");
    let assessments = json["assessments"].as_array().unwrap();
    let models: Vec<&str> = assessments
        .iter()
        .map(|a| a["model"].as_str().unwrap())
        .collect();
    assert_eq!(models, MODELS, "the default is seed 002's three models");
    for a in assessments {
        let model = a["model"].as_str().unwrap();
        assert_eq!(a["parameters"], "published");
        assert!(stdout.contains(&format!("{model} (published)")), "{stdout}");
        // Nine runs, three per ISO 8608 road.
        let trials = a["trials"].as_array().unwrap();
        assert_eq!(trials.len(), 9, "{model}");
        for (road, runs) in [("A", 3), ("B", 3), ("C", 3), ("all", 9)] {
            assert_eq!(a["segments"]["head"][road]["runs"], runs, "{model} {road}");
        }
        for segment in ["lower_torso", "upper_torso", "head"] {
            let all = &a["segments"][segment]["all"];
            let pcc = all["pcc_mean"].as_f64().unwrap();
            assert!((-1.0..=1.0).contains(&pcc), "{model} {segment}: PCC {pcc}");
            assert!(all["rmsd_mean"].as_f64().unwrap() > 0.0);
        }
    }
    // The printed table is the JSON's: the head's overall RMSD of the first model, 3 decimals.
    let head_all = &assessments[0]["segments"]["head"]["all"];
    let cell = format!(
        "{:.3}±{:.3}",
        head_all["rmsd_mean"].as_f64().unwrap(),
        head_all["rmsd_sd"].as_f64().unwrap()
    );
    let head_table = stdout.split("RMSD and PCC, head").nth(1).unwrap();
    let all_line = head_table
        .lines()
        .find(|l| l.starts_with("all, mean ± SD"))
        .unwrap();
    assert!(all_line.contains(&cell), "{cell} not in `{all_line}`");

    // Fitted beside published (one model, a short multi-start: the test's point is the layout
    // and that the fit lowers the criterion it minimises, RMSD summed over segments).
    let report = dir.path().join("fitted.json");
    let stdout = ok(&assess(
        &data,
        &[
            "--model",
            "wan-schimmels-4dof",
            "--starts",
            "1",
            "--max-iters",
            "2",
            "--workers",
            "2",
            "--out",
            s(&report),
        ],
    ));
    assert!(stdout.contains("wan-schimmels-4dof (fitted)"), "{stdout}");
    let json = read_json(&report);
    let a = json["assessments"].as_array().unwrap();
    assert_eq!(a.len(), 2);
    assert_eq!(a[0]["parameters"], "published");
    assert_eq!(a[1]["parameters"], "fitted");
    let total = |x: &Value| -> f64 {
        ["lower_torso", "upper_torso", "head"]
            .iter()
            .map(|seg| x["segments"][seg]["all"]["rmsd_mean"].as_f64().unwrap())
            .sum()
    };
    assert!(
        total(&a[1]) < total(&a[0]),
        "{} vs {}",
        total(&a[1]),
        total(&a[0])
    );
    let fitted = json["fitted"]["wan-schimmels-4dof"]["S01"]
        .as_object()
        .unwrap();
    assert!(
        fitted.contains_key("k1") && fitted.contains_key("c1"),
        "{fitted:?}"
    );
}

#[test]
fn assess_refuses_unknown_models_and_missing_sites_writing_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let data = sth62_copy(dir.path(), |_, body| body);
    let out = dir.path().join("report.json");
    let refused = |data: &Path, model: &str| {
        let e = failed(
            &assess(data, &["--model", model, "--no-fit", "--out", s(&out)]),
            1,
        );
        assert!(e.contains(s(&data.join("manifest.json"))), "{e}");
        assert!(!out.exists(), "{model}: a report was written");
        e
    };
    let e = refused(&data, "nosuch");
    assert!(
        e.contains("unknown model `nosuch`") && e.contains("wan-schimmels-4dof"),
        "{e}"
    );
    // The head renamed `knee`: no site of the model is measured.
    let knee = sth62_copy(&dir.path().join("knee"), |name, body| match name {
        "manifest.json" => body.replace("\"head\"", "\"knee\""),
        _ => body.replacen("time_s,seat,head", "time_s,seat,knee", 1),
    });
    let e = refused(&knee, "boileau-rakheja-4dof");
    assert!(
        e.contains("has none of its sites") && e.contains("[\"knee\"]"),
        "{e}"
    );
}

#[test]
fn assess_never_overwrites_a_report_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let data = sth62_copy(dir.path(), |_, body| body);
    let out = dir.path().join("report.json");
    std::fs::write(&out, "mine\n").unwrap();
    let args = [
        "--model",
        "wan-schimmels-4dof",
        "--no-fit",
        "--out",
        s(&out),
    ];
    let e = failed(&assess(&data, &args), 1);
    assert!(e.contains("exists; pass --force"), "{e}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine\n");
    let mut forced = args.to_vec();
    forced.push("--force");
    ok(&assess(&data, &forced));
    assert_eq!(read_json(&out)["schema"], "biodyn-assessment/1");
}

#[test]
fn bias_is_the_record_mean_or_a_stated_highpass_as_the_reports_say() {
    let dir = tempfile::tempdir().unwrap();
    let data = sth62_copy(dir.path(), |_, body| body);
    let with_bias = |bias: &str, out: &Path| armax(&data, &["--bias", bias, "--out", s(out)]);
    let mean = dir.path().join("mean.json");
    ok(&with_bias("mean", &mean));
    let json = read_json(&mean);
    assert_eq!(json["bias"], "mean");
    let text = json["preprocessing"].as_str().unwrap();
    assert!(text.contains("the record's mean removed"), "{text}");
    // 2 Hz: its edge (2 periods, 63 samples) is longer than the 15 Hz low-pass's (9).
    let highpass = dir.path().join("highpass.json");
    ok(&with_bias("highpass:2", &highpass));
    let json = read_json(&highpass);
    assert_eq!(json["bias"], "highpass:2");
    let text = json["preprocessing"].as_str().unwrap();
    assert!(text.contains("high-pass at 2 Hz"), "{text}");
    for t in json["trials"].as_array().unwrap() {
        assert_eq!(t["samples"], 500 - 2 * 63, "{t}");
    }
    // The assessment records it too.
    let assessed = dir.path().join("assess.json");
    ok(&assess(
        &data,
        &[
            "--model",
            "wan-schimmels-4dof",
            "--no-fit",
            "--bias",
            "highpass:2",
            "--out",
            s(&assessed),
        ],
    ));
    assert_eq!(read_json(&assessed)["bias"], "highpass:2");
    // A bad value is a usage error.
    for bad in ["median", "highpass:0", "highpass:x", "highpass"] {
        let out = dir.path().join("bad.json");
        let e = failed(&with_bias(bad, &out), 2);
        assert!(e.contains("expected `mean` or `highpass:F`"), "{bad}: {e}");
        let e = failed(&assess(&data, &["--bias", bad, "--out", s(&out)]), 2);
        assert!(e.contains("--bias"), "{bad}: {e}");
        assert!(!out.exists());
    }
}

#[test]
fn continuous_bad_input_names_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report.json");
    let armax_out =
        |data: &Path, extra: &[&str]| armax(data, &[&["--out", s(&out)], extra].concat());
    // Trials of different lengths are normal: the second run cut to 6 s.
    let ragged = dir.path().join("ragged");
    let data = sth62_copy(&ragged, |name, body| match name {
        "S01_T02.csv" => body.lines().take(376).collect::<Vec<_>>().join("\n") + "\n",
        _ => body,
    });
    ok(&armax_out(&data, &[]));
    let json = read_json(&out);
    let samples: Vec<&Value> = json["trials"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| &t["samples"])
        .collect();
    assert_eq!(samples, [500 - 18, 375 - 18, 500 - 18]);
    std::fs::remove_file(&out).unwrap();

    // A time column off the manifest's rate: the file and the line.
    let uneven = dir.path().join("uneven");
    let data = sth62_copy(&uneven, |name, body| match name {
        "S01_T03.csv" => {
            let mut lines: Vec<String> = body.lines().map(String::from).collect();
            let (t, rest) = lines[10].split_once(',').unwrap();
            let t: f64 = t.parse().unwrap();
            lines[10] = format!("{:.4},{rest}", t + 0.004);
            lines.join("\n") + "\n"
        }
        _ => body,
    });
    let file = data.join("S01_T03.csv");
    for o in [
        armax_out(&data, &[]),
        assess(&data, &["--no-fit", "--out", s(&out)]),
    ] {
        let e = failed(&o, 1);
        assert!(e.contains(&format!("{}:11:", file.display())), "{e}");
        assert!(
            e.contains("time step") && e.contains("expected 0.016 s"),
            "{e}"
        );
        assert!(!out.exists());
    }

    // A record shorter than the filter needs: a 0.2 Hz high-pass's edge is 625 samples.
    let data = sth62_copy(&dir.path().join("short"), |_, body| body);
    let e = failed(&armax_out(&data, &["--bias", "highpass:0.2"]), 1);
    assert!(
        e.contains("S01_T01.csv") && e.contains("500 samples, a continuous record needs at least"),
        "{e}"
    );
    assert!(!out.exists());
}
