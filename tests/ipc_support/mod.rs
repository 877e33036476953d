//! Shared helpers of the IPC tests: locating (and building) the real
//! binaries, a test store, and checks on leftover shared memory.

#![allow(dead_code)] // each test binary uses a different subset

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Once;
use std::time::Duration;

use biodyn::ipc::PoolOptions;

/// `target/release` (or whichever profile dir holds this test executable).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test>-<hash>
    exe.parent()
        .and_then(Path::parent)
        .expect("test executable lives in target/<profile>/deps")
        .to_path_buf()
}

/// Builds the worker, publisher and coordinator binaries once per test
/// binary: integration tests of the root package do not build them.
pub fn build_binaries() -> PathBuf {
    static BUILD: Once = Once::new();
    let dir = bin_dir();
    BUILD.call_once(|| {
        let target_dir = dir.parent().expect("target dir");
        let status = Command::new(env!("CARGO"))
            .args([
                "build",
                "--release",
                "-p",
                "worker",
                "-p",
                "publisher",
                "-p",
                "coordinator",
            ])
            .arg("--target-dir")
            .arg(target_dir)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .expect("run cargo build");
        assert!(status.success(), "building the binaries failed");
    });
    dir
}

/// Pool options for tests: built binaries, short timeouts.
pub fn options(workers: usize) -> PoolOptions {
    PoolOptions {
        workers,
        bin_dir: Some(build_binaries()),
        startup_timeout: Duration::from_secs(20),
        item_timeout: Duration::from_secs(60),
        ..PoolOptions::default()
    }
}

/// A store whose values are all distinct, so every result depends on the data.
pub fn store(values: usize) -> (Vec<u8>, Vec<f64>) {
    let index = format!("{{\"values\":{values}}}").into_bytes();
    let data = (0..values).map(|i| (i as f64 * 0.37).sin()).collect();
    (index, data)
}

/// Files of the run `prefix` left in `/dev/shm` or under the iceoryx2 root.
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let root = iceoryx2::config::Config::default()
        .global
        .root_path()
        .to_string();
    for dir in [PathBuf::from("/dev/shm"), PathBuf::from(root)] {
        collect(&dir, prefix, &mut found);
    }
    found
}

fn collect(dir: &Path, prefix: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_name().to_string_lossy().contains(prefix) {
            found.push(path.clone());
        }
        if path.is_dir() {
            collect(&path, prefix, found);
        }
    }
}

/// Sends `signal` (e.g. "KILL", "STOP") to `pid` with kill(1).
pub fn signal(pid: u32, signal: &str) {
    let status = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(pid.to_string())
        .status()
        .expect("run kill");
    assert!(status.success(), "kill -{signal} {pid} failed");
}

/// A development job (see `worker/src/job.rs`).
pub fn job(k: u64, rounds: u64) -> Vec<u8> {
    let mut bytes = k.to_le_bytes().to_vec();
    bytes.extend(rounds.to_le_bytes());
    bytes
}

/// The result the worker must return for [`job`], computed here independently.
pub fn expected(k: u64, rounds: u64, store: &(Vec<u8>, Vec<f64>)) -> Vec<u8> {
    let mut acc = 0.0;
    for r in 0..rounds {
        for (i, x) in store.1.iter().enumerate() {
            acc += x * ((k + i as u64 + r) % 7) as f64;
        }
    }
    let mut out = f64::to_le_bytes(acc).to_vec();
    out.extend((store.0.len() as u64).to_le_bytes());
    out
}
