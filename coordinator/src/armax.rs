//! `coordinator armax`: seat-to-head ARMAX models as in seed 003 (Carnevale et al., §4: MATLAB
//! `armax`, orders 8/8/3, delay 2, tolerance 1e-6, 200 iterations, three trials at 62.5 Hz),
//! either that one configuration or an order search whose candidates are spread over the
//! workers as [`ArmaxJob`] items and ranked by AIC, BIC or held-out loss.
//!
//! Preprocessing is [`biodyn::preprocess`] by kind of excitation (`--align`): transient sets
//! get bias removal, onset alignment and the longest common window; continuous ones (random
//! vibration, rides) keep each trial's whole record less the filter's edge transient, its mean
//! removed. Each trial is one ARMAX experiment. `--lowpass-hz auto` (the default) gives transient
//! sets, and continuous ones whose inputs rest at both ends (runs over obstacles, as seed 003's
//! stick ride), seed 003's zero-phase 2nd-order low-pass at 15 Hz and keeps other continuous
//! ones (stationary vibration) raw; a cut-off or `none` forces the choice. Seed 003 band-passed
//! instead; filtering input and output with the same zero-phase filter leaves `B/A` unbiased, so
//! the low-pass only limits where the identified curve is supported by data (below ~15 Hz) — but
//! it colours the innovations, which the ARMAX noise model takes as white, and the order search
//! then fits the filter with `C`.
//! The report checks the best model's noise model ([`biodyn::armax::checks`]).

use crate::shared::{check_out, load_targets_with, start_pool, usage, write_out, Progress};
use anyhow::{bail, Context};
use biodyn::armax::report::{Chosen, LowpassChoice, Report, ReportSettings};
use biodyn::armax::search::{common_start, grid, rank, Criterion};
use biodyn::armax::study::{self, OrderRanges, StudyError, SEED_ORDERS};
use biodyn::armax::{ArmaxJob, ArmaxOptions, Orders};
use biodyn::dsp::ButterworthSpec;
use biodyn::ipc::PoolBackend;
use biodyn::model::library::ModelName;
use biodyn::preprocess::{Align, Bias, Mode, ModeChoice, PreprocessOptions};
use biodyn::targets::TargetStore;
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
    /// Trials: `onset` (aligned on the event), `none` (each trial's whole record, for random
    /// vibration and rides) or `auto` (from the manifest and the data).
    #[arg(long, default_value = "auto")]
    pub align: Align,
    /// Zero-phase 2nd-order Butterworth low-pass applied to input and output, Hz, `none` (raw
    /// records: the innovations stay white, as the ARMAX noise model assumes) or `auto` (15 Hz as
    /// seed 003 for transient sets and runs that rest at both ends, none for other continuous sets).
    #[arg(long, default_value = "auto")]
    pub lowpass_hz: String,
    /// Continuous records' bias: `mean` (each kept record's) or `highpass:F`, a zero-phase
    /// 2nd-order Butterworth high-pass at F Hz that also removes slow drift.
    #[arg(long, default_value = "mean")]
    pub bias: Bias,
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
    pub compare_model: ModelName,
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

/// `--lowpass-hz`: `None` for `auto`, else the low-pass given (a cut-off in Hz, 2nd order as the
/// library's default, or `none`).
fn lowpass(text: &str) -> anyhow::Result<Option<Option<ButterworthSpec>>> {
    match text {
        "auto" => return Ok(None),
        "none" => return Ok(Some(None)),
        _ => {}
    }
    match text.parse::<f64>() {
        Ok(cutoff_hz) if cutoff_hz.is_finite() && cutoff_hz > 0.0 => {
            Ok(Some(Some(ButterworthSpec {
                cutoff_hz,
                ..ButterworthSpec::default()
            })))
        }
        _ => usage!("--lowpass-hz {text}: expected a cut-off in Hz > 0, `none` or `auto`"),
    }
}

/// The preprocessed targets and what the report says of their preprocessing.
struct Prepared {
    store: TargetStore,
    /// The low-pass asked of the preprocessing.
    lowpass: Option<ButterworthSpec>,
    choice: LowpassChoice,
    mode: ModeChoice,
    /// The manifest's `filtered` as JSON text, when not null.
    data_filtered: Option<String>,
}

