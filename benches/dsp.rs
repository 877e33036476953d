//! Speed of the preprocessing hot spots: zero-phase filtering of a bump
//! campaign (seed 000: 120 trials; 4 s at 1 kHz here) and Welch spectra.

use biodyn::dsp::spectrum::{Complex, Welch, WelchOptions};
use biodyn::dsp::ButterworthSpec;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

fn signal(n: usize, phase: f64) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64 / 1000.0;
            (2.0 * std::f64::consts::PI * 6.9 * t + phase).sin()
                + 0.1 * ((i * i) % 89) as f64 / 89.0
        })
        .collect()
}

fn filtfilt_campaign(c: &mut Criterion) {
    let trials: Vec<Vec<f64>> = (0..120).map(|k| signal(4000, k as f64 * 0.1)).collect();
    let mut group = c.benchmark_group("filtfilt_120x4000");
    for order in [2usize, 8] {
        let f = ButterworthSpec {
            order,
            cutoff_hz: 15.0,
        }
        .design(1000.0)
        .unwrap();
        let mut out = vec![0.0; 4000];
        let mut work = Vec::new();
        group.bench_with_input(BenchmarkId::new("order", order), &f, |b, f| {
            b.iter(|| {
                for t in &trials {
                    f.filtfilt_into(black_box(t), &mut out, &mut work).unwrap();
                }
                black_box(out[0])
            })
        });
    }
    group.finish();
}

fn welch(c: &mut Criterion) {
    let x = signal(4000, 0.0);
    let y = signal(4000, 1.0);
    let mut group = c.benchmark_group("welch_4000");
    for nperseg in [256usize, 1024] {
        let mut w = Welch::new(
            1000.0,
            &WelchOptions {
                nperseg,
                noverlap: None,
            },
        )
        .unwrap();
        let n = w.n_freqs();
        let (mut pxx, mut pyy) = (vec![0.0; n], vec![0.0; n]);
        let mut pxy = vec![Complex::new(0.0, 0.0); n];
        group.bench_function(BenchmarkId::new("psd", nperseg), |b| {
            b.iter(|| w.psd_into(black_box(&x), &mut pxx).unwrap())
        });
        group.bench_function(BenchmarkId::new("cross", nperseg), |b| {
            b.iter(|| {
                w.cross_into(black_box(&x), black_box(&y), &mut pxx, &mut pyy, &mut pxy)
                    .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, filtfilt_campaign, welch);
criterion_main!(benches);
