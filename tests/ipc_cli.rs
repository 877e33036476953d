//! Signals to the real `coordinator` binary in the middle of a fit: it must
//! stop its publisher and workers and leave no shared memory of its run;
//! a SIGKILL of its publisher must not change the report.

mod ipc_support;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ipc_support::{build_binaries, children_of, leftovers, signal, wait_with_timeout};

#[test]
fn sigterm_and_sigint_stop_the_children_and_remove_the_shared_memory() {
    let bin = build_binaries();
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("bump");
    let status = Command::new(bin.join("datasets"))
        .args(["generate", "bump40", "--subjects", "2", "--out"])
        .arg(&dataset)
        .arg("--key")
        .arg(tmp.path().join("key.json"))
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    for sig in ["TERM", "INT"] {
        // A fine grid keeps the fit busy for seconds (13 s on 2 cores).
        let mut coordinator = Command::new(bin.join("coordinator"))
            .arg("--dataset")
            .arg(&dataset)
            .args(["--workers", "2", "--points", "15"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let pid = coordinator.id();
        let run_prefix = format!("bd{pid}t");
        let deadline = Instant::now() + Duration::from_secs(30);
        let mut children = Vec::new();
        while children.len() < 3 || leftovers(&run_prefix).is_empty() {
            assert!(
                Instant::now() < deadline,
                "the fit did not start its children"
            );
            std::thread::sleep(Duration::from_millis(50));
            children = children_of(pid);
        }
        std::thread::sleep(Duration::from_millis(500)); // well into the grid
        signal(pid, sig);
        let status = wait_with_timeout(&mut coordinator, Duration::from_secs(10))
            .unwrap_or_else(|| panic!("coordinator still runs 10 s after SIG{sig}"));
        let stderr = std::io::read_to_string(coordinator.stderr.take().unwrap()).unwrap();
        assert_eq!(status.code(), Some(130), "SIG{sig}: {stderr}");
        assert!(stderr.contains("cancelled"), "SIG{sig}: {stderr}");
        for child in children {
            assert!(
                !PathBuf::from(format!("/proc/{child}")).exists(),
                "SIG{sig}: child {child} still runs"
            );
        }
        assert_eq!(leftovers(&run_prefix), Vec::<PathBuf>::new(), "SIG{sig}");
    }
}

/// A two-subject bump dataset in `dir/bump`.
fn two_subjects(dir: &std::path::Path) -> PathBuf {
    let dataset = dir.join("bump");
    let status = Command::new(build_binaries().join("datasets"))
        .args(["generate", "bump40", "--subjects", "2", "--out"])
        .arg(&dataset)
        .arg("--key")
        .arg(dir.join("key.json"))
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    dataset
}

/// The child of `parent` in the publisher role (`coordinator publisher …`).
fn publisher_of(parent: u32) -> Option<u32> {
    children_of(parent).into_iter().find(|pid| {
        std::fs::read(format!("/proc/{pid}/cmdline"))
            .is_ok_and(|line| line.split(|&b| b == 0).nth(1) == Some(&b"publisher"[..]))
    })
}

/// Issue 14: a SIGKILL of the publisher aborted the fit ("the publisher
/// (pid …) exited with signal: 9") and the work was lost.
#[test]
fn publisher_killed_mid_fit_is_restarted_and_the_report_is_byte_identical() {
    let bin = build_binaries();
    let tmp = tempfile::tempdir().unwrap();
    let dataset = two_subjects(tmp.path());
    let fit = |out: &std::path::Path| {
        let mut c = Command::new(bin.join("coordinator"));
        c.arg("--dataset")
            .arg(&dataset)
            .args(["--workers", "2", "--points", "9", "--out"])
            .arg(out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    };
    let reference = tmp.path().join("reference.json");
    let undisturbed = fit(&reference).output().unwrap();
    assert!(
        undisturbed.status.success(),
        "{}",
        String::from_utf8_lossy(&undisturbed.stderr)
    );

    let killed = tmp.path().join("killed.json");
    let mut coordinator = fit(&killed).spawn().unwrap();
    let pid = coordinator.id();
    let deadline = Instant::now() + Duration::from_secs(60);
    let victim = loop {
        assert!(
            Instant::now() < deadline,
            "the fit did not start its children"
        );
        // All three children up: the publisher has handed out the store.
        if children_of(pid).len() >= 3 {
            if let Some(p) = publisher_of(pid) {
                break p;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(300)); // into the grid
    signal(victim, "KILL");
    let status = wait_with_timeout(&mut coordinator, Duration::from_secs(120))
        .expect("the fit ends after the publisher's restart");
    let stdout = std::io::read_to_string(coordinator.stdout.take().unwrap()).unwrap();
    let stderr = std::io::read_to_string(coordinator.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "{stderr}");
    // Noticed during the fit, not at its end.
    assert!(
        stderr.contains(&format!("the publisher (pid {victim}) exited (signal: 9")),
        "{stderr}"
    );
    assert!(stderr.contains("restarted as pid"), "{stderr}");
    assert_eq!(
        std::fs::read(&killed).unwrap(),
        std::fs::read(&reference).unwrap(),
        "the report changed"
    );
    assert_eq!(stdout, String::from_utf8_lossy(&undisturbed.stdout));
    assert_eq!(leftovers(&format!("bd{pid}t")), Vec::<PathBuf>::new());
}

#[test]
fn a_stand_alone_publisher_serves_a_dataset_until_ctrl_c() {
    let bin = build_binaries();
    let spec = biodyn::ipc::RunSpec {
        prefix: format!("bdsolo{}_", std::process::id()),
        capacity: 8,
    };
    let dataset = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("datasets/bump40");
    let mut publisher = Command::new(bin.join("publisher"))
        .arg("--dataset")
        .arg(&dataset)
        .args(["--prefix", &spec.prefix])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let node = spec.node().unwrap();
    let subscriber = biodyn::ipc::ports::StoreSubscriber::create(&node, &spec).unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let store = loop {
        if let Some(s) = subscriber.try_receive().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "no store from the stand-alone publisher"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let view = biodyn::fit::TargetView::from_parts(store.index(), store.data()).unwrap();
    // The population average and the 15 subject averages.
    assert_eq!(view.index.targets.len(), 16);
    assert_eq!(view.index.dataset, "bump40");
    drop((store, subscriber, node));
    signal(publisher.id(), "INT");
    let status =
        wait_with_timeout(&mut publisher, Duration::from_secs(10)).expect("publisher stopped");
    assert!(status.success());
    assert!(
        leftovers(&spec.prefix).is_empty(),
        "{:?}",
        leftovers(&spec.prefix)
    );
}
