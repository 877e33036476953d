//! `coordinator armax`: seat-to-head ARMAX models as in seed 003 (Carnevale et al., §4: MATLAB
//! `armax`, orders 8/8/3, delay 2, tolerance 1e-6, 200 iterations, three trials at 62.5 Hz),
//! either that one configuration or an order search whose candidates are spread over the
//! workers as [`ArmaxJob`] items and ranked by AIC, BIC or held-out loss.
//!
//! Preprocessing is the library's default [`biodyn::preprocess`] (bias removal, zero-phase
//! 2nd-order 15 Hz low-pass, onset alignment, longest common window) applied to every trial;
//! each trial is one ARMAX experiment. Seed 003 band-passed instead; filtering input and output
//! with the same zero-phase filter leaves `B/A` unbiased, so the low-pass only limits where the
//! identified curve is supported by data (below ~15 Hz).

use crate::shared::{check_out, load_targets, start_pool, usage, write_out, Progress};
use anyhow::bail;
use biodyn::armax::report::{Report, ReportSettings};
use biodyn::armax::search::{common_start, grid, rank, Criterion};
use biodyn::armax::study::{self, OrderRanges, StudyError, SEED_ORDERS};
use biodyn::armax::{ArmaxJob, ArmaxOptions, Orders};
use biodyn::ipc::PoolBackend;
use biodyn::work;
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The bundled 62.5 Hz seat-to-head set (seed 003's rate), beside the bump set.
pub fn default_dataset() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sth62")
}

/// Options of `coordinator armax`.
#[derive(Args, Debug, Clone)]
pub struct ArmaxArgs {
    /// Dataset directory (wbv-dataset/1); default: the bundled 62.5 Hz seat-to-head set.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Order search ranges, e.g. `na=1..10,nb=1..10,nc=0..4,nk=0..3` (inclusive; `nk=2` for one value).
    #[arg(long, conflicts_with_all = ["na", "nb", "nc", "nk"])]
    pub orders: Option<OrderRanges>,
    /// Poles (one configuration; default 8 as seed 003).
    #[arg(long)]
    pub na: Option<usize>,
    /// B coefficients (default 8).
    #[arg(long)]
    pub nb: Option<usize>,
    /// C coefficients (default 3).
    #[arg(long)]
    pub nc: Option<usize>,
    /// Input delay, samples (default 2).
    #[arg(long)]
    pub nk: Option<usize>,
    /// Ranking: `aic`, `bic` or `held-out` (fit on all trials but one, score on that one).
    #[arg(long, default_value = "aic")]
    pub criterion: Criterion,
    /// With `--criterion held-out`: the trial held out, as `subject/trial`; default the last one.
    #[arg(long)]
    pub held_out: Option<String>,
    /// Output channel (the input is the dataset's input channel).
    #[arg(long, default_value = "head")]
    pub output: String,
    /// Stop when a full step would lower the criterion by less than this many percent.
    #[arg(long, default_value_t = ArmaxOptions::default().tolerance_percent)]
    pub tolerance: f64,
    /// Gauss–Newton iterations at most.
    #[arg(long, default_value_t = ArmaxOptions::default().max_iterations)]
    pub max_iterations: usize,
    /// Huber threshold in robust standard deviations (MATLAB `LimitError`); 0 = quadratic.
    #[arg(long, default_value_t = ArmaxOptions::default().limit_error)]
    pub limit_error: f64,
    /// Physical model of the library whose transmissibility is shown beside the identified one.
    #[arg(long, default_value = "wan-schimmels-4dof")]
    pub compare_model: String,
    /// Frequencies of the transmissibility curves, 0 Hz to Nyquist.
    #[arg(long, default_value_t = 256)]
    pub bode_points: usize,
    /// Candidates listed on stdout.
    #[arg(long, default_value_t = 10)]
    pub top: usize,
    /// Worker processes; default: the number of cores.
    #[arg(long)]
    pub workers: Option<usize>,
    /// Write the JSON report here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite `--out` if it exists.
    #[arg(long)]
    pub force: bool,
}

