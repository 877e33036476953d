//! Bounded memory (issue 14): a fit worked a few subjects at a time gives
//! the report of the fit with the whole population in memory, byte for
//! byte, whatever the shard size and the number of workers; the streamed
//! targets are the in-memory ones, bit for bit, under every preprocessing
//! option that changes a pass.

mod ipc_support;

use biodyn::preprocess::PreprocessOptions;
use biodyn::targets::{TargetStore, TargetStream};
use ipc_support::build_binaries;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn bump40() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/bump40")
}

/// The streamed store of every subject (with the population's), as
/// `TargetStore::load_with` builds it.
fn streamed(dir: &Path, opts: &PreprocessOptions) -> Option<TargetStore> {
    let (stream, _) = TargetStream::open(dir, opts).unwrap()?;
    let n = stream.subjects().len();
    Some(stream.shard(0..n, true).unwrap())
}

#[test]
fn streamed_targets_are_the_in_memory_targets_bit_for_bit() {
    let variants = [
        PreprocessOptions::default(),
        PreprocessOptions {
            xcorr_max_lag_s: None,
            ..PreprocessOptions::default()
        },
        PreprocessOptions {
            remove_bias: false,
            pre_s: Some(0.2),
            post_s: Some(1.5),
            ..PreprocessOptions::default()
        },
        PreprocessOptions {
            filter: None,
            xcorr_max_lag_s: Some(0.05),
            ..PreprocessOptions::default()
        },
    ];
    for (k, opts) in variants.iter().enumerate() {
        let (memory, _) = TargetStore::load_with(&bump40(), false, opts).unwrap();
        let streamed = streamed(&bump40(), opts).expect("bump40 is transient");
        assert!(memory == streamed, "variant {k}: the targets differ");
    }
}

#[test]
fn shards_hold_the_subjects_of_the_whole_store_in_order() {
    let opts = PreprocessOptions::default();
    let (stream, _) = TargetStream::open(&bump40(), &opts).unwrap().unwrap();
    let whole = stream.shard(0..15, true).unwrap();
    let view = whole.view();
    let mut next = 1;
    for range in [0..4, 4..8, 8..12, 12..15] {
        let shard = stream.shard(range.clone(), false).unwrap();
        let sv = shard.view();
        assert_eq!(sv.index.targets.len(), range.len());
        for t in 0..range.len() {
            let (a, b) = (sv.meta(t).unwrap(), view.meta(next).unwrap());
            assert_eq!((&a.id, a.trials, a.mass_kg), (&b.id, b.trials, b.mass_kg));
            assert!(sv.input(t).unwrap() == view.input(next).unwrap());
            assert!(sv.se(t, 1).unwrap() == view.se(next, 1).unwrap());
            next += 1;
        }
    }
}

#[test]
fn continuous_records_are_left_to_the_in_memory_path() {
    let sth62 = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/sth62");
    let opts = PreprocessOptions::default();
    assert!(TargetStream::open(&sth62, &opts).unwrap().is_none());
}

#[test]
fn a_bad_trial_file_is_named_as_by_the_in_memory_reader() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bad");
    std::fs::create_dir(&dir).unwrap();
    for e in std::fs::read_dir(bump40()).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
    }
    let file = dir.join("S03_T02.csv");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[7] = "0.006,1.0,x,2.0";
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let opts = PreprocessOptions::default();
    let memory = TargetStore::load_with(&dir, false, &opts).unwrap_err();
    let streamed = TargetStream::open(&dir, &opts).err().expect("an error");
    assert_eq!(streamed.to_string(), memory.to_string());
    assert!(
        streamed.to_string().contains("S03_T02.csv:8:"),
        "{streamed}"
    );
}

/// `coordinator fit` on bump40 with a quick search; returns (JSON, table).
fn fit(shard: usize, workers: usize, out: &Path) -> (Vec<u8>, Vec<u8>) {
    let run = Command::new(build_binaries().join("coordinator"))
        .args([
            "fit",
            "--levels",
            "2",
            "--polish-iters",
            "40",
            "--widen-rounds",
            "1",
        ])
        .args(["--shard-subjects", &shard.to_string()])
        .args(["--workers", &workers.to_string(), "--out"])
        .arg(out)
        .stderr(Stdio::null())
        .output()
        .unwrap();
    assert!(run.status.success(), "shard {shard}, {workers} workers");
    (std::fs::read(out).unwrap(), run.stdout)
}

#[test]
fn a_sharded_fit_reports_what_the_in_memory_fit_reports_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = fit(0, 1, &tmp.path().join("whole.json"));
    for (shard, workers) in [(4, 1), (7, 2)] {
        let out = tmp.path().join(format!("s{shard}w{workers}.json"));
        let sharded = fit(shard, workers, &out);
        assert!(
            sharded.0 == whole.0,
            "JSON differs: {shard} subjects per shard, {workers} workers"
        );
        assert!(
            sharded.1 == whole.1,
            "table differs: {shard} subjects per shard, {workers} workers"
        );
    }
}
