//! `coordinator armax`: seat-to-head ARMAX models as in seed 003 (Carnevale et al., §4: MATLAB
//! `armax`, orders 8/8/3, delay 2, tolerance 1e-6, 200 iterations, three trials at 62.5 Hz),
//! either that one configuration or an order search whose candidates are spread over the
//! workers as [`Job::Armax`] items and ranked by AIC, BIC or held-out loss.
//!
//! Preprocessing is the library's default [`biodyn::preprocess`] (bias removal, zero-phase
//! 2nd-order 15 Hz low-pass, onset alignment, longest common window) applied to every trial;
//! each trial is one ARMAX experiment. Seed 003 band-passed instead; filtering input and output
//! with the same zero-phase filter leaves `B/A` unbiased, so the low-pass only limits where the
//! identified curve is supported by data (below ~15 Hz).

use crate::fit::{check_out, load_targets, start_pool, write_out, Progress};
use anyhow::{bail, Context};
use biodyn::armax::search::{common_start, grid, rank, Criterion, Ranked};
use biodyn::armax::{ArmaxFit, ArmaxOptions, BodeData, BodePeak, Orders, Termination};
use biodyn::fit::{Executor, Job, JobResult, ModelSpec, TargetKind, TargetStore};
use biodyn::ipc::PoolExecutor;
use clap::Args;
use serde::Serialize;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The bundled 62.5 Hz seat-to-head set (seed 003's rate), beside the bump set.
pub fn default_dataset() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sth62")
}

/// Seed 003's orders `[na nb nc nk]` = `[8 8 3 2]`.
const SEED_ORDERS: Orders = Orders {
    na: 8,
    nb: 8,
    nc: 3,
    nk: 2,
};

/// Options of `coordinator armax`.
#[derive(Args, Debug, Clone)]
pub struct ArmaxArgs {
    /// Dataset directory (wbv-dataset/1); default: the bundled 62.5 Hz seat-to-head set.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Order search ranges, e.g. `na=1..10,nb=1..10,nc=0..4,nk=0..3` (inclusive; `nk=2` for one value).
    #[arg(long, conflicts_with_all = ["na", "nb", "nc", "nk"])]
    pub orders: Option<String>,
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
    pub criterion: String,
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

/// The JSON report (documented in docs/ARMAX.md).
#[derive(Serialize)]
struct Report {
    dataset: String,
    fs_hz: f64,
    input: String,
    output: String,
    preprocessing: &'static str,
    trials: Vec<TrialInfo>,
    criterion: &'static str,
    estimation_trials: Vec<String>,
    held_out_trial: Option<String>,
    options: ArmaxOptions,
    best: Best,
    candidates: Vec<Candidate>,
    transmissibility: Transmissibility,
}

#[derive(Serialize)]
struct TrialInfo {
    id: String,
    samples: usize,
}

/// The winning candidate in full.
#[derive(Serialize)]
struct Best {
    na: usize,
    nb: usize,
    nc: usize,
    nk: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    a_std_errors: Vec<f64>,
    b_std_errors: Vec<f64>,
    c_std_errors: Vec<f64>,
    fit_percent_prediction: Vec<f64>,
    fit_percent_simulation: Vec<f64>,
    aic: f64,
    bic: f64,
    fpe: f64,
    loss: f64,
    noise_variance: f64,
    held_out_loss: Option<f64>,
    n_samples: usize,
    start: usize,
    iterations: usize,
    termination: Termination,
    residual_autocorrelation_exceedances: usize,
    residual_cross_correlation_exceedances: usize,
}

/// One row of the ranking.
#[derive(Serialize)]
struct Candidate {
    rank: usize,
    na: usize,
    nb: usize,
    nc: usize,
    nk: usize,
    parameters: usize,
    score: f64,
    aic: f64,
    bic: f64,
    fpe: f64,
    loss: f64,
    held_out_loss: Option<f64>,
    fit_percent_prediction: Vec<f64>,
    fit_percent_simulation: Vec<f64>,
    iterations: usize,
    termination: Termination,
}

/// One curve with its peak.
#[derive(Serialize)]
struct Curve {
    model: String,
    freq_hz: Vec<f64>,
    magnitude: Vec<f64>,
    phase_deg: Vec<f64>,
    peak: Option<BodePeak>,
}

#[derive(Serialize)]
struct Transmissibility {
    identified: Curve,
    physical: Curve,
}

/// Parses `na=1..10,nb=1..10,nc=0..4,nk=0..3` (each of the four exactly once, `lo..hi`
/// inclusive or a single value) into the ranges of `na, nb, nc, nk`.
fn parse_orders(text: &str) -> anyhow::Result<[RangeInclusive<usize>; 4]> {
    const KEYS: [&str; 4] = ["na", "nb", "nc", "nk"];
    let mut ranges: [Option<RangeInclusive<usize>>; 4] = Default::default();
    let bad = |part: &str, why: &str| {
        anyhow::anyhow!(
            "--orders {text}: `{part}` {why}; expected e.g. na=1..10,nb=1..10,nc=0..4,nk=0..3"
        )
    };
    for part in text.split(',').map(str::trim) {
        let (key, value) = part
            .split_once('=')
            .ok_or_else(|| bad(part, "is not key=range"))?;
        let k = KEYS
            .iter()
            .position(|&k| k == key.trim())
            .ok_or_else(|| bad(part, "names no order (na, nb, nc or nk)"))?;
        let number = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad(part, "has a bound that is not a whole number >= 0"))
        };
        let range = match value.split_once("..") {
            Some((lo, hi)) => number(lo)?..=number(hi)?,
            None => number(value)?..=number(value)?,
        };
        if range.is_empty() {
            return Err(bad(part, "is an empty range (low bound above high bound)"));
        }
        if ranges[k].replace(range).is_some() {
            return Err(bad(part, "repeats an order"));
        }
    }
    match ranges {
        [Some(a), Some(b), Some(c), Some(k)] => Ok([a, b, c, k]),
        _ => {
            let missing: Vec<&str> = (0..4)
                .filter(|&i| ranges[i].is_none())
                .map(|i| KEYS[i])
                .collect();
            bail!(
                "--orders {text}: {} missing; expected all of na, nb, nc, nk",
                missing.join(", ")
            )
        }
    }
}

