//! `datasets`: the measurement generator's command line.
//!
//! `datasets generate SESSION --out DIR --key FILE [--seed N] [--effect NAME]...
//! [--effect-param NAME=VALUE]... [--noise-free] [--subjects N] [--physics model|independent]
//! [--force]`; `datasets list`;
//! `datasets bundled DIR [--force]` (regenerates `datasets/bump40`, `datasets/sth62`).

use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use datasets::generate::{generate, Options};
use datasets::layout::{Layout, RoadField};
use datasets::session::Session;
use std::path::PathBuf;
use std::process::ExitCode;

/// Physically grounded whole-body-vibration measurement generator.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a session: bump40 (seed 000), road30 (seed 002), sth62 (seed 003).
    Generate {
        /// bump40, road30 or sth62.
        session: String,
        /// Dataset directory to write.
        #[arg(long)]
        out: PathBuf,
        /// Key file (the truth); must be outside the dataset directory.
        #[arg(long)]
        key: PathBuf,
        /// Master seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Effect to switch on (EFFECTS.md name); repeat for several.
        #[arg(long = "effect")]
        effects: Vec<String>,
        /// Population mean of an occupant parameter, NAME=VALUE; repeatable.
        #[arg(long = "effect-param")]
        params: Vec<String>,
        /// No sensor noise, bias or quantisation.
        #[arg(long)]
        noise_free: bool,
        /// Only the first N subjects (a quick look).
        #[arg(long)]
        subjects: Option<usize>,
        /// Occupant physics: `model` (the library's models, default) or
        /// `independent` (the generator's own, `datasets::physics`; bump40
        /// and road30 with seed 000's panel, channels seat, trunk, head).
        #[arg(long, value_enum, default_value_t = Physics::Model)]
        physics: Physics,
        /// Another lab's names for the model's sites and masses,
        /// MODEL_SITE=LAB_NAME[,…]: a channel of the lab's name records
        /// that site, a segment of that mass carries the lab's name
        /// (e.g. `pelvis=lower_torso,lower_torso=abdomen`); model physics only.
        #[arg(long, default_value = "")]
        lab_names: String,
        /// Where a ride's manifest states each run's road.
        #[arg(long, value_enum, default_value_t = RoadField::Ranges)]
        roads: RoadField,
        /// The lab's acquisition already low-passed every channel: a
        /// zero-phase 2nd-order Butterworth at this cut-off, Hz (stated in
        /// the manifest's `filtered`); model physics only.
        #[arg(long)]
        prefilter_hz: Option<f64>,
        /// Overwrite existing output.
        #[arg(long)]
        force: bool,
    },
    /// List the sessions.
    List,
    /// Regenerate the bundled sets (bump40, sth62) and their keys into DIR
    /// (normally `datasets/`).
    Bundled {
        /// Directory that holds `<name>/` and `<name>.key.json`.
        dir: PathBuf,
        /// Overwrite existing output.
        #[arg(long)]
        force: bool,
    },
}

/// Which occupant physics generates the data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Physics {
    /// The library's occupant models (`datasets::occupant`).
    Model,
    /// The generator's own physics (`datasets::physics`).
    Independent,
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::List => {
            for c in Session::ALL {
                println!("{}\t{}", c.name(), c.description());
            }
        }
        Command::Bundled { dir, force } => {
            for (kind, opts) in datasets::generate::bundled() {
                let gen =
                    generate(kind, &opts).with_context(|| format!("generating {}", kind.name()))?;
                let out = dir.join(kind.name());
                let key = dir.join(format!("{}.key.json", kind.name()));
                datasets::output::write(&gen, &out, &key, force)?;
                println!("wrote {} and {}", out.display(), key.display());
            }
        }
        Command::Generate {
            session,
            out,
            key,
            seed,
            effects,
            params,
            noise_free,
            subjects,
            physics,
            lab_names,
            roads,
            prefilter_hz,
            force,
        } => {
            let layout = Layout {
                names: Layout::parse_names(&lab_names)
                    .map_err(|e| anyhow::anyhow!("--lab-names {e}"))?,
                roads,
                prefilter_hz,
            };
            if physics == Physics::Independent && layout != Layout::default() {
                bail!("--lab-names, --roads and --prefilter-hz: only with --physics model");
            }
            let Some(kind) = Session::from_name(&session) else {
                bail!("unknown session `{session}` (known: bump40, road30, sth62)");
            };
            let params = params
                .iter()
                .map(|p| {
                    let (name, value) = p
                        .split_once('=')
                        .with_context(|| format!("--effect-param `{p}`: expected NAME=VALUE"))?;
                    let value: f64 = value.parse().with_context(|| {
                        format!("--effect-param `{p}`: `{value}` is not a number")
                    })?;
                    Ok((name.to_string(), value))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            let opts = Options {
                seed,
                effects,
                params,
                noise_free,
                subjects,
                layout,
            };
            let gen = match physics {
                Physics::Model => generate(kind, &opts).map_err(anyhow::Error::from),
                Physics::Independent => {
                    datasets::physics::generate::generate(kind, &opts).map_err(anyhow::Error::from)
                }
            }
            .with_context(|| format!("generating {session}"))?;
            datasets::output::write(&gen, &out, &key, force)?;
            println!(
                "wrote {} ({} trials) and key {}",
                out.display(),
                gen.dataset.trials.len(),
                key.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
