//! Shared helpers of the IPC tests: locating (and building) the real
//! binaries, a test store, and checks on leftover shared memory.

#![allow(dead_code)] // each test binary uses a different subset

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::Once;
use std::time::{Duration, Instant};

use biodyn::fit::{
    GridJob, ModelSpec, Objective, TargetKind, TargetMeta, TargetSeries, TargetStore, TargetView,
};
use biodyn::ipc::{ChildCommand, PoolOptions};
use biodyn::jobs::{handle, Job};
use biodyn::model::anthropometry::winter_segments;

/// `target/release` (or whichever profile dir holds this test executable).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test>-<hash>
    exe.parent()
        .and_then(Path::parent)
        .expect("test executable lives in target/<profile>/deps")
        .to_path_buf()
}

/// Builds the worker, publisher, coordinator and datasets binaries once per
/// test binary: integration tests of the root package do not build them.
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
                "-p",
                "datasets",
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

/// Pool options for tests: the built stand-alone binaries, short timeouts.
pub fn options(workers: usize) -> PoolOptions {
    let bin = build_binaries();
    PoolOptions {
        workers,
        startup_timeout: Duration::from_secs(20),
        item_timeout: Duration::from_secs(60),
        ..PoolOptions::new(
            ChildCommand::program(bin.join("publisher"), &[]),
            ChildCommand::program(bin.join("worker"), &[]),
        )
    }
}

/// Fit targets of one synthetic subject, `samples` long: a bump-like seat
/// input and smooth trunk and head responses (what the scores are does not
/// matter here, only that they depend on the data).
pub fn fit_store(samples: usize) -> TargetStore {
    let mut store = TargetStore::new(
        "ipc-test",
        1000.0,
        0.0,
        "seat",
        vec!["trunk".into(), "head".into()],
    );
    let wave = |f: f64, phase: f64| -> Vec<f64> {
        (0..samples)
            .map(|k| (f * k as f64 / 1000.0 + phase).sin() * (-(k as f64) / 2000.0).exp())
            .collect()
    };
    let mass_kg = 75.0;
    store
        .push(TargetSeries {
            meta: TargetMeta {
                id: "S1".into(),
                kind: TargetKind::Subject,
                subject: Some("S1".into()),
                trials: 1,
                mass_kg,
                segments_kg: winter_segments(mass_kg),
                given_segments_kg: winter_segments(mass_kg),
                peak_input: 1.0,
                len: 0,
                offset: 0,
            },
            input: wave(40.0, 0.0),
            outputs: vec![wave(30.0, 0.3), wave(20.0, 0.7)],
            se: vec![vec![0.01; samples]; 2],
        })
        .expect("consistent test targets");
    store
}

/// [`fit_store`] as the parts the pool publishes.
pub fn store(samples: usize) -> (Vec<u8>, Vec<f64>) {
    fit_store(samples).to_parts()
}

/// A grid job of `points` parameter points of the 2-DOF bump model, all
/// different for different `k`.
pub fn job(k: u64, points: usize) -> Vec<u8> {
    let points = (0..points)
        .flat_map(|p| {
            let s = 1.0 + 0.01 * (k as f64) + 0.001 * p as f64;
            [48_000.0 * s, 1482.0 / s, 23_000.0 * s, 238.0 * s]
        })
        .collect();
    let job = Job::Grid(GridJob {
        model: ModelSpec::named("bump-2dof"),
        target: 0,
        free: ["k1", "c1", "k2", "c2"].map(String::from).to_vec(),
        points,
        objective: Objective::pcc(&["trunk", "head"]),
    });
    job.encode().expect("jobs serialise")
}

/// The result of `job`, computed in this process: the reference the
/// workers must reproduce bit for bit.
pub fn expected(job: &[u8], store: &(Vec<u8>, Vec<f64>)) -> Vec<u8> {
    let view = TargetView::from_parts(&store.0, &store.1).expect("test store");
    handle(job, &view).expect("test job")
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

/// Whether `pid` runs a worker: the `worker` binary, or the coordinator in
/// its `worker` role (`coordinator worker --prefix …`).
pub fn is_worker(pid: u32) -> bool {
    std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|line| {
        let args: Vec<&[u8]> = line.split(|&b| b == 0).collect();
        let program = args
            .first()
            .map(|a| Path::new(std::str::from_utf8(a).unwrap_or("")));
        program
            .and_then(Path::file_name)
            .is_some_and(|n| n == "worker")
            || args.get(1) == Some(&&b"worker"[..])
    })
}

/// Pids whose parent is `parent` (from `/proc/<pid>/stat`).
pub fn children_of(parent: u32) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
                // The command name (field 2) is in parentheses and may hold spaces.
                stat.rsplit_once(')')
                    .and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok())
                    == Some(parent)
            })
        })
        .collect()
}

pub fn wait_with_timeout(child: &mut Child, timeout: Duration) -> Option<std::process::ExitStatus> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().expect("wait") {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}