/// The candidates, in `na, nb, nc, nk` lexicographic order (independent of the workers).
fn candidates(args: &ArmaxArgs) -> anyhow::Result<Vec<Orders>> {
    let grid = match &args.orders {
        Some(text) => {
            let [a, b, c, k] = parse_orders(text)?;
            grid(a, b, c, k)
        }
        None => vec![Orders {
            na: args.na.unwrap_or(SEED_ORDERS.na),
            nb: args.nb.unwrap_or(SEED_ORDERS.nb),
            nc: args.nc.unwrap_or(SEED_ORDERS.nc),
            nk: args.nk.unwrap_or(SEED_ORDERS.nk),
        }],
    };
    if let Some(o) = grid.iter().find(|o| o.parameters() == 0) {
        bail!("orders {o} have no parameters: every candidate needs na + nb + nc >= 1");
    }
    Ok(grid)
}

/// The trial targets split into estimation and held-out ones for `criterion`.
fn split_trials(
    store: &TargetStore,
    criterion: Criterion,
    held_out: Option<&str>,
) -> anyhow::Result<(Vec<usize>, Vec<usize>)> {
    let targets = &store.index().targets;
    let trials: Vec<usize> = (0..targets.len())
        .filter(|&t| targets[t].kind == TargetKind::Trial)
        .collect();
    if criterion != Criterion::HeldOut {
        if held_out.is_some() {
            bail!("--held-out needs --criterion held-out");
        }
        return Ok((trials, Vec::new()));
    }
    if trials.len() < 2 {
        bail!(
            "--criterion held-out needs at least 2 trials (one to fit, one to score); the dataset has {}",
            trials.len()
        );
    }
    let held = match held_out {
        Some(id) => *trials
            .iter()
            .find(|&&t| targets[t].id == id)
            .with_context(|| {
                let ids: Vec<&str> = trials.iter().map(|&t| targets[t].id.as_str()).collect();
                format!("--held-out {id}: no such trial (the trials are {ids:?})")
            })?,
        None => trials[trials.len() - 1],
    };
    Ok((
        trials.into_iter().filter(|&t| t != held).collect(),
        vec![held],
    ))
}

