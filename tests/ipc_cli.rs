//! Signals to the real `coordinator` binary in the middle of a fit: it must
//! stop its publisher and workers and leave no shared memory of its run.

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
