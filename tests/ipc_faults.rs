//! Reliability of the worker pool, each fault really provoked: killed,
//! stopped, missing and foreign workers, a killed publisher, malformed
//! results, crashed runs
//! (signals to the coordinator binary: `ipc_cli.rs`).

mod ipc_support;

use std::cell::Cell;
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use biodyn::ipc::ports::{StoreSubscriber, WorkerPorts};
use biodyn::ipc::protocol::{write_store, CoordinatorKind, WorkerHeader, WorkerKind};
use biodyn::ipc::{ChildCommand, Pool, PoolError, PoolEvent, RunSpec, PROTOCOL_VERSION};
use ipc_support::{build_binaries, expected, job, leftovers, options, signal, store};

fn alive(pid: u32) -> bool {
    // A zombie still has /proc/<pid>; its state field is 'Z'.
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| s.split_whitespace().nth(2) != Some("Z"))
        .unwrap_or(false)
}

/// SIGKILLs `pid` and returns once it is dead (a zombie or reaped).
fn kill_and_wait(pid: u32) {
    signal(pid, "KILL");
    let deadline = Instant::now() + Duration::from_secs(10);
    while alive(pid) {
        assert!(
            Instant::now() < deadline,
            "{pid} still alive 10 s after SIGKILL"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A worker (or publisher) command running a shell script (given the run's arguments).
fn fake_worker(name: &str, worker_script: &str) -> ChildCommand {
    let dir = std::env::temp_dir().join(format!("biodyn_ipc_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let worker = dir.join("worker");
    std::fs::write(&worker, format!("#!/bin/sh\n{worker_script}\n")).unwrap();
    std::fs::set_permissions(&worker, std::fs::Permissions::from_mode(0o755)).unwrap();
    ChildCommand::program(worker, &[])
}

/// The pool's events, collected for the test to look at.
fn recorded_events(opts: &mut biodyn::ipc::PoolOptions) -> Arc<Mutex<Vec<PoolEvent>>> {
    let events = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&events);
    opts.events = Some(Arc::new(move |e: &PoolEvent| {
        sink.lock().unwrap().push(e.clone());
    }));
    events
}

/// Runs `n` items on a pool of `workers`, SIGKILLing its first worker after
/// the third result, and checks the results against this process's own;
/// returns the pool, its events and the killed worker's pid.
fn run_killing_a_worker(workers: usize, n: u64) -> (Pool, Arc<Mutex<Vec<PoolEvent>>>, u32) {
    let store = store(4_000);
    let items: Vec<Vec<u8>> = (0..n).map(|k| job(k, 40)).collect();
    let want: Vec<Vec<u8>> = (0..n).map(|k| expected(&job(k, 40), &store)).collect();
    let mut opts = options(workers);
    let events = recorded_events(&mut opts);
    let mut pool = Pool::start(opts, store).unwrap();
    let victim = pool.worker_pids()[0];
    let killed = Cell::new(false);
    let got = pool
        .run(items, &|done, _| {
            if done >= 3 && !killed.get() {
                signal(victim, "KILL");
                killed.set(true);
            }
        })
        .unwrap();
    assert!(killed.get());
    assert!(!alive(victim));
    assert_eq!(got, want);
    (pool, events, victim)
}

#[test]
fn worker_killed_with_sigkill_mid_run_its_items_go_to_the_others() {
    run_killing_a_worker(3, 30);
}

#[test]
fn only_worker_killed_mid_run_is_replaced_and_the_run_finishes() {
    let (pool, events, victim) = run_killing_a_worker(1, 20);
    let events = events.lock().unwrap();
    let replaced = events
        .iter()
        .any(|e| matches!(e, PoolEvent::WorkerReplaced { pid, .. } if *pid == victim));
    assert!(replaced, "{events:?}");
    assert_eq!(pool.worker_pids().len(), 2);
}

/// Issue 14: a SIGKILL of the publisher aborted the run ("the publisher
/// (pid …) exited with signal: 9"). Now it is restarted with the same
/// store; a worker started after that (in place of a killed one) reads the
/// new publisher's store, and the results are those of an undisturbed run.
#[test]
fn publisher_killed_with_sigkill_mid_run_is_restarted_with_the_same_store() {
    let store = store(4_000);
    let items: Vec<Vec<u8>> = (0..30).map(|k| job(k, 40)).collect();
    let want: Vec<Vec<u8>> = (0..30).map(|k| expected(&job(k, 40), &store)).collect();
    let mut opts = options(2);
    let events = recorded_events(&mut opts);
    let mut pool = Pool::start(opts, store).unwrap();
    let publisher = pool.publisher_pid();
    let worker = pool.worker_pids()[0];
    let step = Cell::new(0);
    // Each kill waits until the process is dead, holding the pool's loop
    // (it calls this) with at most one item per worker in flight: the pool
    // then sees the death before it can finish the other items, however
    // fast they are computed.
    let got = pool
        .run(items, &|done, _| {
            if done >= 3 && step.get() == 0 {
                kill_and_wait(publisher);
                step.set(1);
            }
            let restarted = events
                .lock()
                .unwrap()
                .iter()
                .any(|e| matches!(e, PoolEvent::PublisherRestarted { .. }));
            if restarted && step.get() == 1 {
                kill_and_wait(worker);
                step.set(2);
            }
        })
        .unwrap();
    assert_eq!(step.get(), 2, "{:?}", events.lock().unwrap());
    assert_eq!(got, want);
    let new_publisher = pool.publisher_pid();
    assert_ne!(new_publisher, publisher);
    assert!(alive(new_publisher));
    let events = events.lock().unwrap().clone();
    assert!(
        events.iter().any(|e| matches!(e,
            PoolEvent::PublisherRestarted { pid, status, new_pid }
                if *pid == publisher && *new_pid == new_publisher && status.contains("signal: 9"))),
        "{events:?}"
    );
    assert!(
        events
            .iter()
            .any(|e| matches!(e, PoolEvent::WorkerReplaced { pid, .. } if *pid == worker)),
        "{events:?}"
    );
    drop(pool);
    assert!(!alive(new_publisher));
}

#[test]
fn publisher_that_keeps_dying_is_given_up_after_the_restart_limit() {
    let real = build_binaries().join("publisher");
    let mut opts = options(1);
    // Each publisher lives one second, long enough to hand out the store.
    opts.publisher = fake_worker(
        "dying_publisher",
        &format!("exec timeout -s KILL 1 {} \"$@\"", real.display()),
    );
    opts.restarts = 2;
    let events = recorded_events(&mut opts);
    let mut pool = Pool::start(opts, store(1_000)).unwrap();
    let start = Instant::now();
    let err = loop {
        assert!(start.elapsed() < Duration::from_secs(30), "never gave up");
        let items: Vec<Vec<u8>> = (0..4).map(|k| job(k, 2)).collect();
        if let Err(e) = pool.run(items, &|_, _| {}) {
            break e;
        }
    };
    assert!(
        matches!(err, PoolError::PublisherExited { restarts: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("after 2 restarts"), "{err}");
    let restarts = events
        .lock()
        .unwrap()
        .iter()
        .filter(|e| matches!(e, PoolEvent::PublisherRestarted { .. }))
        .count();
    assert_eq!(restarts, 2);
}

#[test]
fn stopped_worker_is_reported_after_the_item_timeout() {
    let mut opts = options(1);
    opts.item_timeout = Duration::from_secs(1);
    let mut pool = Pool::start(opts, store(1_000)).unwrap();
    let pid = pool.worker_pids()[0];
    signal(pid, "STOP");
    let start = Instant::now();
    let err = pool.run(vec![job(1, 1)], &|_, _| {}).unwrap_err();
    assert!(start.elapsed() < Duration::from_secs(10));
    match &err {
        PoolError::Unresponsive { pid: p, .. } => assert_eq!(*p, pid),
        other => panic!("expected Unresponsive, got {other}"),
    }
    assert!(err
        .to_string()
        .contains(&format!("worker pid {pid} has not answered")));
    drop(pool); // SIGKILL also ends a stopped process
    assert!(!alive(pid));
}

#[test]
fn worker_that_never_comes_up_is_reported_after_the_startup_timeout() {
    let mut opts = options(1);
    opts.worker = fake_worker("silent", "exec sleep 30");
    opts.startup_timeout = Duration::from_secs(1);
    let start = Instant::now();
    let err = Pool::start(opts, store(10)).err().expect("start must fail");
    assert!(start.elapsed() < Duration::from_secs(10));
    assert!(matches!(err, PoolError::StartupTimeout { ref missing, .. } if missing.len() == 1));
    assert!(
        err.to_string().contains("did not come up within 1s"),
        "{err}"
    );
}

/// `cli_fit`'s killed-worker test failed under load ("worker pid …
/// exited with signal: 9 (SIGKILL) before it was ready"): a worker killed
/// before the pool had every hello failed the start, although one killed a
/// moment later, in a run, is replaced. Now it is replaced at start too,
/// and the results are those of an undisturbed pool.
#[test]
fn worker_killed_while_the_pool_starts_is_replaced() {
    let first = std::env::temp_dir().join(format!("biodyn_ipc_first_start_{}", std::process::id()));
    let _ = std::fs::remove_dir(&first);
    // The first worker started SIGKILLs itself before its hello.
    let script = format!(
        "if mkdir {} 2>/dev/null; then kill -KILL $$; fi\nexec {} \"$@\"",
        first.display(),
        build_binaries().join("worker").display()
    );
    let store = store(4_000);
    let items: Vec<Vec<u8>> = (0..6).map(|k| job(k, 40)).collect();
    let want: Vec<Vec<u8>> = items.iter().map(|j| expected(j, &store)).collect();
    let mut opts = options(2);
    opts.worker = fake_worker("killed_at_start", &script);
    let events = recorded_events(&mut opts);
    let mut pool = Pool::start(opts, store).unwrap();
    std::fs::remove_dir(&first).unwrap();
    let seen = events.lock().unwrap().clone();
    let killed = seen.iter().find_map(|e| match e {
        PoolEvent::WorkerExited { pid, status } if status.contains("signal: 9") => Some(*pid),
        _ => None,
    });
    let killed = killed.unwrap_or_else(|| panic!("no worker was killed: {seen:?}"));
    assert!(
        seen.iter()
            .any(|e| matches!(e, PoolEvent::WorkerReplaced { pid, .. } if *pid == killed)),
        "{seen:?}"
    );
    assert_eq!(pool.worker_pids().len(), 3);
    assert_eq!(pool.run(items, &|_, _| {}).unwrap(), want);
}

#[test]
fn worker_that_exits_at_once_is_reported_with_its_status() {
    let mut opts = options(2);
    opts.worker = fake_worker("exits", "exit 3");
    let err = Pool::start(opts, store(10)).err().expect("start must fail");
    assert!(err.to_string().contains("exit status: 3"), "{err}");
}

/// Issue 11: "cannot start …/publisher: No such file or directory (os error
/// 2): No such file or directory (os error 2)" — the cause twice.
#[test]
fn a_child_that_cannot_start_is_named_with_its_cause_once() {
    let mut opts = options(1);
    opts.publisher = ChildCommand::program("/nonexistent/biodyn-publisher", &[]);
    let err = Pool::start(opts, store(10)).err().expect("start must fail");
    assert!(matches!(err, PoolError::Spawn { .. }), "{err}");
    let mut text = err.to_string();
    let mut source = std::error::Error::source(&err);
    while let Some(s) = source {
        text = format!("{text}: {s}");
        source = s.source();
    }
    assert!(
        text.starts_with("cannot start /nonexistent/biodyn-publisher"),
        "{text}"
    );
    assert_eq!(text.matches("os error 2").count(), 1, "{text}");
}

#[test]
fn worker_of_another_protocol_version_is_refused_naming_both_versions() {
    let real = build_binaries();
    let log = std::env::temp_dir().join(format!("biodyn_ipc_refused_{}.log", std::process::id()));
    let script = format!(
        "exec {} --protocol-version 999 \"$@\" 2>{}",
        real.join("worker").display(),
        log.display()
    );
    let mut opts = options(1);
    opts.worker = fake_worker("version", &script);
    let err = Pool::start(opts, store(10)).err().expect("start must fail");
    let text = err.to_string();
    assert!(matches!(err, PoolError::WorkerRefused { .. }), "{text}");
    assert!(text.contains("version 999") && text.contains(&format!("version {PROTOCOL_VERSION}")));
    // The pool is gone, so the worker has exited and written its side.
    let worker_said = std::fs::read_to_string(&log).unwrap();
    assert!(
        worker_said.contains("refused by the coordinator"),
        "{worker_said}"
    );
    assert!(worker_said.contains("version 999"), "{worker_said}");
}

/// What a rogue client does with the item it is given.
#[derive(Clone, Copy)]
enum Rogue {
    UnknownId,
    OthersItem,
    BadLength,
}

/// Joins the run like a worker, gets an item, answers it wrongly; returns
/// the kind of the coordinator's answer to the wrong result.
fn rogue(spec: RunSpec, how: Rogue) -> Option<CoordinatorKind> {
    let node = spec.node().unwrap();
    let ports = WorkerPorts::create(&node, &spec).unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let keep = || Instant::now() < deadline;
    let tick = Duration::from_millis(10);
    let pid = std::process::id();
    let hello = WorkerHeader::new(WorkerKind::Hello, pid, 0, 0);
    let item = ports.call(hello, &[], tick, &keep).unwrap()?;
    let id = item.header.item_id;
    let result = [1u8, 2, 3];
    let header = match how {
        Rogue::UnknownId => WorkerHeader::new(WorkerKind::Result, pid, id + 1_000_000, 3),
        Rogue::OthersItem => {
            let other = if id > 1 { id - 1 } else { id + 1 };
            WorkerHeader::new(WorkerKind::Result, pid, other, 3)
        }
        Rogue::BadLength => WorkerHeader::new(WorkerKind::Result, pid, id, 8),
    };
    let reply = ports.call(header, &result, tick, &keep).unwrap()?;
    reply.header.decode(&reply.payload).ok()
}

#[test]
fn malformed_results_are_rejected_and_never_folded_in() {
    let store = store(4_000);
    let items: Vec<Vec<u8>> = (0..40).map(|k| job(k, 40)).collect();
    let want: Vec<Vec<u8>> = (0..40).map(|k| expected(&job(k, 40), &store)).collect();
    let mut pool = Pool::start(options(1), store).unwrap();
    let rogues = with_rogues(
        &mut pool,
        &[Rogue::UnknownId, Rogue::OthersItem, Rogue::BadLength],
    );
    let got = pool.run(items, &|_, _| {}).unwrap();
    assert_eq!(got, want);
    assert_eq!(
        rogues.join().unwrap(),
        vec![Some(CoordinatorKind::Refused); 3]
    );
    let reasons: Vec<&str> = pool
        .rejections()
        .iter()
        .map(|r| r.reason.as_str())
        .collect();
    assert_eq!(reasons.len(), 3, "{reasons:?}");
    assert!(
        reasons.iter().any(|r| r.starts_with("unknown item id")),
        "{reasons:?}"
    );
    assert!(
        reasons
            .iter()
            .any(|r| r.ends_with("is not assigned to this worker")),
        "{reasons:?}"
    );
    assert!(
        reasons.iter().any(|r| r.starts_with("undecodable message")),
        "{reasons:?}"
    );
}

/// Stops the pool's only real worker, so every item the rogues ask for is
/// theirs, and lets it go on once they have all been answered. Returns the
/// thread that yields the rogues' answers.
fn with_rogues(
    pool: &mut Pool,
    kinds: &[Rogue],
) -> std::thread::JoinHandle<Vec<Option<CoordinatorKind>>> {
    let worker = pool.worker_pids()[0];
    signal(worker, "STOP");
    let spec = pool.spec().clone();
    let kinds = kinds.to_vec();
    std::thread::spawn(move || {
        let rogues: Vec<_> = kinds
            .into_iter()
            .map(|how| {
                let spec = spec.clone();
                std::thread::spawn(move || rogue(spec, how))
            })
            .collect();
        let answers = rogues.into_iter().map(|r| r.join().unwrap()).collect();
        signal(worker, "CONT");
        answers
    })
}

/// Starts a publisher of `prefix` by hand and kills it with SIGKILL once
/// the store is out, like a crashed run.
fn crash_a_run(prefix: &str) {
    let bin = build_binaries();
    let mut publisher = Command::new(bin.join("publisher"))
        .args(["--prefix", prefix, "--capacity", "2"])
        .stdin(Stdio::piped())
        .spawn()
        .unwrap();
    let (index, data) = store(1_000);
    write_store(publisher.stdin.as_mut().unwrap(), &index, &data).unwrap();
    {
        // Kill only once the store is out: a kill halfway through creating
        // the service is another (rarer) crash.
        let spec = RunSpec {
            prefix: prefix.to_string(),
            capacity: 2,
        };
        let node = spec.node().unwrap();
        let subscriber = StoreSubscriber::create(&node, &spec).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while subscriber.try_receive().unwrap().is_none() {
            assert!(Instant::now() < deadline, "the store never arrived");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    signal(publisher.id(), "KILL");
    publisher.wait().unwrap();
    assert!(
        !leftovers(prefix).is_empty(),
        "the crash should leave files"
    );
}

#[test]
fn segments_of_a_crashed_run_with_the_same_prefix_do_not_break_the_next() {
    let prefix = format!("bdcrash{}_", std::process::id());
    crash_a_run(&prefix);
    let store = store(1_000);
    let mut opts = options(2);
    opts.prefix = Some(prefix.clone());
    let mut pool = Pool::start(opts, store.clone()).unwrap();
    let got = pool.run(vec![job(3, 2), job(4, 1)], &|_, _| {}).unwrap();
    assert_eq!(
        got,
        vec![expected(&job(3, 2), &store), expected(&job(4, 1), &store)]
    );
    drop(pool);
    assert_eq!(leftovers(&prefix), Vec::<PathBuf>::new());
}

#[test]
fn runs_of_dead_coordinators_are_swept_at_start() {
    // Linux pids stay below 2^22: no coordinator with this pid can run.
    let prefix = format!("bd9999999t{}_", std::process::id());
    crash_a_run(&prefix);
    let pool = Pool::start(options(1), store(10)).unwrap();
    assert_eq!(leftovers(&prefix), Vec::<PathBuf>::new());
    drop(pool);
}
