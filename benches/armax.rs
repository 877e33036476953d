//! ARMAX estimation speed at seed 003's scale: ARMAX(8,8,3,2) on three 60 s trials at 62.5 Hz,
//! a small order search (18 candidates) on the same data, and issue 12's order search
//! (`na=1..6,nb=1..5,nc=0..3,nk=0..3`, 480 candidates) on the random-vibration set of
//! tests/armax_continuous.rs, in parallel as the workers run it (no process start-up or IPC).

#[path = "../tests/armax_support/mod.rs"]
mod armax_support;
#[path = "../tests/armax_support/vibration.rs"]
mod vibration;

use biodyn::armax::search::{common_start, grid, rank, Criterion};
use biodyn::armax::{fit, ArmaxData, ArmaxFit, ArmaxModel, ArmaxOptions};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion as Bench};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use std::hint::black_box;

const FS_HZ: f64 = 62.5;
const TRIAL_SECONDS: f64 = 60.0;

/// `Π (1 − 2 r cos(2π f/fs) z^-1 + r² z^-2)` without the leading 1.
fn resonant_poly(pairs: &[(f64, f64)]) -> Vec<f64> {
    let mut p = vec![1.0];
    for &(r, f_hz) in pairs {
        let q = [
            1.0,
            -2.0 * r * (2.0 * std::f64::consts::PI * f_hz / FS_HZ).cos(),
            r * r,
        ];
        let mut next = vec![0.0; p.len() + 2];
        for (i, pi) in p.iter().enumerate() {
            for (j, qj) in q.iter().enumerate() {
                next[i + j] += pi * qj;
            }
        }
        p = next;
    }
    p[1..].to_vec()
}

/// Three trials from an 8-pole system with resonances at 2, 5, 9 and 15 Hz.
fn seed003_like_data() -> (ArmaxModel, Vec<ArmaxData>) {
    let mut c = resonant_poly(&[(0.5, 6.0)]);
    c.push(0.0);
    // (1 + c1 z^-1 + c2 z^-2)(1 − 0.3 z^-1) → third-order C.
    let c = vec![c[0] - 0.3, c[1] - 0.3 * c[0], -0.3 * c[1]];
    let truth = ArmaxModel {
        a: resonant_poly(&[(0.95, 2.0), (0.9, 5.0), (0.85, 9.0), (0.8, 15.0)]),
        b: vec![0.02, 0.05, 0.08, 0.05, 0.02, -0.01, -0.02, -0.01],
        c,
        nk: 2,
    };
    let len = (TRIAL_SECONDS * FS_HZ) as usize;
    let data = armax_support::simulate_trials(&truth, 3, len, 0.05, 2026);
    (truth, data)
}

fn bench_fit(c: &mut Bench) {
    let (truth, data) = seed003_like_data();
    let orders = truth.orders();
    let options = ArmaxOptions::default();
    let once = fit(&data, orders, &options).expect("fit of the bench data");
    let true_theta = [truth.a.clone(), truth.b.clone(), truth.c.clone()].concat();
    let max_err = once
        .parameters
        .iter()
        .zip(&true_theta)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "ARMAX{orders}: {} iterations, {:?}, loss {:.6e}, max |θ - true| {max_err:.3}, fit % {:?}",
        once.iterations, once.termination, once.loss, once.fit_percent_prediction
    );
    let mut group = c.benchmark_group("armax");
    group.sample_size(10);
    group.bench_function(BenchmarkId::new("fit_8_8_3_2", "3x3750"), |bch| {
        bch.iter(|| fit(black_box(&data), black_box(orders), &options).map(|f| f.loss))
    });
    let candidates = grid(6..=8, 6..=8, 2..=3, 2..=2);
    let search_options = ArmaxOptions {
        start: Some(common_start(&candidates)),
        ..ArmaxOptions::default()
    };
    let summary: Vec<String> = candidates
        .iter()
        .map(|&o| {
            let f = fit(&data, o, &search_options).expect("fit of a search candidate");
            format!("{o}: {} it {:?}", f.iterations, f.termination)
        })
        .collect();
    eprintln!("search candidates: {}", summary.join(", "));
    group.bench_function(BenchmarkId::new("search_18_candidates", "3x3750"), |bch| {
        bch.iter(|| {
            let fits: Vec<ArmaxFit> = candidates
                .iter()
                .map(|&o| fit(black_box(&data), o, &search_options))
                .collect::<Result<_, _>>()?;
            rank(&fits, Criterion::Bic).map(|r| r[0].orders)
        })
    });
    group.finish();
}

/// tests/armax_continuous.rs's three 60 s random-vibration trials (same seed, same draws).
fn random_vibration_data() -> Vec<ArmaxData> {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let len = (TRIAL_SECONDS * FS_HZ) as usize;
    let model = vibration::truth();
    (0..3)
        .map(|_| {
            let u = vibration::road_like(&mut rng, len);
            let noise: Vec<f64> = (0..len).map(|_| 0.05 * normal.sample(&mut rng)).collect();
            let y = model.simulate_with_noise(&u, &noise).unwrap();
            ArmaxData::from_channels(u, y).unwrap()
        })
        .collect()
}

fn bench_issue12_search(c: &mut Bench) {
    let data = random_vibration_data();
    let candidates = grid(1..=6, 1..=5, 0..=3, 0..=3);
    let options = ArmaxOptions {
        start: Some(common_start(&candidates)),
        ..ArmaxOptions::default()
    };
    let search = || -> Result<_, _> {
        let fits: Vec<ArmaxFit> = candidates
            .par_iter()
            .map(|&o| fit(black_box(&data), o, &options))
            .collect::<Result<_, _>>()?;
        rank(&fits, Criterion::Bic).map(|r| r[0].orders)
    };
    eprintln!(
        "issue 12 search: BIC picks {}",
        search().expect("the search")
    );
    let mut group = c.benchmark_group("armax");
    group.sample_size(10);
    group.bench_function(BenchmarkId::new("search_480_candidates", "3x3750"), |bch| {
        bch.iter(search)
    });
    group.finish();
}

criterion_group!(benches, bench_fit, bench_issue12_search);
criterion_main!(benches);
