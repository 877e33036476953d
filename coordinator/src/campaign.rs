//! `coordinator campaign run | status | submit`: many (dataset, analysis) items
//! from a plan (`biodyn::campaign`), each run as a `coordinator <analysis>`
//! process of its own, journalled so that a rerun resumes; `submit` runs
//! the same as a Slurm job array and a merge job.
//!
//! An item runs as a child process so that a failing or crashing analysis is
//! recorded and the others go on; the child dies with the campaign
//! (`PR_SET_PDEATHSIG`: SIGTERM, so it stops its own workers).

use anyhow::{bail, Context};
use biodyn::campaign::hash;
use biodyn::campaign::journal::{write_atomic, Entry, Journal, Status};
use biodyn::campaign::plan::{self, AnalysisSpec, Item, Plan};
use biodyn::campaign::summary::{Outcome, Summary};
use clap::{Args, Parser, Subcommand};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, IsTerminal, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

/// Exit status of a run whose items all finished but some failed.
const EXIT_SOME_FAILED: u8 = 4;
/// Exit status of an interrupted run (SIGINT / SIGTERM).
const EXIT_INTERRUPTED: u8 = 130;

/// `coordinator campaign`.
#[derive(Args, Debug)]
pub struct CampaignArgs {
    #[command(subcommand)]
    command: CampaignCommand,
}

#[derive(Subcommand, Debug)]
enum CampaignCommand {
    /// Run (or resume) the plan's items into DIR, then write the summary.
    Run(RunArgs),
    /// Show each item of DIR's campaign: done, running, failed or pending.
    Status(StatusArgs),
    /// Submit the plan to Slurm: a job array of shards and a merge job.
    Submit(SubmitArgs),
}

#[derive(Args, Debug)]
struct RunArgs {
    /// The campaign plan (TOML).
    plan: PathBuf,
    /// Campaign directory: reports, journal, logs, summary.
    #[arg(long)]
    dir: PathBuf,
    /// Worker processes per item; default: the plan's, else the number of cores.
    #[arg(long)]
    workers: Option<usize>,
    /// Run only shard I of N (`I/N`, 1-based) and write no summary.
    #[arg(long)]
    shard: Option<String>,
}

#[derive(Args, Debug)]
struct StatusArgs {
    /// Campaign directory.
    #[arg(long)]
    dir: PathBuf,
}

#[derive(Args, Debug)]
struct SubmitArgs {
    /// The campaign plan (TOML).
    plan: PathBuf,
    /// Campaign directory, on a filesystem every node sees.
    #[arg(long)]
    dir: PathBuf,
    /// Slurm partition; default: the cluster's default.
    #[arg(long)]
    partition: Option<String>,
    /// CPUs per array task (= worker processes per item).
    #[arg(long, default_value_t = 2)]
    cpus_per_task: usize,
    /// Array tasks (shards of items); default: one per item.
    #[arg(long)]
    tasks: Option<usize>,
}

/// `coordinator campaign …`.
pub fn run(args: &CampaignArgs) -> anyhow::Result<ExitCode> {
    match &args.command {
        CampaignCommand::Run(a) => run_items(a),
        CampaignCommand::Status(a) => status(a),
        CampaignCommand::Submit(a) => submit(a),
    }
}

/// The list of items a run wrote, for `status`.
#[derive(Serialize, Deserialize)]
struct ItemList {
    plan: PathBuf,
    items: Vec<ListedItem>,
}

#[derive(Serialize, Deserialize)]
struct ListedItem {
    key: String,
    identity: String,
    report: String,
}

