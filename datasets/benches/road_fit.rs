//! Speed of issue 12's road fit: Boileau & Rakheja's 8 free stiffnesses
//! and dampings fitted trial by trial (multi-start Levenberg–Marquardt, the
//! default 8 starts) to a generated road30 set, 9 rides × 64 s at 512 Hz,
//! in process on the default rayon pool; and one start alone, the job
//! `benches/python/road_fit_scipy.py` times the scipy way.
//!
//! `cargo bench -p datasets --bench road_fit -- --warm-up-time 1 --measurement-time 2`

use biodyn::fit::{
    fit_groups, trials, Criterion as Crit, ModelSpec, MultiStartOptions, Objective, TargetStore,
    TrialPlan,
};
use biodyn::preprocess::{preprocess, PreprocessOptions};
use biodyn::work::LocalBackend;
use criterion::{criterion_group, criterion_main, Criterion};
use datasets::campaign::CampaignKind;
use datasets::generate::{generate, Options};

fn bench(c: &mut Criterion) {
    let gen = generate(
        CampaignKind::Road30,
        &Options {
            seed: 0,
            effects: Vec::new(),
            params: Vec::new(),
            noise_free: false,
            subjects: None,
        },
    )
    .unwrap();
    let ds = &gen.dataset;
    let pre = preprocess(ds, &PreprocessOptions::default()).unwrap();
    let store = TargetStore::from_preprocessed(ds, &pre, false).unwrap();
    let view = store.view();
    let spec = ModelSpec::named("boileau-rakheja-4dof");
    let m = spec.build(&view, 0).unwrap();
    let free_idx = m.free_indices();
    let plan = |starts: usize| TrialPlan {
        model: spec.clone(),
        free: free_idx.iter().map(|&i| m.params[i].name.clone()).collect(),
        defaults: free_idx.iter().map(|&i| m.params[i].value).collect(),
        groups: trials::subject_groups(&view),
        objective: Objective {
            criterion: Crit::Rmsd,
            weights: ["lower_torso", "upper_torso", "head"]
                .iter()
                .map(|c| (c.to_string(), 1.0))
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
            "boileau_rakheja_9x64s_8_starts",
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
