//! Writes the random-vibration set of tests/armax_continuous.rs (3 × 60 s at 62.5 Hz, a known
//! ARMAX seat-to-head system) to a directory, for timing `coordinator armax` on it
//! (`scripts/speed-bench.sh`, issue 12's speed case). Existing files are never overwritten.
//!
//!     cargo run --release --example armax_vibration_set -- DIR

#[path = "../tests/dataset_support/mod.rs"]
mod dataset_support;
#[path = "../tests/armax_support/simulated_set.rs"]
mod simulated_set;
#[path = "../tests/armax_support/vibration.rs"]
mod vibration;
#[path = "../tests/armax_support/vibration_set.rs"]
mod vibration_set;

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(dir) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: armax_vibration_set DIR");
        return ExitCode::from(2);
    };
    match vibration_set::write_dataset(&dir) {
        Ok(()) => {
            println!("wrote {}", dir.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
