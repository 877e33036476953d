//! The worker pool with the real binaries: ordering, determinism, payload
//! sizes and clean shutdown.

mod ipc_support;

use biodyn::ipc::Pool;
use ipc_support::{expected, job, leftovers, options, store};

#[test]
fn results_come_back_in_item_order_for_one_and_three_workers() {
    let store = store(2_000);
    let items: Vec<Vec<u8>> = (0..40).map(|k| job(k, 1 + k as usize % 3)).collect();
    let want: Vec<Vec<u8>> = (0..40)
        .map(|k| expected(&job(k, 1 + k as usize % 3), &store))
        .collect();
    for workers in [1, 3] {
        let mut pool = Pool::start(options(workers), store.clone()).unwrap();
        let got = pool.run(items.clone(), &|_, _| {}).unwrap();
        assert_eq!(got, want, "{workers} workers");
        // A second run on the same pool (the fit calls run several times).
        let again = pool.run(items[..5].to_vec(), &|_, _| {}).unwrap();
        assert_eq!(again, want[..5]);
        assert!(pool.rejections().is_empty());
    }
}

#[test]
fn shutdown_leaves_no_shared_memory_and_no_children() {
    let store = store(1_000);
    let pool = Pool::start(options(2), store).unwrap();
    let prefix = pool.spec().prefix.clone();
    let pids: Vec<u32> = pool
        .worker_pids()
        .into_iter()
        .chain([pool.publisher_pid()])
        .collect();
    assert!(
        !leftovers(&prefix).is_empty(),
        "the run should have files while it lives"
    );
    drop(pool);
    assert_eq!(leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    for pid in pids {
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "pid {pid} still runs"
        );
    }
}

#[test]
fn megabyte_jobs_and_results_grow_the_message_segments() {
    // Far beyond the 64 KiB initial slice in both directions.
    let store = store(50);
    let items = vec![job(1, 140_000), job(2, 3)];
    assert!(items[0].len() > 1 << 20, "{} bytes", items[0].len());
    let want: Vec<Vec<u8>> = items.iter().map(|j| expected(j, &store)).collect();
    assert!(want[0].len() > 1 << 20, "{} bytes", want[0].len());
    let mut pool = Pool::start(options(2), store).unwrap();
    assert_eq!(pool.run(items, &|_, _| {}).unwrap(), want);
}
