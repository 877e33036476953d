//! Loading a dataset of bench size: 120 trials x 4 channels x 4000 samples
//! (12 subjects x 10 trials at 1 kHz), written once to a temp dir, both with
//! 4 decimals (as the generator writes) and with shortest round-trip text.

#[path = "../tests/dataset_support/mod.rs"]
mod dataset_support;

use biodyn::dataset::{read, write, WriteOptions};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

fn load(c: &mut Criterion) {
    let ds = dataset_support::synthetic(
        &["seat", "pelvis", "trunk", "head"],
        1000.0,
        12,
        10,
        4000,
        1,
    );
    let root = tempfile::tempdir().expect("temp dir");
    let mut group = c.benchmark_group("dataset_read");
    group.sample_size(10);
    for (label, decimals) in [("decimals4", Some(4)), ("shortest", None)] {
        let dir = root.path().join(label);
        write(
            &dir,
            &ds,
            &WriteOptions {
                decimals,
                overwrite: false,
            },
        )
        .expect("written");
        group.bench_with_input(BenchmarkId::new(label, "120x4x4000"), &dir, |b, dir| {
            b.iter(|| read(black_box(dir)).expect("valid"))
        });
    }
    group.finish();
}

criterion_group!(benches, load);
criterion_main!(benches);
