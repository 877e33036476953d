//! Speed of plain simulation: 4000 samples of the bump study's 2-DOF model
//! (exact FOH recurrence), of the 11-DOF model, of a nonlinear
//! augmentation through RK4, and of the muscle reflex both through the
//! delayed recurrence (what `simulate` runs) and through RK4.

use biodyn::model::effects::{augment, Effect};
use biodyn::model::library::{bump_2dof_for_mass, qassem_11dof};
use biodyn::sim::{nonlinear, simulate, Discrete, DEFAULT_OVERSAMPLE};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;

const N: usize = 4000;

fn input() -> Vec<f64> {
    (0..N)
        .map(|k| (k as f64 * 0.02).sin() * (-((k as f64 - 800.0) / 300.0).powi(2)).exp())
        .collect()
}

fn bench(c: &mut Criterion) {
    let u = input();
    let mut g = c.benchmark_group("sim");
    g.throughput(Throughput::Elements(N as u64));
    let two = bump_2dof_for_mass(80.0);
    g.bench_function("simulate_2dof_4000", |b| {
        b.iter(|| simulate(&two, 1000.0, black_box(&u)).unwrap())
    });
    let d = Discrete::new(&two, &two.values(), 1e-3).unwrap();
    g.bench_function("recurrence_only_2dof_4000", |b| {
        let mut out = vec![vec![0.0; N]; 2];
        b.iter(|| d.run_into(black_box(&u), &mut out))
    });
    let eleven = qassem_11dof();
    g.bench_function("simulate_11dof_4000", |b| {
        b.iter(|| simulate(&eleven, 1000.0, black_box(&u)).unwrap())
    });
    let hard = augment(&two, Effect::SeatNonlinearity).unwrap();
    g.bench_function("simulate_2dof_seat_nonlinearity_rk4x8_4000", |b| {
        b.iter(|| simulate(&hard, 1000.0, black_box(&u)).unwrap())
    });
    let reflex = augment(&two, Effect::MuscleReflex).unwrap();
    g.bench_function("simulate_2dof_muscle_reflex_delayed_4000", |b| {
        b.iter(|| simulate(&reflex, 1000.0, black_box(&u)).unwrap())
    });
    g.bench_function("simulate_2dof_muscle_reflex_rk4x8_4000", |b| {
        let v = reflex.values();
        b.iter(|| {
            nonlinear::simulate(&reflex, &v, 1000.0, black_box(&u), DEFAULT_OVERSAMPLE).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