/// Refuses orders the trials cannot carry, before any worker starts: every trial must be
/// longer than the common start, and the prediction errors must outnumber the parameters.
fn check_data(
    store: &TargetStore,
    trials: &[usize],
    grid: &[Orders],
    start: usize,
) -> anyhow::Result<()> {
    let targets = &store.index().targets;
    let widest = grid
        .iter()
        .copied()
        .max_by_key(Orders::initial_samples)
        .unwrap_or(SEED_ORDERS);
    for &t in trials {
        if targets[t].len <= start {
            bail!(
                "trial {} has {} samples but orders {widest} need at least {} (their first {start} samples only feed the regressors)",
                targets[t].id,
                targets[t].len,
                start + 1
            );
        }
    }
    let errors: usize = trials.iter().map(|&t| targets[t].len - start).sum();
    if let Some(o) = grid.iter().find(|o| o.parameters() >= errors) {
        bail!(
            "orders {o} have {} parameters but the trials leave only {errors} prediction errors",
            o.parameters()
        );
    }
    Ok(())
}

fn criterion(name: &str) -> anyhow::Result<(Criterion, &'static str)> {
    Ok(match name {
        "aic" => (Criterion::Aic, "aic"),
        "bic" => (Criterion::Bic, "bic"),
        "held-out" => (Criterion::HeldOut, "held-out"),
        other => bail!("--criterion {other}: expected aic, bic or held-out"),
    })
}

/// Splits `[a…, b…, c…]` (parameters or their standard errors) by the orders.
fn split3(v: &[f64], o: Orders) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (a, rest) = v.split_at(o.na);
    let (b, c) = rest.split_at(o.nb);
    (a.to_vec(), b.to_vec(), c.to_vec())
}

fn best(fit: &ArmaxFit) -> Best {
    let o = fit.orders;
    let (a, b, c) = split3(&fit.parameters, o);
    let (a_se, b_se, c_se) = split3(&fit.std_errors, o);
    Best {
        na: o.na,
        nb: o.nb,
        nc: o.nc,
        nk: o.nk,
        a,
        b,
        c,
        a_std_errors: a_se,
        b_std_errors: b_se,
        c_std_errors: c_se,
        fit_percent_prediction: fit.fit_percent_prediction.clone(),
        fit_percent_simulation: fit.fit_percent_simulation.clone(),
        aic: fit.aic,
        bic: fit.bic,
        fpe: fit.fpe,
        loss: fit.loss,
        noise_variance: fit.noise_variance,
        held_out_loss: fit.held_out_loss,
        n_samples: fit.n_samples,
        start: fit.start,
        iterations: fit.iterations,
        termination: fit.termination,
        residual_autocorrelation_exceedances: fit.residuals.autocorrelation_exceedances(),
        residual_cross_correlation_exceedances: fit.residuals.cross_correlation_exceedances(),
    }
}

fn candidate(rank: usize, r: &Ranked, fit: &ArmaxFit) -> Candidate {
    let o = r.orders;
    Candidate {
        rank,
        na: o.na,
        nb: o.nb,
        nc: o.nc,
        nk: o.nk,
        parameters: o.parameters(),
        score: r.score,
        aic: fit.aic,
        bic: fit.bic,
        fpe: fit.fpe,
        loss: fit.loss,
        held_out_loss: fit.held_out_loss,
        fit_percent_prediction: fit.fit_percent_prediction.clone(),
        fit_percent_simulation: fit.fit_percent_simulation.clone(),
        iterations: fit.iterations,
        termination: fit.termination,
    }
}

fn curve(model: String, bode: BodeData) -> Curve {
    let peak = bode.peak();
    Curve {
        model,
        freq_hz: bode.freq_hz,
        magnitude: bode.magnitude,
        phase_deg: bode.phase_deg,
        peak,
    }
}

/// The identified model's and the physical model's seat-to-`output` transmissibility on the
/// same frequencies, 0 Hz to Nyquist; the physical model gets the first trial's subject masses.
fn transmissibility(
    args: &ArmaxArgs,
    store: &TargetStore,
    fit: &ArmaxFit,
    trial: usize,
) -> anyhow::Result<Transmissibility> {
    let fs = store.index().fs_hz;
    let identified = fit.model.bode(fs, args.bode_points)?;
    let physical = ModelSpec::named(&args.compare_model).build(&store.view(), trial)?;
    let response = physical
        .transmissibility(&args.output, &identified.freq_hz)
        .with_context(|| format!("--compare-model {}", args.compare_model))?;
    let physical = BodeData {
        freq_hz: identified.freq_hz.clone(),
        magnitude: response.iter().map(|r| r.0).collect(),
        phase_deg: response.iter().map(|r| r.1).collect(),
    };
    Ok(Transmissibility {
        identified: curve(format!("ARMAX{}", fit.orders), identified),
        physical: curve(args.compare_model.clone(), physical),
    })
}

