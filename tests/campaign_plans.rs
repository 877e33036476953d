//! Bad campaign plans are refused before any work, naming the plan's file,
//! the line and what was expected.

mod campaign_support;
mod ipc_support;

use campaign_support::*;

/// Runs `plan` and returns stderr; asserts the run failed and did nothing.
fn refused(root: &std::path::Path, plan: &str) -> String {
    let p = write_plan(root, plan);
    let dir = root.join("c");
    let out = run(&p, &dir);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "accepted: {plan}");
    assert!(!dir.exists(), "work started for: {plan}");
    err
}

#[test]
fn bad_plans_are_refused_with_file_line_and_expectation() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_dataset(tmp.path(), "pop-a", 1);
    let head = "datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\"]\n";
    let cases: &[(String, &str, &str)] = &[
        (
            format!("{head}[analysis.fit\nlevels = 2\n"),
            "plan.toml:3:",
            "expected",
        ),
        (
            format!("{head}[analysis.fit]\n[analysis.fitt]\n"),
            "plan.toml:4:",
            "unknown analysis `fitt`: expected one of fit, diagnose, armax, assess",
        ),
        (
            "datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\",\n  \"bump-9dof\"]\n[analysis.fit]\n"
                .to_string(),
            "plan.toml:3:",
            "unknown model `bump-9dof`: expected one of bump-2dof",
        ),
        (
            format!(
                "{head}effects = [[], [\"seat-nonlinearity\", \"neck-wobble\"]]\n[analysis.fit]\n"
            ),
            "plan.toml:3:",
            "unknown effect `neck-wobble`",
        ),
        (
            "models = [\"bump-2dof\"]\ndatasets = [\"pop-a\", \"missing\"]\n[analysis.fit]\n"
                .to_string(),
            "plan.toml:2:",
            "missing: expected a wbv-dataset/1 directory",
        ),
        (
            "models = [\"bump-2dof\"]\ndatasets = [\"nothing-*\"]\n[analysis.fit]\n".to_string(),
            "plan.toml:2:",
            "matches no directory",
        ),
        (
            format!("{head}[analysis.fit]\nlevels = 2\nlevles = 3\n"),
            "plan.toml:5:",
            "option `levles` of analysis `fit`",
        ),
        (
            format!("{head}[analysis.fit]\nlevels = \"many\"\n"),
            "plan.toml:4:",
            "option `levels` of analysis `fit`",
        ),
        (
            format!("{head}[analysis.fit]\nout = \"x.json\"\n"),
            "plan.toml:4:",
            "option `out` of analysis `fit` is set by the campaign",
        ),
        (
            format!("{head}modles = [\"x\"]\n[analysis.fit]\n"),
            "plan.toml:3:",
            "unknown field `modles`",
        ),
        (head.to_string(), "plan.toml:1:", "missing field `analysis`"),
        (
            "datasets = [\"pop-a\"]\n[analysis.fit]\n".to_string(),
            "plan.toml:1:",
            "analysis `fit` needs models",
        ),
    ];
    for (plan, at, what) in cases {
        let err = refused(tmp.path(), plan);
        assert!(err.contains(at), "{plan}\n→ {err}\n(expected {at})");
        assert!(err.contains(what), "{plan}\n→ {err}\n(expected {what})");
    }
}
