//! Speed of issue 12's road fit: Boileau & Rakheja's 8 free stiffnesses
//! and dampings fitted trial by trial (multi-start Levenberg–Marquardt) to
//! a road30 set, 9 rides × 64 s at 512 Hz, in process on the default rayon
//! pool, with the options of `coordinator fit --dataset R --model
//! boileau-rakheja-4dof` left at their defaults (criterion `pcc`, every
//! model site the data have weighted 1, the default starts); and one start
//! alone, the job `benches/python/road_fit_scipy.py` times the scipy way.
//!
//! The rides are read from disk as the CLI reads them: the directory in
//! `ROAD_FIT_DATASET` (as `scripts/speed-bench.sh` sets it, so the bench,
//! the CLI and the scipy script time the same files), else `datasets
//! generate road30` (seed 0) written to a temporary directory.
//!
//! `cargo bench -p datasets --bench road_fit -- --warm-up-time 1 --measurement-time 2`

#[path = "support/road.rs"]
#[allow(dead_code)] // `write_rides` is for the tracked workloads
mod road;

use biodyn::fit::{fit_groups, MultiStartOptions};
use biodyn::work::LocalBackend;
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let (store, _tmp) = road::store();
    let view = store.view();
    let plan = |starts: usize| road::plan(&view, starts);
    let mut g = c.benchmark_group("road_fit");
    g.sample_size(10);
    for (name, starts) in [
        ("boileau_rakheja_9x64s_one_start", 1),
        (
            "boileau_rakheja_9x64s_default_starts",
            MultiStartOptions::default().starts,
        ),
    ] {
        let plan = plan(starts);
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut backend = LocalBackend { view: view.clone() };
                fit_groups(&plan, &mut backend, &mut |_| {}).unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