/// Loads the plan and checks every analysis option against its command
/// line, so a bad option is refused with its line before any work.
fn load_plan(path: &Path) -> anyhow::Result<Plan> {
    let plan = Plan::load(path)?;
    let refusal = |argv: &[String]| {
        crate::Cli::try_parse_from(argv).err().map(|e| {
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("");
            first.trim_start_matches("error: ").to_string()
        })
    };
    for spec in &plan.analyses {
        let name = spec.analysis.name();
        let base: Vec<String> = ["coordinator", name, "--dataset", "."]
            .map(String::from)
            .to_vec();
        if let Some(why) = refusal(&base) {
            bail!(
                "{}:{}: analysis `{name}` is not available in this coordinator \
                 (`coordinator {name}`: {why}); expected an analysis it has",
                plan.file.display(),
                spec.line
            );
        }
        for o in &spec.options {
            let mut argv = base.clone();
            argv.extend(option_args(o));
            if let Some(why) = refusal(&argv) {
                bail!(
                    "{}:{}: option `{}` of analysis `{name}`: {why} \
                     (expected an option of `coordinator {name} --help`)",
                    plan.file.display(),
                    o.line,
                    o.key
                );
            }
        }
    }
    Ok(plan)
}

fn option_args(o: &plan::AnalysisOption) -> Vec<String> {
    let flag = format!("--{}", o.key);
    if o.flag {
        return vec![flag];
    }
    o.values
        .iter()
        .flat_map(|v| [flag.clone(), v.clone()])
        .collect()
}

/// The command line of an item (without `--out`, `--workers`).
fn item_args(plan: &Plan, item: &Item, spec: &AnalysisSpec) -> Vec<String> {
    let mut a = vec![
        item.analysis.name().to_string(),
        "--dataset".to_string(),
        plan.datasets[item.dataset].dir.display().to_string(),
    ];
    if let Some(m) = &item.model {
        a.extend(["--model".to_string(), m.clone()]);
    }
    for e in &item.effects {
        a.extend(["--effect".to_string(), e.clone()]);
    }
    for o in &spec.options {
        a.extend(option_args(o));
    }
    a
}

fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let parsed = s
        .split_once('/')
        .and_then(|(i, n)| Some((i.parse::<usize>().ok()?, n.parse::<usize>().ok()?)));
    match parsed {
        Some((i, n)) if n >= 1 && (1..=n).contains(&i) => Ok((i, n)),
        _ => bail!("--shard {s}: expected I/N with 1 ≤ I ≤ N"),
    }
}

fn now_unix() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

