//! Rides fitted trial by trial: Boileau &
//! Rakheja's 4-DOF model on a generated road30 set (ISO 8608 roads, no
//! dominant event, measurement chain on), Wan & Schimmels' on a generated
//! sth62 set (seat-to-head only). The fit must reach the key's residual;
//! every parameter the report calls determined (honest uncertainty: the
//! larger of the per-trial fits' spread and the spread of equally good
//! starts, below 5 %) must lie within 5 % of the key; the rest are reported
//! weakly identified with that uncertainty and their strongest correlation.
//! The determined set may not shrink below the parameters these rides
//! identify (Boileau & Rakheja's k3 and c3 — the unmeasured pelvis leaves
//! k1, c1, k2, c2 in two equally good valleys —, Wan & Schimmels' k1): an
//! uncertainty grown wide would otherwise remove every check silently.

use biodyn::fit::assessment::{roads, Assessment};
use biodyn::fit::{
    appraisal, fit_groups, trial_report, trials, Criterion, ModelSpec, MultiStartOptions,
    Objective, TargetStore, TrialPlan,
};
use biodyn::preprocess::{preprocess, Mode, PreprocessOptions};
use biodyn::work::LocalBackend;
use datasets::generate::{generate, Options};
use datasets::session::Session;

/// Mean over trials of each channel's NRMSD.
fn mean_rmsd(scores: &[biodyn::fit::PointScore], channels: usize) -> Vec<f64> {
    (0..channels)
        .map(|c| scores.iter().map(|s| s.rmsd[c]).sum::<f64>() / scores.len() as f64)
        .collect()
}

/// Fits `model` to session `kind` (seed 0) and checks the rule above:
/// every parameter the report calls determined within 5 % of the key, and
/// every one of `identifiable` among them.
fn recovers(model: &str, kind: Session, trials_expected: usize, identifiable: &[&str]) {
    let gen = generate(kind, &Options::base(0)).unwrap();
    let ds = &gen.dataset;
    let pre = preprocess(ds, &PreprocessOptions::default()).unwrap();
    assert_eq!(
        pre.header.mode.mode,
        Mode::Continuous,
        "{}",
        pre.header.mode.reason
    );
    let store = TargetStore::from_preprocessed(ds, &pre, false).unwrap();
    let view = store.view();
    assert_eq!(view.index.targets.len(), trials_expected);
    let spec = ModelSpec::named(model);
    let m = spec.build(&view, 0).unwrap();
    let channels: Vec<String> = view
        .index
        .channels
        .iter()
        .filter(|c| m.site_index(c).is_ok())
        .cloned()
        .collect();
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
        weights: channels.iter().map(|c| (c.clone(), 1.0)).collect(),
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
    assert_eq!(per_trial.len(), trials_expected);
    let subject = &fits[0];
    assert_eq!(subject.group.id, "S01");
    let key = &gen.key.subjects[0].params;
    let truth: Vec<f64> = free.iter().map(|n| key[n]).collect();
    let score = |values: &[f64]| {
        trials::score_group(
            &spec,
            &view,
            &subject.group.targets,
            &free,
            values,
            &objective,
        )
        .unwrap()
    };
    let (got, want) = (
        mean_rmsd(&subject.fit.scores, channels.len()),
        mean_rmsd(&score(&truth), channels.len()),
    );
    for (c, (g, w)) in channels.iter().zip(got.iter().zip(&want)) {
        assert!(
            g <= &(w * 1.01),
            "{model} {c}: NRMSD {g} vs the truth's {w}"
        );
    }
    // The report's verdict on every parameter.
    let road_of = roads(&ds.manifest);
    let ids: Vec<String> = subject
        .group
        .targets
        .iter()
        .map(|&t| view.meta(t).unwrap().id.clone())
        .collect();
    let published = Assessment::new(model, "published", &ids, &channels, &score(&[]), &road_of);
    let all: Vec<_> = fits.iter().cloned().chain(per_trial).collect();
    let fitted = appraisal::appraise_trials(&plan, &view, all).unwrap();
    let report = trial_report::assemble(&plan, &fitted, published, &road_of).unwrap();
    let params = &report.subjects["S01"].parameters;
    let mut determined = Vec::new();
    for (i, name) in free.iter().enumerate() {
        let p = &params[name];
        let err = (p.value - truth[i]) / truth[i];
        let (with, rho) = p.most_correlated.clone().unwrap();
        eprintln!(
            "{model} {name}: fitted {:.1}, key {:.1} ({:+.1} %), uncertainty {:.1} % \
             (per-trial SD {:.1} %, start spread {:.1} %), most correlated {with} {rho:+.2}",
            p.value,
            truth[i],
            100.0 * err,
            100.0 * p.rel_uncertainty,
            100.0 * p.per_trial_sd.unwrap() / p.per_trial_mean.unwrap(),
            100.0 * p.start_spread,
        );
        assert!(p.rel_uncertainty.is_finite() && rho.is_finite());
        if p.determined {
            determined.push(name.as_str());
            assert!(
                err.abs() < 0.05,
                "{model} {name}: determined but {:+.1} % off the key",
                100.0 * err
            );
        }
    }
    eprintln!(
        "{model}: NRMSD fit {got:?} truth {want:?}; determined {determined:?} of {}",
        free.len()
    );
    assert!(
        !determined.is_empty(),
        "{model}: no parameter is determined, so nothing was checked against the key"
    );
    let missing: Vec<&&str> = identifiable
        .iter()
        .filter(|n| !determined.contains(n))
        .collect();
    assert!(
        missing.is_empty(),
        "{model}: {missing:?} identifiable on these rides but not called determined (determined: {determined:?})"
    );
}

#[test]
fn boileau_rakheja_is_recovered_from_road30_rides() {
    recovers("boileau-rakheja-4dof", Session::Road30, 9, &["k3", "c3"]);
}

#[test]
fn wan_schimmels_is_recovered_from_sth62_rides() {
    recovers("wan-schimmels-4dof", Session::Sth62, 3, &["k1"]);
}
