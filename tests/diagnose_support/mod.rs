//! What the diagnosis' end-to-end tests share.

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
