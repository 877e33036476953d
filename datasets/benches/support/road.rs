//! Issue 12's road rides and the CLI's trial-by-trial plan for them, shared
//! by the road fit bench and the tracked workloads.

use biodyn::fit::{
    trials, Criterion as Crit, ModelSpec, MultiStartOptions, Objective, TargetStore, TargetView,
    TrialPlan,
};
use biodyn::preprocess::PreprocessOptions;
use datasets::generate::{generate, Options};
use datasets::session::Session;
use std::path::{Path, PathBuf};

/// Writes the rides (`datasets generate road30`, seed 0) to `dir`.
pub fn write_rides(dir: &Path) {
    let gen = generate(Session::Road30, &Options::base(0)).unwrap();
    let key = dir.with_extension("key.json");
    datasets::output::write(&gen, dir, &key, false).unwrap();
}

/// The rides' directory, and the temporary directory holding it when made here.
fn rides() -> (PathBuf, Option<tempfile::TempDir>) {
    if let Some(dir) = std::env::var_os("ROAD_FIT_DATASET") {
        return (PathBuf::from(dir), None);
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("road30");
    write_rides(&dir);
    (dir, Some(tmp))
}

/// The rides' trial targets, loaded as `coordinator fit` loads them
/// (`--align auto`), and the temporary directory they were written to.
pub fn store() -> (TargetStore, Option<tempfile::TempDir>) {
    let (dir, tmp) = rides();
    let (store, _) = TargetStore::load_with(&dir, false, &PreprocessOptions::default()).unwrap();
    (store, tmp)
}

/// Boileau & Rakheja's model fitted trial by trial with `starts` starts
/// per subject and the CLI's defaults: `--criterion pcc`, every model site
/// the data have weighted 1.
pub fn plan(view: &TargetView, starts: usize) -> TrialPlan {
    let spec = ModelSpec::named("boileau-rakheja-4dof");
    let m = spec.build(view, 0).unwrap();
    let free_idx = m.free_indices();
    TrialPlan {
        model: spec.clone(),
        free: free_idx.iter().map(|&i| m.params[i].name.clone()).collect(),
        defaults: free_idx.iter().map(|&i| m.params[i].value).collect(),
        groups: trials::subject_groups(view),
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
    }
}
