//! `coordinator campaign run`: the plan's items, each as a child process
//! `coordinator <analysis> --out <tmp>`, journalled; then the summary.

use super::lock::Lock;
use super::progress::Progress;
use super::{load_plan, now_unix, RunArgs};
use crate::{INTERRUPTED as EXIT_INTERRUPTED, SOME_FAILED as EXIT_SOME_FAILED};
use anyhow::Context;
use biodyn::campaign::hash;
use biodyn::campaign::items::{self, Identities, ItemList, Shard};
use biodyn::campaign::journal::{write_atomic, Entry, Journal, Status};
use biodyn::campaign::plan::{Item, Plan};
use biodyn::campaign::summary::Summary;
use std::io::{BufRead, Write};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, ExitCode, Stdio};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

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
    let exited = wait_unreaped(child.id());
    let mut signalled = false;
    while let Err(mpsc::RecvTimeoutError::Timeout) = exited.recv_timeout(Duration::from_millis(50))
    {
        if let Some(l) = latest.lock().unwrap_or_else(|p| p.into_inner()).take() {
            progress.line(&l);
        }
        if cancel.load(Ordering::Relaxed) && !signalled {
            // SAFETY: signals our own child, which we have not reaped
            // (`wait_unreaped` leaves it a zombie until `child.wait()`).
            unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
            signalled = true;
        }
    }
    let status = child.wait()?;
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

/// A channel that receives once child `pid` has exited, at once: a thread
/// waits for the exit with `waitid(WNOWAIT)`, which leaves the child
/// unreaped (its pid cannot be reused while the caller may still signal
/// it). Polling `try_wait` every 50 ms instead left ≈ 25 ms idle per item.
fn wait_unreaped(pid: u32) -> mpsc::Receiver<()> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        loop {
            // SAFETY: `info` is a valid siginfo_t for waitid to fill.
            let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
            let r = unsafe {
                libc::waitid(
                    libc::P_PID,
                    pid as libc::id_t,
                    &mut info,
                    libc::WEXITED | libc::WNOWAIT,
                )
            };
            if r == 0 || std::io::Error::last_os_error().kind() != std::io::ErrorKind::Interrupted {
                break;
            }
        }
        // Any other error also ends the wait: `child.wait()` then blocks.
        let _ = tx.send(());
    });
    rx
}