/// The candidates, in `na, nb, nc, nk` lexicographic order (independent of the workers).
fn candidates(args: &ArmaxArgs) -> anyhow::Result<Vec<Orders>> {
    let grid = match &args.orders {
        Some(OrderRanges([a, b, c, k])) => grid(a.clone(), b.clone(), c.clone(), k.clone()),
        None => vec![Orders {
            na: args.na.unwrap_or(SEED_ORDERS.na),
            nb: args.nb.unwrap_or(SEED_ORDERS.nb),
            nc: args.nc.unwrap_or(SEED_ORDERS.nc),
            nk: args.nk.unwrap_or(SEED_ORDERS.nk),
        }],
    };
    if let Err(e) = study::check_candidates(&grid) {
        usage!("{e}");
    }
    Ok(grid)
}

/// `coordinator armax`.
pub fn run(args: &ArmaxArgs) -> anyhow::Result<ExitCode> {
    check_out(&args.out, args.force)?;
    let criterion = args.criterion;
    let grid = candidates(args)?;
    if args.bode_points < 2 {
        usage!("--bode-points {}: expected at least 2", args.bode_points);
    }
    if criterion != Criterion::HeldOut && args.held_out.is_some() {
        usage!("--held-out needs --criterion held-out");
    }
    let dir = args.dataset.clone().unwrap_or_else(default_dataset);
    let started = std::time::Instant::now();
    let store = load_targets(&dir, true, biodyn::preprocess::Align::Auto)?;
    let view = store.view();
    if view.channel(&args.output).is_none() {
        bail!(
            "dataset {} has no output channel `{}` (its outputs are {:?}, input `{}`)",
            dir.display(),
            args.output,
            view.index.channels,
            view.index.input
        );
    }
    let (estimation, held_out) = study::split_trials(&store, criterion, args.held_out.as_deref())
        .map_err(|e| {
        let flag = match (&e, &args.held_out) {
            (StudyError::NoSuchTrial(_), Some(id)) => format!("--held-out {id}"),
            (StudyError::TooFewTrials(_), _) => "--criterion held-out".into(),
            _ => format!("dataset {}", dir.display()),
        };
        anyhow::Error::from(e).context(flag)
    })?;
    let start = common_start(&grid);
    study::check_data(&store, &estimation, &grid, start)?;
    if !held_out.is_empty() {
        study::check_data(&store, &held_out, &grid, start)?;
    }
    let options = ArmaxOptions {
        tolerance_percent: args.tolerance,
        max_iterations: args.max_iterations,
        limit_error: args.limit_error,
        start: Some(start),
    };
    options.check()?;
    let jobs: Vec<ArmaxJob> = grid
        .iter()
        .map(|&orders| ArmaxJob {
            output: args.output.clone(),
            estimation: estimation.clone(),
            held_out: held_out.clone(),
            orders,
            options: options.clone(),
        })
        .collect();

    let mut pool = start_pool(&store, args.workers)?;
    let progress = Progress::new();
    let fits = work::run(
        &mut PoolBackend {
            pool: &mut pool,
            progress: &|done, total| progress.items(done, total),
        },
        &jobs,
    );
    progress.finish();
    drop(pool);
    let fits = fits?;
    let ranked = rank(&fits, criterion)?;
    let settings = ReportSettings {
        output: args.output.clone(),
        criterion,
        options,
        compare_model: args.compare_model.clone(),
        bode_points: args.bode_points,
    };
    let report = Report::build(&store, &estimation, &held_out, &fits, &ranked, &settings)?;
    print!("{}", report.to_table(args.top));
    eprintln!(
        "{} candidates in {:.2} s",
        grid.len(),
        started.elapsed().as_secs_f64()
    );
    if let Some(out) = &args.out {
        let json = serde_json::to_string_pretty(&report)?;
        write_out(out, &(json + "\n"), args.force)?;
        eprintln!("report written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
