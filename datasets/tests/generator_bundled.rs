//! The bundled sets regenerate byte for byte; the same seed gives the same
//! bytes and another seed other data; the command line refuses to overwrite
//! without `--force` and never puts the key inside the dataset.

use datasets::generate::{bundled, generate, Options};
use datasets::session::Session;
use std::path::{Path, PathBuf};
use std::process::Command;

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

#[test]
fn bundled_sets_regenerate_byte_identical() {
    let committed = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    for (kind, opts) in bundled() {
        let gen = generate(kind, &opts).unwrap();
        let (out, key) = (
            tmp.path().join(kind.name()),
            tmp.path().join(format!("{}.key.json", kind.name())),
        );
        datasets::output::write(&gen, &out, &key, false).unwrap();
        let want = committed.join(kind.name());
        let (got_files, want_files) = (files(&out), files(&want));
        assert_eq!(
            got_files.len(),
            want_files.len(),
            "{}: file count",
            kind.name()
        );
        for (g, w) in got_files.iter().zip(&want_files) {
            assert_eq!(g.file_name(), w.file_name());
            assert!(
                std::fs::read(g).unwrap() == std::fs::read(w).unwrap(),
                "{} differs",
                w.display()
            );
        }
        let want_key = committed.join(format!("{}.key.json", kind.name()));
        assert!(
            std::fs::read(&key).unwrap() == std::fs::read(&want_key).unwrap(),
            "{} differs",
            want_key.display()
        );
    }
}

#[test]
fn bump40_key_holds_the_truth_and_the_dataset_does_not() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("bump40");
    let key: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.with_extension("key.json")).unwrap())
            .unwrap();
    assert_eq!(key["effects"][0]["name"], "trunk-flexibility");
    assert_eq!(key["trials"].as_array().unwrap().len(), 120);
    let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    for word in ["trunk-flexibility", "k_spine", "k1"] {
        assert!(!manifest.contains(word), "the manifest gives away `{word}`");
    }
}

#[test]
fn same_seed_same_data_other_seed_other_data() {
    let opts = Options::base;
    let a = generate(Session::Sth62, &opts(5)).unwrap();
    let b = generate(Session::Sth62, &opts(5)).unwrap();
    let c = generate(Session::Sth62, &opts(6)).unwrap();
    assert_eq!(a.dataset, b.dataset);
    assert_ne!(a.dataset.trials[0].channels, c.dataset.trials[0].channels);
}

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_datasets"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn cli_refuses_to_overwrite_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let key = tmp.path().join("s.key.json");
    let args = [
        "generate",
        "sth62",
        "--out",
        out.to_str().unwrap(),
        "--key",
        key.to_str().unwrap(),
    ];
    assert!(cli(&args).status.success());
    let again = cli(&args);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(cli(&forced).status.success());
}

#[test]
fn cli_refuses_a_key_inside_the_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let key = out.join("key.json");
    let r = cli(&[
        "generate",
        "sth62",
        "--out",
        out.to_str().unwrap(),
        "--key",
        key.to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("inside the dataset"));
    assert!(!out.exists());
}

#[test]
fn cli_names_unknown_effects_and_parameters() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, key) = (tmp.path().join("s"), tmp.path().join("k.json"));
    let (o, k) = (out.to_str().unwrap(), key.to_str().unwrap());
    let r = cli(&[
        "generate", "sth62", "--out", o, "--key", k, "--effect", "trunk",
    ]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("unknown effect `trunk`"));
    let r = cli(&[
        "generate",
        "sth62",
        "--out",
        o,
        "--key",
        k,
        "--effect-param",
        "k_spine=1",
    ]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("no parameter `k_spine`"));
    let r = cli(&[
        "generate",
        "sth62",
        "--out",
        o,
        "--key",
        k,
        "--effect-param",
        "k1",
    ]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("expected NAME=VALUE"));
}