fn list(v: &[f64], digits: usize) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:.digits$}")).collect();
    s.join(" ")
}

fn with_se(v: &[f64], se: &[f64]) -> String {
    let s: Vec<String> = v
        .iter()
        .zip(se)
        .map(|(x, e)| format!("{x:.5}±{e:.5}"))
        .collect();
    s.join(" ")
}

fn peak_text(p: &Option<BodePeak>) -> String {
    p.map_or_else(
        || "none".into(),
        |p| format!("{:.3} at {:.2} Hz", p.magnitude, p.freq_hz),
    )
}

impl Report {
    /// The readable summary printed on stdout.
    fn to_table(&self, top: usize) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let trials: Vec<String> = self
            .trials
            .iter()
            .map(|t| format!("{} ({} samples)", t.id, t.samples))
            .collect();
        let _ = writeln!(
            s,
            "ARMAX {} -> {}, dataset {} at {} Hz, trials {}",
            self.input,
            self.output,
            self.dataset,
            self.fs_hz,
            trials.join(", ")
        );
        let _ = writeln!(
            s,
            "criterion {}; estimated on {}{}; tolerance {} %, {} iterations at most",
            self.criterion,
            self.estimation_trials.join(", "),
            self.held_out_trial
                .as_ref()
                .map_or_else(String::new, |t| format!("; scored on held-out trial {t}")),
            self.options.tolerance_percent,
            self.options.max_iterations
        );
        let _ = writeln!(
            s,
            "\n{:>4} {:>3} {:>3} {:>3} {:>3} {:>5} {:>13} {:>13} {:>11} {:>11} {:>9} {:>9} {:>5}",
            "rank",
            "na",
            "nb",
            "nc",
            "nk",
            "par",
            "AIC",
            "BIC",
            "FPE",
            "held-out",
            "pred %",
            "sim %",
            "iter"
        );
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        for c in self.candidates.iter().take(top) {
            let _ = writeln!(
                s,
                "{:>4} {:>3} {:>3} {:>3} {:>3} {:>5} {:>13.3} {:>13.3} {:>11.4e} {:>11} {:>9.2} {:>9.2} {:>5}",
                c.rank,
                c.na,
                c.nb,
                c.nc,
                c.nk,
                c.parameters,
                c.aic,
                c.bic,
                c.fpe,
                c.held_out_loss.map_or_else(|| "-".into(), |v| format!("{v:.4e}")),
                mean(&c.fit_percent_prediction),
                mean(&c.fit_percent_simulation),
                c.iterations
            );
        }
        if self.candidates.len() > top {
            let _ = writeln!(s, "({} candidates in all)", self.candidates.len());
        }
        let b = &self.best;
        let _ = writeln!(
            s,
            "\nbest [{} {} {} {}] ({} iterations, {:?})",
            b.na, b.nb, b.nc, b.nk, b.iterations, b.termination
        );
        let _ = writeln!(s, "  a = {}", with_se(&b.a, &b.a_std_errors));
        let _ = writeln!(s, "  b = {}", with_se(&b.b, &b.b_std_errors));
        let _ = writeln!(s, "  c = {}", with_se(&b.c, &b.c_std_errors));
        let _ = writeln!(
            s,
            "  fit % prediction {} / simulation {} (per estimation trial)",
            list(&b.fit_percent_prediction, 2),
            list(&b.fit_percent_simulation, 2)
        );
        let t = &self.transmissibility;
        let _ = writeln!(
            s,
            "\nseat-to-{} transmissibility, peak gain: identified {}, {} {}",
            self.output,
            peak_text(&t.identified.peak),
            t.physical.model,
            peak_text(&t.physical.peak)
        );
        let _ = writeln!(
            s,
            "{:>8} {:>10} {:>10} {:>10} {:>10}",
            "f Hz", "|H| ARMAX", "deg", "|H| model", "deg"
        );
        let n = t.identified.freq_hz.len();
        let step = n.div_ceil(16).max(1);
        for i in (0..n).step_by(step).chain(std::iter::once(n - 1)) {
            let _ = writeln!(
                s,
                "{:>8.3} {:>10.4} {:>10.1} {:>10.4} {:>10.1}",
                t.identified.freq_hz[i],
                t.identified.magnitude[i],
                t.identified.phase_deg[i],
                t.physical.magnitude[i],
                t.physical.phase_deg[i]
            );
        }
        s
    }
}

