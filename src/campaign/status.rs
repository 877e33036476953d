//! `campaign status`: the state of each item of a campaign directory from
//! its item list and journals — done, running, failed or pending — as a
//! table.

use super::hash;
use super::items::{ItemList, ListedItem};
use super::journal::{Entry, Journal, Status};
use std::path::{Path, PathBuf};

/// The state of an item.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Its report is done and matches the journal.
    Done,
    /// A live run has started it.
    Running,
    /// Its latest run failed.
    Failed,
    /// Not run, or its run was interrupted.
    Pending,
}

impl State {
    /// The word of the table.
    pub fn name(self) -> &'static str {
        match self {
            State::Done => "done",
            State::Running => "running",
            State::Failed => "failed",
            State::Pending => "pending",
        }
    }
}

/// The status of a campaign directory.
#[derive(Debug)]
pub struct CampaignStatus {
    /// The campaign directory.
    pub dir: PathBuf,
    /// Its plan.
    pub plan: PathBuf,
    /// Per item: key, state and what the table says of it.
    pub items: Vec<(String, State, String)>,
    /// Corrupt journal lines (file, line).
    pub corrupt: Vec<(PathBuf, usize)>,
}

impl CampaignStatus {
    /// The status of the items `list` of campaign `dir` at `now` (Unix
    /// seconds) from `journal`; `live(writer)` tells whether the run
    /// holding the lock file `writer` is alive.
    pub fn new(
        dir: &Path,
        list: &ItemList,
        journal: &Journal,
        now: f64,
        live: &dyn Fn(&Path) -> bool,
    ) -> CampaignStatus {
        let items = list
            .items
            .iter()
            .map(|it| {
                let (state, detail) = state(dir, it, journal, now, live);
                (it.key.clone(), state, detail)
            })
            .collect();
        CampaignStatus {
            dir: dir.to_path_buf(),
            plan: list.plan.clone(),
            items,
            corrupt: journal.corrupt.clone(),
        }
    }

    /// The table `campaign status` prints.
    pub fn to_table(&self) -> String {
        let mut t = format!(
            "campaign {} (plan {})\n",
            self.dir.display(),
            self.plan.display()
        );
        let mut counts = [0usize; 4];
        for (key, state, detail) in &self.items {
            counts[*state as usize] += 1;
            t += &format!("  {:<8} {key:<48} {detail}\n", state.name());
        }
        t += &format!(
            "{} items: {} done, {} running, {} failed, {} pending\n",
            self.items.len(),
            counts[0],
            counts[1],
            counts[2],
            counts[3]
        );
        for (file, line) in &self.corrupt {
            t += &format!(
                "  warning: {}:{line}: corrupt journal line (its item will be redone)\n",
                file.display()
            );
        }
        t
    }
}

/// The state of `it` and its detail.
fn state(
    dir: &Path,
    it: &ListedItem,
    journal: &Journal,
    now: f64,
    live: &dyn Fn(&Path) -> bool,
) -> (State, String) {
    let ago = |e: &Entry| now - e.started_unix_s - e.seconds;
    let done = journal
        .done(&it.key, &it.identity)
        .filter(|e| hash::file(&dir.join(&it.report)).ok() == e.report_sha256);
    match (done, journal.latest(&it.key, &it.identity)) {
        (Some(e), _) => (
            State::Done,
            format!("{:.2} s, finished {:.0} s ago", e.seconds, ago(e)),
        ),
        (None, Some(e)) if e.status == Status::Failed => (
            State::Failed,
            format!(
                "after {:.2} s, {:.0} s ago: {}",
                e.seconds,
                ago(e),
                e.error.as_deref().unwrap_or("")
            ),
        ),
        (None, Some(e)) if e.status == Status::Started && live(&dir.join(&e.writer)) => (
            State::Running,
            format!("for {:.0} s", now - e.started_unix_s),
        ),
        (None, Some(e)) if e.status == Status::Started => (
            State::Pending,
            format!("interrupted {:.0} s ago", now - e.started_unix_s),
        ),
        _ => (State::Pending, String::new()),
    }
}
