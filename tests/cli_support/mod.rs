//! Shared checks of the coordinator's command line (with `ipc_support`'s
//! binaries): the no-overwrite rule as a user meets it.

#![allow(dead_code)] // each test binary uses a different subset

use crate::ipc_support::build_binaries;
use std::process::Command;

/// `coordinator ARGS --dataset <missing> --plots DIR` with the plot file
/// `existing` already in DIR is refused before any work (the dataset is
/// never read), naming the file and `--force`, and the file is untouched.
pub fn refuses_an_existing_plot(args: &[&str], existing: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let mine = tmp.path().join(existing);
    std::fs::write(&mine, "mine").unwrap();
    let out = Command::new(build_binaries().join("coordinator"))
        .args(args)
        .arg("--dataset")
        .arg(tmp.path().join("no-such-dataset"))
        .arg("--plots")
        .arg(tmp.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{} exists; pass --force", mine.display())),
        "{err}"
    );
    assert!(
        !err.contains("no-such-dataset"),
        "the dataset was read: {err}"
    );
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "mine");
}
