//! The items of a campaign run: the shard a run takes ([`Shard`]), each
//! item's identity ([`Identities`]), the list a run leaves for `status`
//! (`items.json`, [`ItemList`]), each item's command line, which items are
//! done (journal entry and report hash agree), and the outcomes the merge
//! summarises.

use super::hash;
use super::journal::{Journal, Status};
use super::plan::{self, AnalysisOption, AnalysisSpec, Item, Plan};
use super::summary::Outcome;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use thiserror::Error;

/// Errors of a run's items.
#[derive(Debug, Error)]
pub enum ItemsError {
    /// A shard that is not `I/N` with 1 ≤ I ≤ N.
    #[error("--shard {0}: expected I/N with 1 ≤ I ≤ N")]
    Shard(String),
    /// A dataset of the plan could not be read (for its content hash).
    #[error("cannot read dataset {dir}")]
    Dataset {
        /// The dataset directory.
        dir: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An item's analysis is not in the plan.
    #[error("an item's analysis is not in the plan")]
    NoSpec,
    /// An item's report could not be read.
    #[error("cannot read {path}")]
    Report {
        /// The report.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Shard `index` of `count` (1-based) of a plan's items.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which shard, 1 ≤ index ≤ count.
    pub index: usize,
    /// How many shards.
    pub count: usize,
}

impl FromStr for Shard {
    type Err = ItemsError;

    fn from_str(s: &str) -> Result<Shard, ItemsError> {
        let parsed = s
            .split_once('/')
            .and_then(|(i, n)| Some((i.parse::<usize>().ok()?, n.parse::<usize>().ok()?)));
        match parsed {
            Some((index, count)) if count >= 1 && (1..=count).contains(&index) => {
                Ok(Shard { index, count })
            }
            _ => Err(ItemsError::Shard(s.to_string())),
        }
    }
}

/// The lock file name of a run of `shard` (`None`: the whole plan).
pub fn lock_name(shard: Option<Shard>) -> String {
    match shard {
        Some(Shard { index, count }) => format!("campaign.shard-{index}-of-{count}.lock"),
        None => "campaign.lock".to_string(),
    }
}

/// The journal file name of a run of `shard` (`None`: the whole plan).
pub fn journal_name(shard: Option<Shard>) -> String {
    match shard {
        Some(Shard { index, count }) => format!("journal.shard-{index}-of-{count}.log"),
        None => "journal.log".to_string(),
    }
}

/// The items a run of `shard` takes from `all`.
pub fn select(all: &[Item], shard: Option<Shard>) -> Vec<Item> {
    match shard {
        Some(s) => plan::shard(all, s.index, s.count),
        None => all.to_vec(),
    }
}

/// The identities of a plan's items: its datasets' content hashes, read
/// once.
pub struct Identities<'a> {
    plan: &'a Plan,
    dataset_hashes: Vec<String>,
}

impl<'a> Identities<'a> {
    /// Hashes every dataset of `plan`.
    pub fn new(plan: &'a Plan) -> Result<Identities<'a>, ItemsError> {
        let dataset_hashes = plan
            .datasets
            .iter()
            .map(|ds| {
                hash::directory(&ds.dir).map_err(|source| ItemsError::Dataset {
                    dir: ds.dir.clone(),
                    source,
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(Identities {
            plan,
            dataset_hashes,
        })
    }

    /// The analysis spec of `item`.
    pub fn spec(&self, item: &Item) -> Result<&'a AnalysisSpec, ItemsError> {
        self.plan.spec(item.analysis).ok_or(ItemsError::NoSpec)
    }

    /// The identity of `item` ([`Item::identity`]).
    pub fn of(&self, item: &Item) -> Result<String, ItemsError> {
        Ok(item.identity(self.spec(item)?, &self.dataset_hashes[item.dataset]))
    }
}

/// The list of items a run writes (`items.json`), for `status`.
#[derive(Debug, Serialize, Deserialize)]
pub struct ItemList {
    /// The plan file (canonical where possible).
    pub plan: PathBuf,
    /// Every item of the plan.
    pub items: Vec<ListedItem>,
}

/// One item of an [`ItemList`].
#[derive(Debug, Serialize, Deserialize)]
pub struct ListedItem {
    /// The item's key.
    pub key: String,
    /// Its identity.
    pub identity: String,
    /// Its report, relative to the campaign directory.
    pub report: String,
}

impl ItemList {
    /// The list of `items` of `ids`' plan.
    pub fn new(ids: &Identities, items: &[Item]) -> Result<ItemList, ItemsError> {
        let file = &ids.plan.file;
        Ok(ItemList {
            plan: std::fs::canonicalize(file).unwrap_or_else(|_| file.clone()),
            items: items
                .iter()
                .map(|it| {
                    Ok(ListedItem {
                        key: it.key.clone(),
                        identity: ids.of(it)?,
                        report: report_path(it),
                    })
                })
                .collect::<Result<_, ItemsError>>()?,
        })
    }
}

/// The report of `item`, relative to the campaign directory.
pub fn report_path(item: &Item) -> String {
    format!("reports/{}", item.report_file())
}

/// The command-line arguments of an analysis option.
pub fn option_args(o: &AnalysisOption) -> Vec<String> {
    let flag = format!("--{}", o.key);
    if o.flag {
        return vec![flag];
    }
    o.values
        .iter()
        .flat_map(|v| [flag.clone(), v.clone()])
        .collect()
}

/// The coordinator command line of `item` (without the program, `--out`
/// and `--workers`).
pub fn command_line(plan: &Plan, item: &Item, spec: &AnalysisSpec) -> Vec<String> {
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

/// Whether `item` of identity `id` is done in campaign `dir`: the journal
/// says so and its report has the hash recorded.
pub fn is_done(journal: &Journal, item: &Item, id: &str, dir: &Path) -> bool {
    journal
        .done(&item.key, id)
        .is_some_and(|e| hash::file(&dir.join(report_path(item))).ok() == e.report_sha256)
}

/// What became of each of `items` in campaign `dir`, for the summary:
/// done (with its report), failed (the latest entry), or pending.
pub fn outcomes(
    ids: &Identities,
    items: &[Item],
    journal: &Journal,
    dir: &Path,
) -> Result<Vec<(Item, Outcome)>, ItemsError> {
    items
        .iter()
        .map(|it| {
            let id = ids.of(it)?;
            let file = report_path(it);
            let outcome = if is_done(journal, it, &id, dir) {
                let path = dir.join(&file);
                let text = std::fs::read_to_string(&path)
                    .map_err(|source| ItemsError::Report { path, source })?;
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
        .collect()
}
