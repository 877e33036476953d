//! Cost of the process transport: publishing an 8 MB target store, starting
//! a pool (spawn, hand-over, zero-copy read, hello), and dispatching items
//! through the pool compared with computing the same job in-process.

#[path = "../tests/ipc_support/mod.rs"]
mod ipc_support;

use biodyn::fit::{
    fit_targets, FitOptions, FitPlan, ModelSpec, Objective, TargetStore, TargetView,
};
use biodyn::ipc::ports::{StorePublisher, StoreSubscriber};
use biodyn::ipc::{Pool, PoolBackend, RunSpec};
use biodyn::jobs::handle;
use biodyn::work::LocalBackend;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

/// 8 MiB of values: one target of 209 715 samples × 5 series.
const STORE_SAMPLES: usize = 8 * 1024 * 1024 / 8 / 5;

fn store_publish(c: &mut Criterion) {
    let (index, data) = ipc_support::store(STORE_SAMPLES);
    let spec = RunSpec::unique(1);
    let node = spec.node().expect("node");
    let publisher =
        StorePublisher::create(&node, &spec, index.len(), data.len()).expect("publisher");
    let subscriber = StoreSubscriber::create(&node, &spec).expect("subscriber");
    let mut group = c.benchmark_group("ipc_store");
    group.bench_function(BenchmarkId::new("publish_and_receive", "8MiB"), |b| {
        b.iter(|| {
            publisher
                .publish(black_box(&index), black_box(&data))
                .expect("published");
            let store = subscriber
                .try_receive()
                .expect("received")
                .expect("arrived");
            black_box(store.data()[data.len() - 1])
        })
    });
    group.finish();
    drop((subscriber, publisher, node));
    spec.remove_leftovers().expect("cleaned up");
}

fn pool_start(c: &mut Criterion) {
    let store = ipc_support::store(STORE_SAMPLES);
    let mut group = c.benchmark_group("ipc_pool");
    group.sample_size(10);
    group.bench_function(BenchmarkId::new("start_and_stop", "1worker_8MiB"), |b| {
        b.iter(|| {
            let pool =
                Pool::start(ipc_support::options(1), black_box(store.clone())).expect("started");
            drop(pool)
        })
    });
    group.finish();
}

fn dispatch(c: &mut Criterion) {
    // A tiny job (one parameter point, 50 samples), so the transport dominates.
    let store = ipc_support::store(50);
    let job = ipc_support::job(1, 1);
    let view = TargetView::from_parts(&store.0, &store.1).expect("view");
    let mut group = c.benchmark_group("ipc_dispatch");
    group.bench_function(BenchmarkId::new("in_process_handle", 1), |b| {
        b.iter(|| handle(black_box(&job), &view).expect("job"))
    });
    for workers in [1, 2] {
        let mut pool = Pool::start(ipc_support::options(workers), store.clone()).expect("pool");
        for items in [1, 64] {
            let label = format!("{workers}workers");
            group.bench_function(BenchmarkId::new(label, items), |b| {
                b.iter(|| {
                    pool.run(vec![job.clone(); items], &|_, _| {})
                        .expect("results")
                })
            });
        }
    }
    group.finish();
}

/// The whole 2-DOF population fit of the bundled campaign (grid levels and
/// polish, default options) through a pool of 1 and of 2 workers.
fn population_fit(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/bump40");
    let (store, _) =
        TargetStore::load(&dir, false, biodyn::preprocess::Align::Auto).expect("bundled campaign");
    let model = ModelSpec::named("bump-2dof");
    let view = store.view();
    let m = model.build(&view, 0).expect("model");
    let free: Vec<String> = m
        .free_indices()
        .iter()
        .map(|&i| m.params[i].name.clone())
        .collect();
    let plan = FitPlan {
        defaults: free.iter().map(|n| m.param(n).expect("param")).collect(),
        free,
        model,
        targets: vec![0],
        objective: Objective::pcc(&["trunk", "head"]),
        options: FitOptions::default(),
    };
    let mut group = c.benchmark_group("population_fit");
    group.sample_size(10);
    group.bench_function(BenchmarkId::new("in_process", "rayon"), |b| {
        b.iter(|| {
            fit_targets(&plan, &mut LocalBackend { view: store.view() }, &mut |_| {}).expect("fit")
        })
    });
    for workers in [1, 2] {
        let mut pool = Pool::start(ipc_support::options(workers), store.to_parts()).expect("pool");
        let mut exec = PoolBackend {
            pool: &mut pool,
            progress: &|_, _| {},
        };
        group.bench_function(BenchmarkId::new("workers", workers), |b| {
            b.iter(|| fit_targets(&plan, &mut exec, &mut |_| {}).expect("fit"))
        });
    }
    group.finish();
}

criterion_group!(benches, store_publish, pool_start, dispatch, population_fit);
criterion_main!(benches);