/// Loads and preprocesses `dir` with the low-pass of `--lowpass-hz`. Under `auto` the mode is
/// chosen as with seed 003's 15 Hz filter (as before `auto` existed); a transient set keeps that
/// filter, and so does a continuous one most of whose trials' inputs (at least half) rest at both ends
/// ([`study::rest_at_both_ends`]: a bounded run over obstacles, as seed 003's stick ride
/// `datasets/sth62`); other continuous sets (stationary random vibration, rides) are
/// preprocessed again unfiltered, in the mode already chosen.
fn prepare(dir: &Path, args: &ArmaxArgs) -> anyhow::Result<Prepared> {
    let given = lowpass(&args.lowpass_hz)?;
    let options = |align, filter| PreprocessOptions {
        align,
        filter,
        bias: args.bias,
        ..PreprocessOptions::default()
    };
    let seed = ButterworthSpec::default();
    let filter = given.unwrap_or(Some(seed));
    let store = load_targets_with(dir, true, &options(args.align, filter))?;
    let mode = store.index().preprocessing.clone();
    let manifest = biodyn::dataset::read_manifest(dir)
        .with_context(|| format!("cannot use dataset {}", dir.display()))?;
    let data_filtered = manifest
        .filtered
        .filter(|f| !f.is_null())
        .map(|f| f.to_string());
    let (store, lowpass, chosen, reason) = match (given, mode.mode) {
        (Some(filter), _) => {
            let reason = match filter {
                Some(spec) => format!("--lowpass-hz {} given", spec.cutoff_hz),
                None => "--lowpass-hz none given: raw records".to_string(),
            };
            (store, filter, Chosen::Given, reason)
        }
        (None, Mode::Transient) => {
            let reason = format!(
                "transient set (onset-aligned): seed 003's {} Hz low-pass",
                seed.cutoff_hz
            );
            (store, Some(seed), Chosen::Auto, reason)
        }
        (None, Mode::Continuous) if study::rest_at_both_ends(&store) => {
            let reason = format!(
                "continuous set most of whose inputs rest at both ends (a bounded run over \
                obstacles, as seed 003's stick ride): seed 003's {} Hz low-pass",
                seed.cutoff_hz
            );
            (store, Some(seed), Chosen::Auto, reason)
        }
        (None, Mode::Continuous) => {
            // The mode stays the one chosen above (an unfiltered input could look otherwise).
            let (raw, _clipped) = TargetStore::load_with(dir, true, &options(Align::None, None))
                .with_context(|| format!("cannot use dataset {}", dir.display()))?;
            let reason =
                "stationary continuous set: raw records, so the innovations stay white as \
                the ARMAX noise model assumes"
                    .to_string();
            (raw, None, Chosen::Auto, reason)
        }
    };
    let (cutoff_hz, reason) = match (&data_filtered, lowpass) {
        (Some(how), Some(_)) => (
            None,
            format!("{reason}; not applied: the manifest says the data came filtered ({how})"),
        ),
        (Some(how), None) => (None, format!("{reason}; the data came filtered ({how})")),
        (None, spec) => (spec.map(|s| s.cutoff_hz), reason),
    };
    Ok(Prepared {
        store,
        lowpass,
        choice: LowpassChoice {
            cutoff_hz,
            chosen,
            reason,
        },
        mode,
        data_filtered,
    })
}

/// The estimation and held-out trials of `store` (from `dir`) for
/// `args`, checked for every candidate of `grid`, and the candidates'
/// common start sample.
fn split(
    args: &ArmaxArgs,
    dir: &Path,
    store: &TargetStore,
    grid: &[Orders],
) -> anyhow::Result<(Vec<usize>, Vec<usize>, usize)> {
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
    let (estimation, held_out) =
        study::split_trials(store, args.criterion, args.held_out.as_deref()).map_err(|e| {
            let flag = match (&e, &args.held_out) {
                (StudyError::NoSuchTrial(_), Some(id)) => format!("--held-out {id}"),
                (StudyError::TooFewTrials(_), _) => "--criterion held-out".into(),
                _ => format!("dataset {}", dir.display()),
            };
            anyhow::Error::from(e).context(flag)
        })?;
    let start = common_start(grid);
    study::check_data(store, &estimation, grid, start)?;
    if !held_out.is_empty() {
        study::check_data(store, &held_out, grid, start)?;
    }
    Ok((estimation, held_out, start))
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
    let Prepared {
        store,
        lowpass,
        choice,
        mode,
        data_filtered,
    } = prepare(&dir, args)?;
    let (estimation, held_out, start) = split(args, &dir, &store, &grid)?;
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

    let prepared = started.elapsed();
    let mut pool = start_pool(&store, args.workers)?;
    let pooled = started.elapsed();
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
    let searched = started.elapsed();
    let ranked = rank(&fits, criterion)?;
    let settings = ReportSettings {
        output: args.output.clone(),
        criterion,
        options,
        compare_model: args.compare_model.to_string(),
        bode_points: args.bode_points,
        lowpass,
        bias: args.bias,
        lowpass_choice: choice,
        preprocessing_mode: mode,
        data_filtered,
    };
    let report = Report::build(&store, &estimation, &held_out, &fits, &ranked, &settings)?;
    print!("{}", report.to_table(args.top));
    let secs = |d: std::time::Duration| d.as_secs_f64();
    eprintln!(
        "{} candidates in {:.2} s: load and preprocess {:.2} s, worker start {:.2} s, \
        search {:.2} s, report {:.2} s",
        grid.len(),
        secs(started.elapsed()),
        secs(prepared),
        secs(pooled - prepared),
        secs(searched - pooled),
        secs(started.elapsed() - searched)
    );
    if let Some(out) = &args.out {
        let json = serde_json::to_string_pretty(&report)?;
        write_out(out, &(json + "\n"), args.force)?;
        eprintln!("report written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
