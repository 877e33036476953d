//! Speed of the diagnosis's data-side work on a 120-trial campaign
//! (15 subjects × 8 trials × 3500 samples): the held-out design (targets,
//! split averages) and the noise floor with its 400-replicate bootstrap
//! null distribution (six parameters). The fits themselves are the fit bench's kernel, run by
//! the workers; the whole diagnosis is timed by `coordinator diagnose`.

#[path = "../tests/dataset_support/mod.rs"]
mod dataset_support;

use biodyn::diagnose::{design, Sensitivity};
use biodyn::preprocess::{preprocess, PreprocessOptions};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let ds = dataset_support::synthetic(&["seat", "trunk", "head"], 1000.0, 15, 8, 3500, 7);
    let pre = preprocess(&ds, &PreprocessOptions::default()).unwrap();
    let mut g = c.benchmark_group("diagnose");
    g.sample_size(10);
    g.bench_function("design_120_trials", |b| {
        b.iter(|| black_box(design(black_box(&ds), &pre, 400).unwrap()))
    });
    let d = design(&ds, &pre, 400).unwrap();
    // Residuals: the outputs themselves (a model predicting zero).
    let view = d.store.view();
    let residuals: Vec<Vec<Vec<Vec<f64>>>> = d
        .subjects
        .iter()
        .map(|s| {
            s.trials
                .iter()
                .map(|&t| {
                    (0..2)
                        .map(|c| view.output(t, c).unwrap().to_vec())
                        .collect()
                })
                .collect()
        })
        .collect();
    let scored = vec!["trunk".to_string(), "head".to_string()];
    // Sensitivities: six smooth, distinct shapes per channel.
    let len = residuals[0][0][0].len();
    let shape = |p: usize, k: usize| -> Vec<Vec<f64>> {
        (0..2)
            .map(|c| {
                (0..len)
                    .map(|t| ((p + 1) as f64 * (t as f64 / 300.0) + (k + c) as f64).sin())
                    .collect()
            })
            .collect()
    };
    let sens: Vec<Sensitivity> = (0..d.subjects.len())
        .map(|_| Sensitivity {
            fit: (0..6).map(|p| shape(p, 0)).collect(),
            test: (0..6).map(|p| shape(p, 1)).collect(),
            fit_energy: vec![1.0, 1.0],
        })
        .collect();
    g.bench_function("floor_and_null_400_splits", |b| {
        b.iter(|| {
            let mut d = d.clone();
            d.set_floor(&scored, black_box(&residuals)).unwrap();
            d.set_null(black_box(&residuals), &sens).unwrap();
            black_box(d.null.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
