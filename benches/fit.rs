//! Speed of the fit's inner loop: one model evaluation (discretise,
//! simulate, score), a work item of 1024 grid points (on the default rayon
//! pool and on one thread: the whole evaluation per core), the lane kernel
//! alone and the discretisation alone. The one-thread item and the kernel
//! are timed twice: with the best kernel build the CPU has (AVX-512 or
//! AVX2, `sim::batch`) and with the portable one forced (`_portable`); the
//! kernel also in the thread's CPU time (`kernel_only_thread_cpu`).
//!
//! `cargo bench --bench fit -- --cycles [REPEATS]` runs no criterion bench
//! but prints the kernel's cycles per sample and set for both builds (and
//! the whole one-thread grid item's, discretisation and scoring with it): the
//! minimum over many repeats of its thread CPU time, times the core clock
//! measured in the same run (a chain of dependent adds, as
//! `scripts/core-clock.c`), against the FMA-throughput bound. Both are
//! thread CPU times, so the figure means something on a loaded machine.

#[path = "support/bump.rs"]
mod bump;
#[path = "support/kernel.rs"]
mod kernel;

use biodyn::model::library::bump_2dof_for_mass;
use biodyn::sim::batch::{force_portable_kernel, score_batch};
use biodyn::sim::Discrete;
use biodyn::work::Item;
use bump::{grid_job, store};
use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};
use kernel::{systems, FS, N};
use std::hint::black_box;
use std::time::Duration;

/// CPU time of the calling thread so far (`CLOCK_THREAD_CPUTIME_ID`; std
/// has no thread clock).
fn thread_cpu() -> Duration {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid, writable timespec for the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
}

/// The core clock in GHz under the current load: twenty million dependent integer
/// adds (one cycle each) timed in the thread's CPU time.
fn core_clock_ghz() -> f64 {
    const ROUNDS: u64 = 2_000_000;
    let start = thread_cpu();
    let mut x = 0u64;
    for _ in 0..ROUNDS {
        // SAFETY: register arithmetic only. Ten dependent adds per round;
        // the loop's counter runs beside them.
        unsafe {
            std::arch::asm!(
                "add {0}, 1", "add {0}, 1", "add {0}, 1", "add {0}, 1", "add {0}, 1",
                "add {0}, 1", "add {0}, 1", "add {0}, 1", "add {0}, 1", "add {0}, 1",
                inout(reg) x,
                options(nomem, nostack),
            );
        }
    }
    let s = (thread_cpu() - start).as_secs_f64();
    assert_eq!(black_box(x), 10 * ROUNDS);
    (10 * ROUNDS) as f64 / s / 1e9
}

/// The minimum and median thread CPU time (s) of `n` runs of `f`, and the
/// highest core clock (GHz) measured beside them (a measured clock can only
/// be low, by preemption inside its thread CPU time, so that the cycles
/// from these err high).
fn min_time(n: usize, f: impl Fn()) -> (f64, f64, f64) {
    let mut times = Vec::with_capacity(n);
    let mut clock = core_clock_ghz();
    for _ in 0..n {
        let start = thread_cpu();
        f();
        times.push((thread_cpu() - start).as_secs_f64());
        clock = clock.max(core_clock_ghz());
    }
    times.sort_by(f64::total_cmp);
    (times[0], times[n / 2], clock)
}

