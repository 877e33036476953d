//! Shared helpers of the campaign tests: tiny generated datasets, plans,
//! running `coordinator campaign` (with `ipc_support`'s binaries).

#![allow(dead_code)] // each test binary uses a different subset

use crate::ipc_support::build_binaries;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Generates a 2-subject speed-bump dataset (8 trials each) at `dir/name`.
pub fn tiny_dataset(dir: &Path, name: &str, seed: u64) -> PathBuf {
    let out = dir.join(name);
    let status = Command::new(build_binaries().join("datasets"))
        .args([
            "generate",
            "bump40",
            "--subjects",
            "2",
            "--seed",
            &seed.to_string(),
        ])
        .arg("--out")
        .arg(&out)
        .arg("--key")
        .arg(dir.join(format!("{name}.key.json")))
        .stdout(Stdio::null())
        .status()
        .expect("run datasets");
    assert!(status.success(), "generating {name} failed");
    out
}

/// Fast fit options for the plans of the tests.
pub const FAST_FIT: &str =
    "[analysis.fit]\nlevels = 2\npoints = 5\nsurvivors = 2\npolish-iters = 0\n";

/// Writes `text` as `dir/plan.toml`.
pub fn write_plan(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("plan.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// `coordinator campaign <args>`, stdout and stderr captured.
pub fn campaign(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Command {
    let mut c = Command::new(build_binaries().join("coordinator"));
    c.arg("campaign");
    for a in args {
        c.arg(a);
    }
    c.stdin(Stdio::null());
    c
}

/// `coordinator campaign run PLAN --dir DIR --workers 2`, waited for.
pub fn run(plan: &Path, dir: &Path) -> Output {
    campaign(&[&"run", &plan, &"--dir", &dir, &"--workers", &"2"])
        .output()
        .expect("run coordinator")
}

/// Every report and the summary of a campaign directory, by file name.
pub fn results(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.join("reports"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .map(|n| {
            let bytes = std::fs::read(dir.join("reports").join(&n)).unwrap();
            (n, bytes)
        })
        .collect();
    out.sort();
    for f in ["summary.json", "summary.txt"] {
        out.push((f.to_string(), std::fs::read(dir.join(f)).unwrap()));
    }
    out
}

/// The modification times of a campaign's reports.
pub fn mtimes(dir: &Path) -> Vec<(String, std::time::SystemTime)> {
    let mut out: Vec<_> = std::fs::read_dir(dir.join("reports"))
        .unwrap()
        .flatten()
        .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                e.metadata().unwrap().modified().unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

/// Asserts that every report of `before` has the same modification time in `after`.
pub fn assert_not_rewritten(
    before: &[(String, std::time::SystemTime)],
    after: &[(String, std::time::SystemTime)],
) {
    for (name, t) in before {
        let again = after.iter().find(|(n, _)| n == name).unwrap();
        assert_eq!(&again.1, t, "{name} was recomputed");
    }
}

/// Items with a `done` line in the campaign's journals (in order).
pub fn journal_done(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with("journal") && n.ends_with(".log")
        })
        .collect();
    files.sort();
    for f in files {
        for line in std::fs::read_to_string(f).unwrap().lines() {
            if let Some((_, json)) = line.split_once(' ') {
                if let Ok(v) = serde_json::from_str::<serde_json::Value>(json) {
                    if v["status"] == "done" {
                        out.push(v["item"].as_str().unwrap().to_string());
                    }
                }
            }
        }
    }
    out
}

/// The "N to run" figure of a run's stderr.
pub fn to_run(out: &Output) -> usize {
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err
        .lines()
        .find(|l| l.contains(" to run"))
        .unwrap_or_else(|| panic!("no item count in {err}"));
    let before = line.rsplit_once(" to run").unwrap().0;
    before.rsplit(' ').next().unwrap().parse().unwrap()
}