/// `coordinator armax`.
pub fn run(args: &ArmaxArgs) -> anyhow::Result<ExitCode> {
    check_out(&args.out, args.force)?;
    let (criterion, criterion_name) = criterion(&args.criterion)?;
    let grid = candidates(args)?;
    if args.bode_points < 2 {
        bail!("--bode-points {}: expected at least 2", args.bode_points);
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
    let (estimation, held_out) = split_trials(&store, criterion, args.held_out.as_deref())?;
    if estimation.is_empty() {
        bail!("dataset {} has no trials", dir.display());
    }
    let start = common_start(&grid);
    check_data(&store, &estimation, &grid, start)?;
    if !held_out.is_empty() {
        check_data(&store, &held_out, &grid, start)?;
    }
    let options = ArmaxOptions {
        tolerance_percent: args.tolerance,
        max_iterations: args.max_iterations,
        limit_error: args.limit_error,
        start: Some(start),
    };
    options.check()?;
    let jobs: Vec<Job> = grid
        .iter()
        .map(|&orders| Job::Armax {
            output: args.output.clone(),
            estimation: estimation.clone(),
            held_out: held_out.clone(),
            orders,
            options: options.clone(),
        })
        .collect();

    let mut pool = start_pool(&store, args.workers)?;
    let progress = Progress::new();
    let results = PoolExecutor {
        pool: &mut pool,
        progress: &|done, total| progress.items(done, total),
    }
    .run(&jobs);
    progress.finish();
    drop(pool);
    let fits = results?
        .into_iter()
        .zip(&jobs)
        .map(|(r, job)| {
            r.validate(job)?;
            match r {
                JobResult::Armax(fit) => Ok(*fit),
                _ => bail!("a worker answered an ARMAX job with another kind of result"),
            }
        })
        .collect::<anyhow::Result<Vec<ArmaxFit>>>()?;
    let ranked = rank(&fits, criterion)?;
    let winner = &fits[ranked[0].index];
    let targets = &store.index().targets;
    let ids = |ts: &[usize]| -> Vec<String> { ts.iter().map(|&t| targets[t].id.clone()).collect() };
    let report = Report {
        dataset: store.index().dataset.clone(),
        fs_hz: store.index().fs_hz,
        input: store.index().input.clone(),
        output: args.output.clone(),
        preprocessing: "biodyn::preprocess defaults per trial: pre-event bias removed, zero-phase \
            2nd-order Butterworth low-pass at 15 Hz (skipped when the manifest's `filtered` says \
            the data already are), onset-aligned, longest common window",
        trials: estimation
            .iter()
            .chain(&held_out)
            .map(|&t| TrialInfo {
                id: targets[t].id.clone(),
                samples: targets[t].len,
            })
            .collect(),
        criterion: criterion_name,
        estimation_trials: ids(&estimation),
        held_out_trial: ids(&held_out).pop(),
        options,
        best: best(winner),
        candidates: ranked
            .iter()
            .enumerate()
            .map(|(i, r)| candidate(i + 1, r, &fits[r.index]))
            .collect(),
        transmissibility: transmissibility(args, &store, winner, estimation[0])?,
    };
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ranges_and_single_values() {
        let [a, b, c, k] = parse_orders("na=1..10, nb=2..3,nc=0..4,nk=2").unwrap();
        assert_eq!((a, b, c, k), (1..=10, 2..=3, 0..=4, 2..=2));
    }

    #[test]
    fn refuses_malformed_orders() {
        for (text, why) in [
            ("na=1..3,nb=1,nc=0", "nk missing"),
            ("na=1..3,nb=1,nc=0,nk=0,na=2", "repeats an order"),
            ("na=3..1,nb=1,nc=0,nk=0", "empty range"),
            ("na=1..x,nb=1,nc=0,nk=0", "not a whole number"),
            ("nx=1,nb=1,nc=0,nk=0", "names no order"),
            ("na,nb=1,nc=0,nk=0", "is not key=range"),
        ] {
            let e = parse_orders(text).unwrap_err().to_string();
            assert!(e.contains(why), "{text}: {e}");
        }
    }
}