/// Cycles per sample and set of the lane kernel on the 1024-set item
/// (`score_batch`, as `kernel_only_…`), for the best build and the
/// portable one (`repeats` runs, a tenth for the portable, at least 3),
/// and of the best build on one chunk of eight sets called 128 times (the
/// same work, the sets' coefficients in cache: the kernel without the
/// gathering of 1024 sets from memory), and of the whole grid item of 1024
/// sets on one thread (`grid_item_1_thread_…`).
fn cycles(repeats: usize) {
    let store = store();
    let view = store.view();
    let systems = systems(1024);
    let input = view.input(0).unwrap();
    let targets = [view.output(0, 0).unwrap(), view.output(0, 1).unwrap()];
    let per = (systems.len() * input.len()) as f64;
    // The 2-DOF evaluation's fused multiply–adds and products per sample
    // and set (2 outputs: 2 × (1 + 4), 4 states: 4 × (1 + 4), 3 per
    // output's sums), on two 4-wide units: 2 × 4 per cycle.
    let bound = 36.0 / 8.0;
    println!(
        "load average: {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    let chunk = &systems[..8];
    let one_chunk = || {
        for _ in 0..systems.len() / chunk.len() {
            black_box(score_batch(black_box(chunk), input, &[0, 1], &targets));
        }
    };
    let all = || {
        black_box(score_batch(black_box(&systems), input, &[0, 1], &targets));
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let job = grid_job(systems.len());
    let item = || {
        black_box(black_box(&job).evaluate(&view).unwrap());
    };
    let cases: [(&str, bool, usize, &(dyn Fn() + Sync)); 4] = [
        ("best build, 1024 sets", false, repeats, &all),
        (
            "best build, one chunk of 8 sets × 128",
            false,
            repeats,
            &one_chunk,
        ),
        ("portable, 1024 sets", true, (repeats / 10).max(3), &all),
        (
            "best build, the whole grid item of 1024 sets on one thread",
            false,
            repeats,
            &item,
        ),
    ];
    for (name, portable, n, f) in cases {
        force_portable_kernel(portable);
        // On a pool of one thread, so that the item's parallel blocks run
        // in the thread whose CPU time is measured.
        let (min, median, clock) = one.install(|| min_time(n, f));
        let c = min * clock * 1e9 / per;
        println!(
            "{name}: min {:.3} ms (median {:.3} ms) of {n} runs = {:.3} ns per sample and set; \
             clock {clock:.3} GHz; {c:.2} cycles ({:+.1} % against the bound {bound} cycles)",
            min * 1e3,
            median * 1e3,
            min * 1e9 / per,
            100.0 * (c / bound - 1.0),
        );
    }
    force_portable_kernel(false);
}

fn bench(c: &mut Criterion) {
    let store = store();
    let view = store.view();
    let mut g = c.benchmark_group("fit");
    for n in [1usize, 1024] {
        let job = grid_job(n);
        g.throughput(Throughput::Elements((n * N) as u64));
        g.bench_with_input(
            BenchmarkId::new("grid_item_2dof_4000_samples", n),
            &job,
            |b, job| b.iter(|| black_box(job).evaluate(&view).unwrap()),
        );
    }
    // The whole evaluation (discretise + simulate + score) per core.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let job = grid_job(1024);
    g.throughput(Throughput::Elements((1024 * N) as u64));
    for (portable, suffix) in [(false, ""), (true, "_portable")] {
        force_portable_kernel(portable);
        g.bench_function(
            format!("grid_item_1_thread_1024_sets_4000_samples{suffix}"),
            |b| b.iter(|| one.install(|| black_box(&job).evaluate(&view).unwrap())),
        );
    }
    force_portable_kernel(false);
    let m = bump_2dof_for_mass(80.0);
    let systems = systems(1024);
    let input = view.input(0).unwrap();
    let targets = [view.output(0, 0).unwrap(), view.output(0, 1).unwrap()];
    g.throughput(Throughput::Elements((1024 * N) as u64));
    for (portable, suffix) in [(false, ""), (true, "_portable")] {
        force_portable_kernel(portable);
        g.bench_function(format!("kernel_only_1024_sets_4000_samples{suffix}"), |b| {
            b.iter(|| score_batch(black_box(&systems), input, &[0, 1], &targets))
        });
        // The same, timed in this thread's CPU time: on a loaded machine
        // the wall time counts the other processes' turns too.
        g.bench_function(
            format!("kernel_only_thread_cpu_1024_sets_4000_samples{suffix}"),
            |b| {
                b.iter_custom(|iters| {
                    let start = thread_cpu();
                    for _ in 0..iters {
                        black_box(score_batch(black_box(&systems), input, &[0, 1], &targets));
                    }
                    thread_cpu() - start
                })
            },
        );
    }
    force_portable_kernel(false);
    g.throughput(Throughput::Elements(1));
    g.bench_function("discretise_2dof", |b| {
        let v = m.values();
        b.iter(|| Discrete::new(&m, black_box(&v), 1.0 / FS).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--cycles") {
        let repeats = args.get(i + 1).and_then(|r| r.parse().ok()).unwrap_or(200);
        cycles(repeats);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
