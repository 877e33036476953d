//! The tracked workloads: what users wait for, each run a fixed number of
//! times, so that `scripts/bench-baseline.sh` can count its instructions
//! under valgrind's callgrind (repeatable whatever the machine's load) and
//! time it with criterion (information only), and compare both with the
//! baselines committed under `benches/baselines/`.
//!
//! Everything runs on one thread (rayon's global pool is the calling
//! thread): the instruction count of a workload is then that of one core's
//! work, and callgrind sees all of it. The setup of each workload is the
//! same as its criterion bench's (`benches/support/`, `support/road.rs`).
//!
//! `tracked list` prints the workloads; `tracked run NAME` runs one (its
//! setup, one warm-up run, then its counted runs inside `tracked_region`);
//! `tracked wall DIR` times them all with criterion into DIR; `tracked
//! report …` compares with or writes the baselines; `tracked plot CSV DIR`
//! draws `scripts/bench-history.sh`'s CSV. Built with `--cfg
//! tracked_history` (the history script, against old commits) only the
//! workloads whose library calls are old enough are compiled.

#[path = "../../benches/support/kernel.rs"]
mod kernel;

#[cfg(not(tracked_history))]
#[path = "../../benches/support/armax.rs"]
mod armax_data;
#[cfg(not(tracked_history))]
#[path = "../../tests/armax_support/mod.rs"]
mod armax_support;
#[cfg(not(tracked_history))]
#[path = "../../benches/support/bump.rs"]
mod bump;
#[cfg(not(tracked_history))]
#[path = "tracked/current.rs"]
mod current;
#[cfg(not(tracked_history))]
#[path = "../../tests/dataset_support/mod.rs"]
mod dataset_support;
#[cfg(not(tracked_history))]
#[path = "../../tests/ipc_support/mod.rs"]
mod ipc_support;
#[path = "tracked/report.rs"]
mod report;
#[cfg(not(tracked_history))]
#[path = "support/road.rs"]
mod road;

use biodyn::sim::batch::score_batch;
use std::hint::black_box;
use std::process::ExitCode;

/// One tracked workload.
pub struct Workload {
    /// Unique name: `<group>_<what>`.
    pub name: &'static str,
    /// Its baseline file: `benches/baselines/<group>.json`.
    pub group: &'static str,
    /// What one unit of work is ("sample and set").
    pub unit: &'static str,
    /// Runs counted under callgrind (after one warm-up run).
    pub runs: u64,
    /// Whether an instruction-count rise fails the check: off where the
    /// count depends on timing (waiting for another process).
    pub gated: bool,
    /// Builds the inputs; returns the units of work of one run and the run.
    pub prepare: fn() -> Prepared,
}

/// A workload's units of work per run, and the run itself.
pub type Prepared = (f64, Box<dyn FnMut()>);

fn lane_kernel() -> Prepared {
    let systems = kernel::systems(1024);
    let input = kernel::input();
    let response = kernel::response();
    let units = (systems.len() * input.len()) as f64;
    let run = move || {
        let targets = [response[0].as_slice(), response[1].as_slice()];
        black_box(score_batch(black_box(&systems), &input, &[0, 1], &targets));
    };
    (units, Box::new(run))
}

fn discretise() -> Prepared {
    (1024.0, Box::new(|| drop(black_box(kernel::systems(1024)))))
}

/// Every workload this build has, in report order.
pub fn workloads() -> Vec<Workload> {
    let mut all = vec![
        Workload {
            name: "bump_lane_kernel_1024_sets_4000_samples",
            group: "bump",
            unit: "sample and set",
            runs: 1,
            gated: true,
            prepare: lane_kernel,
        },
        Workload {
            name: "bump_discretise_1024_sets",
            group: "bump",
            unit: "set",
            runs: 2,
            gated: true,
            prepare: discretise,
        },
    ];
    #[cfg(not(tracked_history))]
    all.extend(current::workloads());
    all
}

