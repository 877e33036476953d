//! ARMAX estimation speed at seed 003's scale: ARMAX(8,8,3,2) on three 60 s trials at 62.5 Hz,
//! a small order search (18 candidates) on the same data, and issue 12's order search
//! (`na=1..6,nb=1..5,nc=0..3,nk=0..3`, 480 candidates) on the random-vibration set of
//! tests/armax_continuous.rs, in parallel as the workers run it (no process start-up or IPC).

#[path = "support/armax.rs"]
mod armax_data;
#[path = "../tests/armax_support/mod.rs"]
mod armax_support;
#[path = "../tests/armax_support/vibration.rs"]
mod vibration;

use armax_data::{seed003_like_data, FS_HZ, TRIAL_SECONDS};
use biodyn::armax::search::{common_start, grid, rank, Criterion};
use biodyn::armax::{fit, ArmaxData, ArmaxFit, ArmaxOptions};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion as Bench};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use std::hint::black_box;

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