pub(super) fn run_items(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let plan = load_plan(&args.plan)?;
    let shard = args.shard.as_deref().map(Shard::from_str).transpose()?;
    let dir = &args.dir;
    let reports = dir.join("reports");
    let logs = dir.join("logs");
    for d in [dir, &reports, &logs] {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    let (lock_name, journal_name) = (items::lock_name(shard), items::journal_name(shard));
    // A whole run excludes every other run; shards exclude a whole run
    // and their own shard.
    let whole = shard.is_none();
    let _lock = Lock::take(dir, &lock_name, &|other| whole || other == "campaign.lock")?;
    let cancel = crate::shared::cancel_flag()?;

    let all_items = plan.items();
    let ids = Identities::new(&plan)?;
    let listed = ItemList::new(&ids, &all_items)?;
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
    let mine = items::select(&all_items, shard);
    let todo: Vec<(&Item, String)> = mine
        .iter()
        .map(|it| Ok((it, ids.of(it)?)))
        .collect::<anyhow::Result<Vec<_>>>()?
        .into_iter()
        .filter(|(it, id)| !items::is_done(&journal, it, id, dir))
        .collect();
    eprintln!(
        "campaign: {} items{}, {} done earlier, {} to run",
        mine.len(),
        shard.map_or(String::new(), |s| format!(
            " in shard {}/{}",
            s.index, s.count
        )),
        mine.len() - todo.len(),
        todo.len()
    );
    let runner = Runner {
        plan: &plan,
        ids: &ids,
        reports: &reports,
        logs: &logs,
        writer: &lock_name,
        workers: args.workers.or(plan.workers),
        cancel: &cancel,
        progress: Progress::new(todo.len()),
    };
    let mut failed = 0;
    for (n, (item, id)) in todo.iter().enumerate() {
        if cancel.load(Ordering::Relaxed) {
            break;
        }
        match runner.run(&mut journal, n, item, id)? {
            Ran::Interrupted => break,
            Ran::Done => {}
            Ran::Failed(_) => failed += 1,
        }
    }
    runner.progress.clear();
    if cancel.load(Ordering::Relaxed) {
        eprintln!("campaign: interrupted; run it again to resume");
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if shard.is_none() {
        let outcomes = items::outcomes(&ids, &all_items, &journal, dir)?;
        write_summary(dir, &Summary::build(&plan, &outcomes)?)?;
    }
    Ok(if failed > 0 {
        ExitCode::from(EXIT_SOME_FAILED)
    } else {
        ExitCode::SUCCESS
    })
}

/// What running one item of a campaign needs.
struct Runner<'a> {
    plan: &'a Plan,
    ids: &'a Identities<'a>,
    reports: &'a Path,
    logs: &'a Path,
    /// The journal's writer (the lock's name).
    writer: &'a str,
    workers: Option<usize>,
    cancel: &'a AtomicBool,
    progress: Progress,
}

impl Runner<'_> {
    /// Runs item `n` (`item`, identity `id`) as a child process, journalled
    /// before and after; its report is moved into place once complete.
    fn run(&self, journal: &mut Journal, n: usize, item: &Item, id: &str) -> anyhow::Result<Ran> {
        let started = now_unix();
        let clock = Instant::now();
        let mut entry = Entry {
            item: item.key.clone(),
            identity: id.to_string(),
            status: Status::Started,
            started_unix_s: started,
            seconds: 0.0,
            report_sha256: None,
            error: None,
            writer: self.writer.to_string(),
        };
        journal.append(entry.clone())?;
        self.progress.start(n + 1, &item.key);
        let file = self.reports.join(item.report_file());
        let tmp = self.reports.join(format!(
            ".{}.tmp-{}",
            item.report_file(),
            std::process::id()
        ));
        let log = self
            .logs
            .join(format!("{}.log", item.key.replace('/', ".")));
        let ran = run_child(
            &items::command_line(self.plan, item, self.ids.spec(item)?),
            self.workers,
            &tmp,
            &log,
            self.cancel,
            &self.progress,
        )?;
        let seconds = clock.elapsed().as_secs_f64();
        entry.status = Status::Done;
        entry.seconds = seconds;
        match &ran {
            Ran::Interrupted => {
                let _ = std::fs::remove_file(&tmp);
            }
            Ran::Done => {
                // The report is made durable before the journal says so.
                std::fs::File::open(&tmp)?.sync_all()?;
                std::fs::rename(&tmp, &file)?;
                entry.report_sha256 = Some(hash::file(&file)?);
                journal.append(entry)?;
                self.progress
                    .finish(n + 1, &item.key, &format!("done in {seconds:.2} s"));
            }
            Ran::Failed(err) => {
                let _ = std::fs::remove_file(&tmp);
                entry.status = Status::Failed;
                entry.error = Some(err.clone());
                journal.append(entry)?;
                self.progress.finish(
                    n + 1,
                    &item.key,
                    &format!("FAILED after {seconds:.2} s: {err}"),
                );
            }
        }
        Ok(ran)
    }
}

/// Writes the campaign's summary (`summary.json`, `summary.txt`) into
/// `dir` and prints its table.
fn write_summary(dir: &Path, summary: &Summary) -> anyhow::Result<()> {
    let table = summary.to_table();
    write_atomic(
        &dir.join("summary.json"),
        (serde_json::to_string_pretty(summary)? + "\n").as_bytes(),
    )?;
    write_atomic(&dir.join("summary.txt"), table.as_bytes())?;
    print!("{table}");
    eprintln!("summary written to {}", dir.join("summary.json").display());
    Ok(())
}