/// The counted region: callgrind collects from this function's entry to
/// its exit (`--toggle-collect=*tracked_region*`), so neither the setup nor
/// the warm-up run counts.
#[inline(never)]
fn tracked_region(run: &mut dyn FnMut(), runs: u64) {
    for _ in 0..runs {
        run();
    }
}

/// Asks callgrind to start instrumenting (the script starts it with
/// `--instr-atstart=no`, so that the setup runs at near native speed);
/// nothing outside valgrind. The client request of `valgrind/callgrind.h`:
/// `CALLGRIND_START_INSTRUMENTATION` is `VG_USERREQ_TOOL_BASE('C','T') + 4`.
#[cfg(target_arch = "x86_64")]
fn start_instrumentation() {
    let args: [u64; 6] = [0x4354_0000 + 4, 0, 0, 0, 0, 0];
    // SAFETY: valgrind's "special instruction" sequence: four rotations of
    // rdi by 128 bits in all (rdi unchanged) and an exchange of rbx with
    // itself; valgrind reads `args` and writes its answer to rdx.
    unsafe {
        std::arch::asm!(
            "rol rdi, 3", "rol rdi, 13", "rol rdi, 61", "rol rdi, 51",
            "xchg rbx, rbx",
            in("rax") args.as_ptr(),
            inout("rdx") 0u64 => _,
            inout("rdi") 0u64 => _,
            options(nostack),
        );
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn start_instrumentation() {}

fn find(name: &str) -> Result<Workload, String> {
    workloads()
        .into_iter()
        .find(|w| w.name == name)
        .ok_or_else(|| format!("no tracked workload '{name}' (see `tracked list`)"))
}

/// `run NAME`: prints the units per run and the counted runs, for the script.
fn run_one(name: &str) -> Result<(), String> {
    let w = find(name)?;
    let (units, mut run) = (w.prepare)();
    run();
    start_instrumentation();
    tracked_region(&mut run, w.runs);
    println!("{}\t{}\t{}", w.name, w.runs, units);
    Ok(())
}

/// `wall DIR`: criterion's wall time of each workload (matching FILTER if
/// given), its output (estimates with confidence intervals) in DIR.
fn wall(dir: &str, filter: Option<&str>) {
    let mut c = criterion::Criterion::default()
        .output_directory(std::path::Path::new(dir))
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_millis(1500))
        .sample_size(10)
        .without_plots();
    for w in workloads() {
        if filter.is_some_and(|f| !w.name.contains(f)) {
            continue;
        }
        let (_, mut run) = (w.prepare)();
        let mut g = c.benchmark_group(w.group);
        g.bench_function(w.name, |b| b.iter(&mut run));
        g.finish();
    }
}

fn main() -> ExitCode {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build_global()
        .expect("the one-thread global pool");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let result = match args.as_slice() {
        // `cargo bench` passes `--bench`: time everything.
        [] | ["--bench", ..] => {
            wall("target/criterion", None);
            Ok(ExitCode::SUCCESS)
        }
        ["list"] => {
            for w in workloads() {
                println!("{}\t{}\t{}\t{}", w.name, w.group, w.runs, w.gated);
            }
            Ok(ExitCode::SUCCESS)
        }
        ["run", name] => run_one(name).map(|()| ExitCode::SUCCESS),
        ["wall", dir] => {
            wall(dir, None);
            Ok(ExitCode::SUCCESS)
        }
        ["wall", dir, filter] => {
            wall(dir, Some(filter));
            Ok(ExitCode::SUCCESS)
        }
        ["report", rest @ ..] => report::main(rest, &workloads()),
        #[cfg(not(tracked_history))]
        ["write-rides", dir] => {
            road::write_rides(std::path::Path::new(dir));
            Ok(ExitCode::SUCCESS)
        }
        ["plot", csv, dir] => report::plot(csv, dir).map(|()| ExitCode::SUCCESS),
        _ => Err(
            "usage: tracked list | run NAME | wall DIR [FILTER] | report … | plot CSV DIR".into(),
        ),
    };
    result.unwrap_or_else(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}
