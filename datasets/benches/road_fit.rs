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

use biodyn::fit::{
    fit_groups, trials, Criterion as Crit, ModelSpec, MultiStartOptions, Objective, TargetStore,
    TrialPlan,
};
use biodyn::preprocess::PreprocessOptions;
use biodyn::work::LocalBackend;
use criterion::{criterion_group, criterion_main, Criterion};
use datasets::campaign::CampaignKind;
use datasets::generate::{generate, Options};
use std::path::PathBuf;

/// The rides' directory, and the temporary directory holding it when made here.
fn rides() -> (PathBuf, Option<tempfile::TempDir>) {
    if let Some(dir) = std::env::var_os("ROAD_FIT_DATASET") {
        return (PathBuf::from(dir), None);
    }
    let gen = generate(CampaignKind::Road30, &Options::base(0)).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("road30");
    datasets::output::write(&gen, &dir, &tmp.path().join("road30.key.json"), false).unwrap();
    (dir, Some(tmp))
}

fn bench(c: &mut Criterion) {
    let (dir, _tmp) = rides();
    // `coordinator fit`'s loading: trial targets, `--align auto`.
    let (store, _) = TargetStore::load_with(&dir, false, &PreprocessOptions::default()).unwrap();
    let view = store.view();
    let spec = ModelSpec::named("boileau-rakheja-4dof");
    let m = spec.build(&view, 0).unwrap();
    let free_idx = m.free_indices();
    let plan = |starts: usize| TrialPlan {
        model: spec.clone(),
        free: free_idx.iter().map(|&i| m.params[i].name.clone()).collect(),
        defaults: free_idx.iter().map(|&i| m.params[i].value).collect(),
        groups: trials::subject_groups(&view),
        // The CLI's defaults: `--criterion pcc`, every model site the data have.
        objective: Objective {
            criterion: Crit::Pcc,
            weights: view
                .index
                .channels
                .iter()
                .filter(|c| m.site_index(c).is_ok())
                .map(|c| (c.clone(), 1.0))
                .collect(),
        },
        options: MultiStartOptions {
            starts,
            ..MultiStartOptions::default()
        },
    };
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
