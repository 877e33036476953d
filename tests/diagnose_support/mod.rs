//! What the diagnosis' end-to-end tests share.

use std::path::Path;
use std::process::{Command, Output};

/// Runs a workspace binary in release mode through cargo (a test of the
/// root package has no `CARGO_BIN_EXE_` for other packages' binaries).
pub fn cargo_run(package: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO"))
        .args(["run", "--release", "-q", "-p", package, "--"])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo runs")
}

/// Generates a `bump40` campaign into `data` (answer key to `key`) with the
/// generator's own occupant physics (`--physics independent`), withholding
/// `effect` if given; panics with the generator's stderr if it fails.
#[allow(dead_code)] // `diagnose_withheld` builds its own generator lines
pub fn generate_independent(
    data: &Path,
    key: &Path,
    effect: Option<&str>,
    seed: u64,
    subjects: usize,
) {
    generate_independent_campaign("bump40", data, key, effect, seed, subjects);
}

/// [`generate_independent`] for any campaign the independent physics
/// drives (`bump40`, `road30`).
#[allow(dead_code)] // not every test file generates other campaigns
pub fn generate_independent_campaign(
    campaign: &str,
    data: &Path,
    key: &Path,
    effect: Option<&str>,
    seed: u64,
    subjects: usize,
) {
    let (seed, subjects) = (seed.to_string(), subjects.to_string());
    let mut args = vec!["generate", campaign, "--physics", "independent"];
    if let Some(e) = effect {
        args.extend(["--effect", e]);
    }
    args.extend([
        "--seed",
        &seed,
        "--subjects",
        &subjects,
        "--key",
        key.to_str().unwrap(),
        "--out",
        data.to_str().unwrap(),
    ]);
    let g = cargo_run("datasets", &args);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
}
