//! The road30 rides (ISO 8608 roads, no dominant event) fitted trial by
//! trial: Boileau & Rakheja's 4-DOF model recovered from a generated set
//! with the measurement chain on (issue 12, "Done when").

use biodyn::fit::{
    fit_groups, trials, Criterion, ModelSpec, MultiStartOptions, Objective, TargetStore, TrialPlan,
};
use biodyn::preprocess::{preprocess, Mode, PreprocessOptions};
use biodyn::work::LocalBackend;
use datasets::campaign::CampaignKind;
use datasets::generate::{generate, Options};

const CHANNELS: [&str; 3] = ["lower_torso", "upper_torso", "head"];

/// Mean over trials of each channel's NRMSD.
fn mean_rmsd(scores: &[biodyn::fit::PointScore]) -> Vec<f64> {
    (0..CHANNELS.len())
        .map(|c| scores.iter().map(|s| s.rmsd[c]).sum::<f64>() / scores.len() as f64)
        .collect()
}

fn recovers(model: &str, kind: CampaignKind) {
    let gen = generate(
        kind,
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
    assert_eq!(pre.mode.mode, Mode::Continuous, "{}", pre.mode.reason);
    let store = TargetStore::from_preprocessed(ds, &pre, false).unwrap();
    let view = store.view();
    assert_eq!(view.index.targets.len(), 9);
    let spec = ModelSpec::named(model);
    let m = spec.build(&view, 0).unwrap();
    let free: Vec<String> = m
        .free_indices()
        .iter()
        .map(|&i| m.params[i].name.clone())
        .collect();
    let defaults: Vec<f64> = m
        .free_indices()
        .iter()
        .map(|&i| m.params[i].value)
        .collect();
    let objective = Objective {
        criterion: Criterion::Rmsd,
        weights: CHANNELS.iter().map(|c| (c.to_string(), 1.0)).collect(),
    };
    let plan = TrialPlan {
        model: spec.clone(),
        free: free.clone(),
        defaults,
        groups: trials::subject_groups(&view),
        objective: objective.clone(),
        options: MultiStartOptions::default(),
    };
    let mut backend = LocalBackend { view: view.clone() };
    let fits = fit_groups(&plan, &mut backend, &mut |_| {}).unwrap();
    let per_trial = trials::fit_per_trial(&plan, &view, &fits, &mut backend, &mut |_| {}).unwrap();
    let subject = &fits[0];
    assert_eq!(subject.group.id, "S01");
    let key = &gen.key.subjects[0].params;
    let truth: Vec<f64> = free.iter().map(|n| key[n]).collect();
    let truth_scores = trials::score_group(
        &spec,
        &view,
        &subject.group.targets,
        &free,
        &truth,
        &objective,
    )
    .unwrap();
    let (got, want) = (mean_rmsd(&subject.fit.scores), mean_rmsd(&truth_scores));
    for (c, (g, w)) in CHANNELS.iter().zip(got.iter().zip(&want)) {
        assert!(
            g <= &(w * 1.01),
            "{model} {c}: NRMSD {g} vs the truth's {w}"
        );
    }
    // Honest uncertainty: the spread of the per-trial fits.
    let per: Vec<&Vec<f64>> = per_trial.iter().map(|f| &f.fit.best).collect();
    assert_eq!(per.len(), 9);
    let mut determined = 0;
    for (i, name) in free.iter().enumerate() {
        let v: Vec<f64> = per.iter().map(|p| p[i]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        let cv = sd / mean;
        let fitted = subject.fit.best[i];
        let err = (fitted - truth[i]) / truth[i];
        eprintln!(
            "{model} {name}: fitted {fitted:.1}, key {:.1} ({:+.1} %), per-trial SD {:.1} %",
            truth[i],
            100.0 * err,
            100.0 * cv
        );
        if cv < 0.05 {
            determined += 1;
            assert!(
                err.abs() < 0.05,
                "{model} {name}: {:+.1} % off the key",
                100.0 * err
            );
        }
    }
    eprintln!(
        "{model}: NRMSD fit {got:?} truth {want:?}; {determined} of {} well determined",
        free.len()
    );
    assert!(determined >= 1, "{model}: no parameter is determined");
}

#[test]
fn boileau_rakheja_is_recovered_from_road30_rides() {
    recovers("boileau-rakheja-4dof", CampaignKind::Road30);
}
