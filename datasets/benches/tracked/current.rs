//! The tracked workloads that use the library's current interfaces (not
//! built by the history script against old commits).

use crate::{armax_data, bump, dataset_support, ipc_support, road, Prepared, Workload};
use biodyn::armax::{fit, ArmaxOptions};
use biodyn::fit::lm::TrialSet;
use biodyn::fit::{LmJob, ModelSpec, PolishJob};
use biodyn::ipc::Pool;
use biodyn::model::effects::Effect;
use biodyn::preprocess::{preprocess, PreprocessOptions};
use biodyn::work::Item;
use std::hint::black_box;

/// The one-thread work item of the bump fit: 1024 grid points of the
/// 2-DOF model (discretise, simulate, score two channels).
fn grid_item() -> Prepared {
    let store = bump::store();
    let job = bump::grid_job(1024);
    let units = (1024 * crate::kernel::N) as f64;
    let run = move || {
        black_box(black_box(&job).evaluate(&store.view()).unwrap());
    };
    (units, Box::new(run))
}

/// The road fit's continuous kernel: one simulation and scoring of
/// Boileau & Rakheja's model on the first 64 s ride at its defaults.
fn continuous_kernel() -> Prepared {
    // The set borrows the store for the rest of the process.
    let store: &'static _ = Box::leak(Box::new(road::store().0));
    let view = store.view();
    let plan = road::plan(&view, 1);
    let ride = plan.groups[0].targets[0];
    let units = view.index.targets[ride].len as f64;
    let set = TrialSet::new(&plan.model, &view, &[ride], &plan.free, &plan.objective).unwrap();
    let point = plan.defaults;
    let run = move || {
        black_box(set.cost(black_box(&point)).unwrap());
    };
    (units, Box::new(run))
}

/// One Levenberg–Marquardt iteration of the road fit (its normal
/// equations, the damped steps, the scores) on the first ride, from the
/// defaults.
fn lm_iteration() -> Prepared {
    let (store, tmp) = road::store();
    let view = store.view();
    let plan = road::plan(&view, 1);
    let (lower, upper) = plan.bounds();
    let job = LmJob {
        model: plan.model.clone(),
        targets: plan.groups[0].targets[..1].to_vec(),
        free: plan.free.clone(),
        start: plan.defaults.clone(),
        lower,
        upper,
        max_iters: 1,
        objective: plan.objective.clone(),
    };
    let fit = job.evaluate(&view).unwrap();
    let run = move || {
        let _keep = &tmp;
        black_box(black_box(&job).evaluate(&store.view()).unwrap());
    };
    (fit.evaluations as f64, Box::new(run))
}

/// One ARMAX candidate: ARMAX(8,8,3,2) on three 60 s trials at 62.5 Hz.
fn armax_candidate() -> Prepared {
    let (truth, data) = armax_data::seed003_like_data();
    let orders = truth.orders();
    let options = ArmaxOptions::default();
    let units = data.iter().map(|d| d.len()).sum::<usize>() as f64;
    let run = move || {
        black_box(fit(black_box(&data), orders, &options).unwrap());
    };
    (units, Box::new(run))
}

/// The preprocessing of one bump trial: 3 channels × 4000 samples at 1 kHz.
fn preprocess_trial() -> Prepared {
    let ds = dataset_support::synthetic(&["seat", "trunk", "head"], 1000.0, 1, 1, 4000, 7);
    let opts = PreprocessOptions::default();
    let run = move || {
        black_box(preprocess(black_box(&ds), &opts).unwrap());
    };
    (3.0 * 4000.0, Box::new(run))
}

/// A diagnosis candidate's refit: the polish of the bump model with the
/// muscle reflex added, every parameter free within ×/÷ 2 of its value.
fn candidate_refit() -> Prepared {
    let store = bump::store();
    let view = store.view();
    let model = ModelSpec {
        effects: vec![Effect::MuscleReflex],
        ..ModelSpec::named("bump-2dof")
    };
    let m = model.build(&view, 0).unwrap();
    let free_idx = m.free_indices();
    let start: Vec<f64> = free_idx.iter().map(|&i| m.params[i].value).collect();
    let job = PolishJob {
        model,
        target: 0,
        free: free_idx.iter().map(|&i| m.params[i].name.clone()).collect(),
        lower: start.iter().map(|v| v / 2.0).collect(),
        upper: start.iter().map(|v| v * 2.0).collect(),
        start,
        max_iters: 20,
        objective: bump::grid_job(1).objective,
    };
    let polished = job.evaluate(&view).unwrap();
    let run = move || {
        black_box(black_box(&job).evaluate(&store.view()).unwrap());
    };
    (polished.evaluations as f64, Box::new(run))
}

/// The worker round trip: one one-point grid item of 50 samples through a
/// pool of one worker process over iceoryx2 (the coordinator's side).
fn worker_round_trip() -> Prepared {
    let mut pool = Pool::start(ipc_support::options(1), ipc_support::store(50)).unwrap();
    let job = ipc_support::job(1, 1);
    let run = move || {
        black_box(pool.run(vec![job.clone()], &|_, _| {}).unwrap());
    };
    (1.0, Box::new(run))
}

pub fn workloads() -> Vec<Workload> {
    let w = |name, group, unit, runs, prepare| Workload {
        name,
        group,
        unit,
        runs,
        gated: true,
        prepare,
    };
    vec![
        w(
            "bump_grid_item_1_thread_1024_sets_4000_samples",
            "bump",
            "sample and set",
            1,
            grid_item,
        ),
        w(
            "road_continuous_kernel_64s_512hz",
            "road",
            "sample",
            2,
            continuous_kernel,
        ),
        w(
            "road_lm_iteration_64s_512hz",
            "road",
            "trial simulation",
            1,
            lm_iteration,
        ),
        w(
            "armax_candidate_8_8_3_2_3x3750",
            "armax",
            "sample",
            1,
            armax_candidate,
        ),
        w(
            "preprocess_trial_3x4000",
            "preprocess",
            "channel sample",
            2,
            preprocess_trial,
        ),
        w(
            "diagnose_candidate_refit_muscle_reflex",
            "diagnose",
            "evaluation",
            1,
            candidate_refit,
        ),
        Workload {
            gated: false,
            ..w(
                "ipc_worker_round_trip_1_item",
                "ipc",
                "round trip",
                5,
                worker_round_trip,
            )
        },
    ]
}