fn pid_alive(pid: i32) -> bool {
    // kill(pid, 0) probes without signalling; EPERM means it exists.
    pid > 0
        && (unsafe { libc::kill(pid, 0) } == 0
            || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// A campaign directory's lock: a file with the holder's pid and host,
/// removed on drop. A lock whose process is gone (same host) is stale and
/// taken over.
struct Lock {
    path: PathBuf,
}

/// Who holds a lock file, if a live process on this host (or any process
/// on another host, which cannot be checked) does.
fn live_holder(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut it = text.split_whitespace();
    let pid: i32 = it.next()?.parse().ok()?;
    let host = it.next().unwrap_or("").to_string();
    if host == hostname() && !pid_alive(pid) {
        return None;
    }
    Some(format!("pid {pid} on host {host}"))
}

impl Lock {
    fn take(dir: &Path, name: &str, conflicts: &dyn Fn(&str) -> bool) -> anyhow::Result<Lock> {
        for e in std::fs::read_dir(dir)?.filter_map(Result::ok) {
            let other = e.file_name().to_string_lossy().into_owned();
            if other.ends_with(".lock") && other != name && conflicts(&other) {
                if let Some(who) = live_holder(&e.path()) {
                    bail!(
                        "{} is in use by another campaign ({who}, lock {}); if that process is gone, remove the lock file",
                        dir.display(),
                        e.path().display()
                    );
                }
            }
        }
        let path = dir.join(name);
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    writeln!(f, "{} {}", std::process::id(), hostname())?;
                    f.sync_all()?;
                    return Ok(Lock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if let Some(who) = live_holder(&path) {
                        bail!(
                            "{} is in use by another campaign ({who}, lock {}); if that process is gone, remove the lock file",
                            dir.display(),
                            path.display()
                        );
                    }
                    // Stale: its process is gone.
                    std::fs::remove_file(&path)
                        .with_context(|| format!("cannot remove stale lock {}", path.display()))?;
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("cannot create {}", path.display()))
                }
            }
        }
        bail!("cannot take the lock {}", path.display())
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Progress: a bar for the campaign and a spinner for the running item
/// on a terminal; a line per item otherwise.
struct Progress {
    bars: Option<(MultiProgress, ProgressBar, ProgressBar)>,
    total: usize,
}

impl Progress {
    fn new(total: usize) -> Progress {
        let bars = std::io::stderr().is_terminal().then(|| {
            let multi = MultiProgress::new();
            let all = multi.add(ProgressBar::new(total as u64));
            all.set_style(
                ProgressStyle::with_template(
                    "campaign [{bar:30}] {pos}/{len} items, {elapsed} elapsed, ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let item = multi.add(ProgressBar::new_spinner());
            item.set_style(
                ProgressStyle::with_template("{spinner} {prefix} {elapsed}: {wide_msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            item.enable_steady_tick(Duration::from_millis(200));
            (multi, all, item)
        });
        Progress { bars, total }
    }

    fn start(&self, n: usize, key: &str) {
        match &self.bars {
            Some((_, _, item)) => {
                item.reset_elapsed();
                item.set_prefix(key.to_string());
                item.set_message("starting");
            }
            None => eprintln!("campaign: [{n}/{}] {key}: started", self.total),
        }
    }

    /// The item's latest line of output.
    fn line(&self, text: &str) {
        if let Some((_, _, item)) = &self.bars {
            item.set_message(text.to_string());
        }
    }

    fn finish(&self, n: usize, key: &str, outcome: &str) {
        match &self.bars {
            Some((multi, all, _)) => {
                let _ = multi.println(format!("{key}: {outcome}"));
                all.inc(1);
            }
            None => eprintln!("campaign: [{n}/{}] {key}: {outcome}", self.total),
        }
    }

    fn clear(&self) {
        if let Some((_, all, item)) = &self.bars {
            item.finish_and_clear();
            all.finish_and_clear();
        }
    }
}

/// What became of one item's process.
enum Ran {
    Done,
    Failed(String),
    Interrupted,
}

/// Runs `coordinator <args> --out tmp`, output to `log`; SIGTERM to the
/// child when `cancel` is set.
fn run_child(
    args: &[String],
    workers: Option<usize>,
    out: &Path,
    log: &Path,
    cancel: &AtomicBool,
    progress: &Progress,
) -> anyhow::Result<Ran> {
    let exe = std::env::current_exe().context("cannot find the coordinator's executable")?;
    let log_file =
        std::fs::File::create(log).with_context(|| format!("cannot write {}", log.display()))?;
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .arg("--out")
        .arg(out)
        .arg("--force")
        .stdin(Stdio::null())
        .stdout(log_file.try_clone()?)
        .stderr(Stdio::piped());
    if let Some(w) = workers {
        cmd.arg("--workers").arg(w.to_string());
    }
    // SAFETY: prctl is async-signal-safe; it asks the kernel to send the
    // child SIGTERM when the campaign's thread that forked it dies (also
    // by SIGKILL), so no item outlives its campaign.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn().context("cannot start the item's process")?;
    let stderr = child.stderr.take().context("no stderr pipe")?;
    let last_error: Arc<Mutex<Option<String>>> = Arc::default();
    let latest: Arc<Mutex<Option<String>>> = Arc::default();
    let reader = {
        let last_error = last_error.clone();
        let latest = latest.clone();
        let mut log_file = log_file;
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr)
                .lines()
                .map_while(Result::ok)
            {
                let _ = writeln!(log_file, "{line}");
                if let Some(e) = line.strip_prefix("error: ") {
                    *last_error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
                }
                *latest.lock().unwrap_or_else(|p| p.into_inner()) = Some(line);
            }
        })
    };
    let mut signalled = false;
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break s;
        }
        if let Some(l) = latest.lock().unwrap_or_else(|p| p.into_inner()).take() {
            progress.line(&l);
        }
        if cancel.load(Ordering::Relaxed) && !signalled {
            // SAFETY: signals our own child, which we have not reaped.
            unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
            signalled = true;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let _ = reader.join();
    if cancel.load(Ordering::Relaxed) {
        return Ok(Ran::Interrupted);
    }
    if status.success() && out.is_file() {
        return Ok(Ran::Done);
    }
    let err = last_error
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .take()
        .unwrap_or_else(|| format!("the analysis exited with {status}"));
    Ok(Ran::Failed(err))
}

fn run_items(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let plan = load_plan(&args.plan)?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let dir = &args.dir;
    let reports = dir.join("reports");
    let logs = dir.join("logs");
    for d in [dir, &reports, &logs] {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    let (lock_name, journal_name) = match shard {
        Some((i, n)) => (
            format!("campaign.shard-{i}-of-{n}.lock"),
            format!("journal.shard-{i}-of-{n}.log"),
        ),
        None => ("campaign.lock".to_string(), "journal.log".to_string()),
    };
    // A whole run excludes every other run; shards exclude a whole run
    // and their own shard.
    let whole = shard.is_none();
    let _lock = Lock::take(dir, &lock_name, &|other| whole || other == "campaign.lock")?;

    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("cannot install the SIGINT/SIGTERM handler")?;

    let all_items = plan.items();
    let mut dataset_hashes = Vec::new();
    for ds in &plan.datasets {
        dataset_hashes.push(
            hash::directory(&ds.dir)
                .with_context(|| format!("cannot read dataset {}", ds.dir.display()))?,
        );
    }
    let identity = |item: &Item| -> anyhow::Result<String> {
        let spec = plan
            .spec(item.analysis)
            .context("an item's analysis is not in the plan")?;
        Ok(item.identity(spec, &dataset_hashes[item.dataset]))
    };
    let listed = ItemList {
        plan: std::fs::canonicalize(&plan.file).unwrap_or_else(|_| plan.file.clone()),
        items: all_items
            .iter()
            .map(|it| {
                Ok(ListedItem {
                    key: it.key.clone(),
                    identity: identity(it)?,
                    report: format!("reports/{}", it.report_file()),
                })
            })
            .collect::<anyhow::Result<_>>()?,
    };
    write_atomic(
        &dir.join("items.json"),
        (serde_json::to_string_pretty(&listed)? + "\n").as_bytes(),
    )?;

    let mut journal = Journal::open(&dir.join(&journal_name))
        .with_context(|| format!("cannot read the journal in {}", dir.display()))?;
    for (file, line) in &journal.corrupt {
        eprintln!(
            "warning: {}:{line}: corrupt or truncated journal line ignored (its item is redone)",
            file.display()
        );
    }
    let mine: Vec<Item> = match shard {
        Some((i, n)) => plan::shard(&all_items, i, n),
        None => all_items.clone(),
    };
    let report_ok = |journal: &Journal, item: &Item, id: &str| -> bool {
        journal
            .done(&item.key, id)
            .is_some_and(|e| hash::file(&reports.join(item.report_file())).ok() == e.report_sha256)
    };
    let todo: Vec<(&Item, String)> = mine
        .iter()
        .map(|it| Ok((it, identity(it)?)))
        .collect::<anyhow::Result<Vec<_>>>()?
        .into_iter()
        .filter(|(it, id)| !report_ok(&journal, it, id))
        .collect();
    eprintln!(
        "campaign: {} items{}, {} done earlier, {} to run",
        mine.len(),
        shard.map_or(String::new(), |(i, n)| format!(" in shard {i}/{n}")),
        mine.len() - todo.len(),
        todo.len()
    );
    let workers = args.workers.or(plan.workers);
    let progress = Progress::new(todo.len());
    let mut failed = 0;
    for (n, (item, id)) in todo.iter().enumerate() {
        if cancel.load(Ordering::Relaxed) {
            break;
        }
        let spec = plan
            .spec(item.analysis)
            .context("an item's analysis is not in the plan")?;
        let started = now_unix();
        let clock = Instant::now();
        journal.append(Entry {
            item: item.key.clone(),
            identity: id.clone(),
            status: Status::Started,
            started_unix_s: started,
            seconds: 0.0,
            report_sha256: None,
            error: None,
            writer: lock_name.clone(),
        })?;
        progress.start(n + 1, &item.key);
        let file = reports.join(item.report_file());
        let tmp = reports.join(format!(
            ".{}.tmp-{}",
            item.report_file(),
            std::process::id()
        ));
        let log = logs.join(format!("{}.log", item.key.replace('/', ".")));
        let ran = run_child(
            &item_args(&plan, item, spec),
            workers,
            &tmp,
            &log,
            &cancel,
            &progress,
        )?;
        let seconds = clock.elapsed().as_secs_f64();
        let mut entry = Entry {
            item: item.key.clone(),
            identity: id.clone(),
            status: Status::Done,
            started_unix_s: started,
            seconds,
            report_sha256: None,
            error: None,
            writer: lock_name.clone(),
        };
        match ran {
            Ran::Interrupted => {
                let _ = std::fs::remove_file(&tmp);
                break;
            }
            Ran::Done => {
                // The report is made durable before the journal says so.
                std::fs::File::open(&tmp)?.sync_all()?;
                std::fs::rename(&tmp, &file)?;
                entry.report_sha256 = Some(hash::file(&file)?);
                journal.append(entry)?;
                progress.finish(n + 1, &item.key, &format!("done in {seconds:.2} s"));
            }
            Ran::Failed(err) => {
                let _ = std::fs::remove_file(&tmp);
                failed += 1;
                entry.status = Status::Failed;
                entry.error = Some(err.clone());
                journal.append(entry)?;
                progress.finish(
                    n + 1,
                    &item.key,
                    &format!("FAILED after {seconds:.2} s: {err}"),
                );
            }
        }
    }
    progress.clear();
    if cancel.load(Ordering::Relaxed) {
        eprintln!("campaign: interrupted; run it again to resume");
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if shard.is_none() {
        let outcomes: Vec<(Item, Outcome)> = all_items
            .iter()
            .map(|it| {
                let id = identity(it)?;
                let file = format!("reports/{}", it.report_file());
                let outcome = if report_ok(&journal, it, &id) {
                    let text = std::fs::read_to_string(dir.join(&file))?;
                    Outcome::Done(file, text)
                } else if journal
                    .latest(&it.key, &id)
                    .is_some_and(|e| e.status == Status::Failed)
                {
                    Outcome::Failed
                } else {
                    Outcome::Pending
                };
                Ok((it.clone(), outcome))
            })
            .collect::<anyhow::Result<_>>()?;
        let summary = Summary::build(&plan, &outcomes)?;
        let table = summary.to_table();
        write_atomic(
            &dir.join("summary.json"),
            (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
        )?;
        write_atomic(&dir.join("summary.txt"), table.as_bytes())?;
        print!("{table}");
        eprintln!("summary written to {}", dir.join("summary.json").display());
    }
    Ok(if failed > 0 {
        ExitCode::from(EXIT_SOME_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}

fn status(args: &StatusArgs) -> anyhow::Result<ExitCode> {
    let dir = &args.dir;
    let path = dir.join("items.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{} holds no campaign (no items.json: run `coordinator campaign run` first)",
            dir.display()
        )
    })?;
    let list: ItemList = serde_json::from_str(&text)
        .with_context(|| format!("{}: expected a campaign's item list", path.display()))?;
    let journal = Journal::read_dir(dir)?;
    let now = now_unix();
    let mut counts = [0usize; 4];
    let mut lines = Vec::new();
    for it in &list.items {
        let done = journal
            .done(&it.key, &it.identity)
            .filter(|e| hash::file(&dir.join(&it.report)).ok() == e.report_sha256);
        let (state, detail) = match (done, journal.latest(&it.key, &it.identity)) {
            (Some(e), _) => (
                0,
                format!(
                    "{:.2} s, finished {:.0} s ago",
                    e.seconds,
                    now - e.started_unix_s - e.seconds
                ),
            ),
            (None, Some(e)) if e.status == Status::Failed => (
                2,
                format!(
                    "after {:.2} s, {:.0} s ago: {}",
                    e.seconds,
                    now - e.started_unix_s - e.seconds,
                    e.error.as_deref().unwrap_or("")
                ),
            ),
            (None, Some(e))
                if e.status == Status::Started && live_holder(&dir.join(&e.writer)).is_some() =>
            {
                (1, format!("for {:.0} s", now - e.started_unix_s))
            }
            (None, Some(e)) if e.status == Status::Started => (
                3,
                format!("interrupted {:.0} s ago", now - e.started_unix_s),
            ),
            _ => (3, String::new()),
        };
        counts[state] += 1;
        let name = ["done", "running", "failed", "pending"][state];
        lines.push(format!("{name:<8} {:<48} {detail}", it.key));
    }
    println!("campaign {} (plan {})", dir.display(), list.plan.display());
    for l in lines {
        println!("  {l}");
    }
    println!(
        "{} items: {} done, {} running, {} failed, {} pending",
        list.items.len(),
        counts[0],
        counts[1],
        counts[2],
        counts[3]
    );
    for (file, line) in &journal.corrupt {
        println!(
            "  warning: {}:{line}: corrupt journal line (its item will be redone)",
            file.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `sbatch --parsable` on `script` with `extra` options; returns the job id.
fn sbatch(script: &Path, extra: &[String]) -> anyhow::Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(extra)
        .arg(script)
        .output()
        .context("cannot run sbatch (is Slurm installed and SLURM_CONF set?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    Ok(text.trim().split(';').next().unwrap_or("").to_string())
}

fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

fn submit(args: &SubmitArgs) -> anyhow::Result<ExitCode> {
    let plan = load_plan(&args.plan)?;
    let items = plan.items().len();
    let tasks = args.tasks.unwrap_or(items).clamp(1, items.max(1));
    if args.cpus_per_task == 0 {
        bail!("--cpus-per-task must be at least 1");
    }
    std::fs::create_dir_all(&args.dir)
        .with_context(|| format!("cannot create {}", args.dir.display()))?;
    let dir = std::fs::canonicalize(&args.dir)?;
    let plan_path = std::fs::canonicalize(&args.plan)?;
    let slurm = dir.join("slurm");
    std::fs::create_dir_all(&slurm)?;
    let exe = std::env::current_exe()?;
    let exe = shell_quote(&exe.display().to_string());
    let (p, d) = (
        shell_quote(&plan_path.display().to_string()),
        shell_quote(&dir.display().to_string()),
    );
    // Exit 4 (some items failed, recorded) still lets the merge run.
    let array = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name=biodyn-campaign\n\
         #SBATCH --array=1-{tasks}\n\
         #SBATCH --cpus-per-task={cpus}\n\
         #SBATCH --output={out}/task-%A_%a.out\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --requeue\n\
         {exe} campaign run {p} --dir {d} --shard \"$SLURM_ARRAY_TASK_ID/{tasks}\" --workers \"$SLURM_CPUS_PER_TASK\"\n\
         rc=$?\n\
         [ \"$rc\" -eq {EXIT_SOME_FAILED} ] && exit 0\n\
         exit \"$rc\"\n",
        cpus = args.cpus_per_task,
        out = slurm.display(),
    );
    let merge = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name=biodyn-campaign-merge\n\
         #SBATCH --cpus-per-task={cpus}\n\
         #SBATCH --output={out}/merge-%j.out\n\
         {exe} campaign run {p} --dir {d} --workers \"$SLURM_CPUS_PER_TASK\"\n\
         rc=$?\n\
         [ \"$rc\" -eq {EXIT_SOME_FAILED} ] && exit 0\n\
         exit \"$rc\"\n",
        cpus = args.cpus_per_task,
        out = slurm.display(),
    );
    let (array_sh, merge_sh) = (slurm.join("array.sh"), slurm.join("merge.sh"));
    write_atomic(&array_sh, array.as_bytes())?;
    write_atomic(&merge_sh, merge.as_bytes())?;
    let part: Vec<String> = args
        .partition
        .iter()
        .map(|p| format!("--partition={p}"))
        .collect();
    let array_id = sbatch(&array_sh, &part)?;
    let mut extra = part.clone();
    extra.push(format!("--dependency=afterok:{array_id}"));
    extra.push("--kill-on-invalid-dep=yes".to_string());
    let merge_id = sbatch(&merge_sh, &extra)?;
    println!("array {array_id} ({tasks} tasks, {items} items), merge {merge_id}");
    Ok(ExitCode::SUCCESS)
}
