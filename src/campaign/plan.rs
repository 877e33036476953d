//! The campaign plan (TOML) and the items it expands to.
//!
//! ```toml
//! # datasets: directories or globs, relative to the plan's directory
//! datasets = ["populations/bump-*", "../datasets/bump40"]
//! # models of the library
//! models = ["bump-2dof", "wei-griffin-2dof"]
//! # effect sets added to every model by `fit`; [] is the model itself (the default)
//! effects = [[], ["seat-nonlinearity"]]
//! # worker processes per item (the command line's --workers wins)
//! workers = 2
//!
//! # a table per analysis; its keys are its command-line options
//! [analysis.fit]
//! levels = 3
//! free = ["k1", "c1"]
//! [analysis.diagnose]
//! null-splits = 200
//! [analysis.armax]
//! ```
//!
//! `assess` (seed 002's assessment) runs per dataset × model, where the
//! coordinator has that command.
//!
//! Items: `fit` runs per dataset × model × effect set, `diagnose` per
//! dataset × model (its candidates are effects already), `armax` per
//! dataset. Every mistake is reported with the plan's file and line.

use crate::model::effects::Effect;
use crate::model::library;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// An analysis of a campaign: a coordinator command run on one dataset
/// (not a work item of [`crate::jobs`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Analysis {
    /// Fit a model (with effects) to the dataset.
    Fit,
    /// Diagnose the gap between a model and the dataset.
    Diagnose,
    /// Estimate and search ARMAX models of the dataset.
    Armax,
    /// Seed 002's assessment of a model on ride recordings (`coordinator
    /// assess`, where the coordinator has it).
    Assess,
}

impl Analysis {
    /// Every analysis, in the order items are listed.
    pub const ALL: [Analysis; 4] = [
        Analysis::Fit,
        Analysis::Diagnose,
        Analysis::Armax,
        Analysis::Assess,
    ];

    /// The name in plans (the coordinator's subcommand).
    pub fn name(self) -> &'static str {
        match self {
            Analysis::Fit => "fit",
            Analysis::Diagnose => "diagnose",
            Analysis::Armax => "armax",
            Analysis::Assess => "assess",
        }
    }

    /// Whether the analysis takes a model of the plan.
    pub fn uses_model(self) -> bool {
        self != Analysis::Armax
    }

    /// Whether the analysis takes the plan's effect sets.
    pub fn uses_effects(self) -> bool {
        self == Analysis::Fit
    }

    fn parse(name: &str) -> Option<Analysis> {
        Analysis::ALL.into_iter().find(|j| j.name() == name)
    }
}

/// Options a plan may not set: the campaign sets them per item.
pub const RESERVED_OPTIONS: [&str; 8] = [
    "dataset", "model", "effect", "effects", "out", "force", "workers", "plots",
];

/// A bad plan: where and what was expected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}:{line}: {message}", file.display())]
pub struct PlanError {
    /// The plan file.
    pub file: PathBuf,
    /// 1-based line (1 when the whole file is at fault).
    pub line: usize,
    /// What is wrong and what was expected.
    pub message: String,
}

/// A dataset of the plan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DatasetRef {
    /// Its directory name (unique within a plan), used in item keys.
    pub name: String,
    /// Its directory.
    pub dir: PathBuf,
}

/// One option of an analysis, as written in the plan.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalysisOption {
    /// The option's name (the command-line flag without `--`).
    pub key: String,
    /// Its values: one for a scalar, each element of an array, none for `true`.
    pub values: Vec<String>,
    /// Whether it is a flag (a boolean); `false` flags are dropped.
    pub flag: bool,
    /// Its line in the plan.
    pub line: usize,
}

/// An analysis of the plan with its options (sorted by name).
#[derive(Clone, Debug, PartialEq)]
pub struct AnalysisSpec {
    /// The analysis.
    pub analysis: Analysis,
    /// Its options.
    pub options: Vec<AnalysisOption>,
    /// The line of its table.
    pub line: usize,
}

/// A parsed, validated plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The plan file.
    pub file: PathBuf,
    /// Datasets, in plan order (a glob's matches sorted).
    pub datasets: Vec<DatasetRef>,
    /// Models of the library.
    pub models: Vec<String>,
    /// Effect sets of `fit` (canonical names).
    pub effect_sets: Vec<Vec<String>>,
    /// Worker processes per item, if the plan says.
    pub workers: Option<usize>,
    /// Analyses in [`Analysis::ALL`] order.
    pub analyses: Vec<AnalysisSpec>,
}

/// One unit of work: an analysis on a dataset (with a model and effect set when
/// the analysis takes them).
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// Unique key, e.g. `bump40/fit/bump-2dof+seat-nonlinearity`.
    pub key: String,
    /// The analysis.
    pub analysis: Analysis,
    /// Index into [`Plan::datasets`].
    pub dataset: usize,
    /// The model, for analyses that take one.
    pub model: Option<String>,
    /// The effects added to the model (`fit`).
    pub effects: Vec<String>,
}

impl Item {
    /// The report's file name: the key with `/` as `.`, plus `.json`.
    pub fn report_file(&self) -> String {
        format!("{}.json", self.key.replace('/', "."))
    }

    /// The item's identity: a hash of what decides its report — the analysis,
    /// its options, model and effects, and the dataset's content hash.
    pub fn identity(&self, spec: &AnalysisSpec, dataset_hash: &str) -> String {
        let mut s = format!(
            "biodyn-campaign-item/1\nanalysis={}\ndataset={dataset_hash}\nmodel={}\neffects={}\n",
            self.analysis.name(),
            self.model.as_deref().unwrap_or(""),
            self.effects.join(",")
        );
        for o in &spec.options {
            s.push_str(&format!("option {} {} {:?}\n", o.key, o.flag, o.values));
        }
        super::hash::bytes(s.as_bytes())
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlan {
    datasets: Spanned<Vec<Spanned<String>>>,
    #[serde(default)]
    models: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(default)]
    effects: Option<Vec<Spanned<Vec<Spanned<String>>>>>,
    #[serde(default)]
    workers: Option<Spanned<i64>>,
    analysis: Spanned<BTreeMap<String, Spanned<RawOptions>>>,
}

/// An analysis table: option name → value, with spans.
type RawOptions = BTreeMap<String, Spanned<toml::Value>>;

struct Lines<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Lines<'_> {
    fn line(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    fn err<T>(&self, offset: usize, message: impl Into<String>) -> Result<T, PlanError> {
        Err(PlanError {
            file: self.file.to_path_buf(),
            line: self.line(offset),
            message: message.into(),
        })
    }
}

impl Plan {
    /// Reads and validates the plan at `file`.
    pub fn load(file: &Path) -> Result<Plan, PlanError> {
        let text = std::fs::read_to_string(file).map_err(|e| PlanError {
            file: file.to_path_buf(),
            line: 1,
            message: format!("cannot read the plan: {e}"),
        })?;
        Plan::parse(file, &text)
    }

    /// Parses and validates `text`, the content of the plan at `file`
    /// (dataset paths are relative to its directory).
    pub fn parse(file: &Path, text: &str) -> Result<Plan, PlanError> {
        let at = Lines { file, text };
        let raw: RawPlan = toml::from_str(text).map_err(|e| PlanError {
            file: file.to_path_buf(),
            line: at.line(e.span().map_or(0, |s| s.start)),
            message: format!(
                "{} (expected a campaign plan: datasets, models, effects, workers, [analysis.<name>])",
                e.message().trim_end()
            ),
        })?;
        let base = file.parent().unwrap_or(Path::new("."));
        let datasets = resolve_datasets(&at, base, &raw.datasets)?;
        let analyses = parse_analyses(&at, &raw.analysis)?;
        let models = parse_models(&at, raw.models.as_ref(), &analyses)?;
        let effect_sets = parse_effect_sets(&at, raw.effects.as_deref())?;
        let workers = parse_workers(&at, raw.workers.as_ref())?;
        Ok(Plan {
            file: file.to_path_buf(),
            datasets,
            models,
            effect_sets,
            workers,
            analyses,
        })
    }

    /// The items, in a fixed order: per dataset, per analysis, per model, per
    /// effect set.
    pub fn items(&self) -> Vec<Item> {
        let mut items = Vec::new();
        for (d, ds) in self.datasets.iter().enumerate() {
            for spec in &self.analyses {
                let analysis = spec.analysis;
                let models: Vec<Option<&String>> = if analysis.uses_model() {
                    self.models.iter().map(Some).collect()
                } else {
                    vec![None]
                };
                let sets: &[Vec<String>] = if analysis.uses_effects() {
                    &self.effect_sets
                } else {
                    &[Vec::new()]
                };
                for model in models {
                    for effects in sets {
                        let mut key = format!("{}/{}", ds.name, analysis.name());
                        if let Some(m) = model {
                            key.push('/');
                            key.push_str(m);
                            for e in effects {
                                key.push('+');
                                key.push_str(e);
                            }
                        }
                        items.push(Item {
                            key,
                            analysis,
                            dataset: d,
                            model: model.cloned(),
                            effects: effects.clone(),
                        });
                    }
                }
            }
        }
        items
    }

    /// The spec of `analysis` (present for every analysis of an item).
    pub fn spec(&self, analysis: Analysis) -> Option<&AnalysisSpec> {
        self.analyses.iter().find(|j| j.analysis == analysis)
    }
}

/// Shard `index` of `count` (1-based, as Slurm's array task ids): the
/// items whose position modulo `count` is `index - 1`.
pub fn shard(items: &[Item], index: usize, count: usize) -> Vec<Item> {
    items
        .iter()
        .enumerate()
        .filter(|(i, _)| count > 0 && i % count == index.wrapping_sub(1))
        .map(|(_, it)| it.clone())
        .collect()
}

/// The plan's `[analysis.<name>]` tables, in analysis order.
fn parse_analyses(
    at: &Lines<'_>,
    tables: &Spanned<BTreeMap<String, Spanned<RawOptions>>>,
) -> Result<Vec<AnalysisSpec>, PlanError> {
    let mut analyses = Vec::new();
    for (name, table) in tables.get_ref() {
        let line_at = table.span().start;
        let Some(analysis) = Analysis::parse(name) else {
            let known: Vec<&str> = Analysis::ALL.iter().map(|j| j.name()).collect();
            return at.err(
                line_at,
                format!(
                    "unknown analysis `{name}`: expected one of {}",
                    known.join(", ")
                ),
            );
        };
        let mut options = Vec::new();
        for (key, value) in table.get_ref() {
            let line = at.line(value.span().start);
            if RESERVED_OPTIONS.contains(&key.as_str()) {
                return at.err(
                    value.span().start,
                    format!(
                        "option `{key}` of analysis `{name}` is set by the campaign per item; \
                         use the plan's datasets, models, effects and workers"
                    ),
                );
            }
            let parsed = option_values(value.get_ref()).ok_or_else(|| PlanError {
                file: at.file.to_path_buf(),
                line,
                message: format!(
                    "option `{key}` of analysis `{name}`: expected a string, number, boolean, an array of them or a table of strings"
                ),
            })?;
            let Some((values, flag)) = parsed else {
                continue;
            };
            options.push(AnalysisOption {
                key: key.replace('_', "-"),
                values,
                flag,
                line,
            });
        }
        analyses.push(AnalysisSpec {
            analysis,
            options,
            line: at.line(line_at),
        });
    }
    if analyses.is_empty() {
        return at.err(
            tables.span().start,
            "no analyses: expected at least one [analysis.fit], [analysis.diagnose] or [analysis.armax]",
        );
    }
    analyses.sort_by_key(|j| j.analysis);
    Ok(analyses)
}

/// The plan's `models`: library names, each once; needed by an analysis
/// that fits a model.
fn parse_models(
    at: &Lines<'_>,
    raw: Option<&Spanned<Vec<Spanned<String>>>>,
    analyses: &[AnalysisSpec],
) -> Result<Vec<String>, PlanError> {
    let models = match raw {
        None => Vec::new(),
        Some(list) => {
            let mut out = Vec::new();
            for m in list.get_ref() {
                if !library::NAMES.contains(&m.get_ref().as_str()) {
                    return at.err(
                        m.span().start,
                        format!(
                            "unknown model `{}`: expected one of {}",
                            m.get_ref(),
                            library::NAMES.join(", ")
                        ),
                    );
                }
                if out.contains(m.get_ref()) {
                    return at.err(
                        m.span().start,
                        format!("model `{}` listed twice", m.get_ref()),
                    );
                }
                out.push(m.get_ref().clone());
            }
            out
        }
    };
    if models.is_empty() {
        if let Some(j) = analyses.iter().find(|j| j.analysis.uses_model()) {
            let offset = raw.map_or(0, |m| m.span().start);
            return at.err(
                offset,
                format!(
                    "analysis `{}` needs models: expected `models = [\"bump-2dof\", ...]`",
                    j.analysis.name()
                ),
            );
        }
    }
    Ok(models)
}

/// The plan's `effects`: sets of effect names, each set once; none: the
/// one empty set (the base model).
fn parse_effect_sets(
    at: &Lines<'_>,
    sets: Option<&[Spanned<Vec<Spanned<String>>>]>,
) -> Result<Vec<Vec<String>>, PlanError> {
    let mut effect_sets = Vec::new();
    for set in sets.into_iter().flatten() {
        let mut names = Vec::new();
        for e in set.get_ref() {
            if let Err(err) = e.get_ref().parse::<Effect>() {
                return at.err(e.span().start, err.to_string());
            }
            names.push(e.get_ref().clone());
        }
        if effect_sets.contains(&names) {
            return at.err(
                set.span().start,
                format!("effect set {names:?} listed twice"),
            );
        }
        effect_sets.push(names);
    }
    if effect_sets.is_empty() {
        effect_sets.push(Vec::new());
    }
    Ok(effect_sets)
}

/// The plan's `workers`, at least 1 when given.
fn parse_workers(
    at: &Lines<'_>,
    workers: Option<&Spanned<i64>>,
) -> Result<Option<usize>, PlanError> {
    match workers {
        None => Ok(None),
        Some(w) if *w.get_ref() >= 1 => Ok(Some(*w.get_ref() as usize)),
        Some(w) => at.err(
            w.span().start,
            "workers: expected a whole number, at least 1",
        ),
    }
}

/// The command-line values of an option: `None` for an unusable type,
/// `Some(None)` for a `false` flag (dropped), else (values, is a flag).
fn option_values(v: &toml::Value) -> Option<Option<(Vec<String>, bool)>> {
    use toml::Value;
    let scalar = |v: &Value| match v {
        Value::String(s) => Some(s.clone()),
        Value::Integer(i) => Some(i.to_string()),
        Value::Float(f) => Some(f.to_string()),
        _ => None,
    };
    match v {
        Value::Boolean(true) => Some(Some((Vec::new(), true))),
        Value::Boolean(false) => Some(None),
        Value::Array(a) => a
            .iter()
            .map(scalar)
            .collect::<Option<Vec<_>>>()
            .map(|v| Some((v, false))),
        // A table of strings, `sites = { lower_torso = "pelvis" }`: one
        // `KEY=VALUE,…` value.
        Value::Table(t) => t
            .iter()
            .map(|(k, v)| v.as_str().map(|v| format!("{k}={v}")))
            .collect::<Option<Vec<_>>>()
            .map(|pairs| Some((vec![pairs.join(",")], false))),
        other => scalar(other).map(|s| Some((vec![s], false))),
    }
}

fn is_glob(s: &str) -> bool {
    s.contains(['*', '?', '['])
}

fn resolve_datasets(
    at: &Lines<'_>,
    base: &Path,
    list: &Spanned<Vec<Spanned<String>>>,
) -> Result<Vec<DatasetRef>, PlanError> {
    let mut out: Vec<DatasetRef> = Vec::new();
    if list.get_ref().is_empty() {
        return at.err(
            list.span().start,
            "datasets: expected at least one directory or glob",
        );
    }
    for entry in list.get_ref() {
        let pattern = entry.get_ref();
        let offset = entry.span().start;
        let joined = base.join(pattern);
        let dirs: Vec<PathBuf> = if is_glob(pattern) {
            let text = joined.to_string_lossy().into_owned();
            let paths = glob::glob(&text)
                .or_else(|e| at.err(offset, format!("dataset glob `{pattern}`: {e}")))?;
            let mut dirs: Vec<PathBuf> = paths
                .filter_map(Result::ok)
                .filter(|p| p.is_dir())
                .collect();
            dirs.sort();
            if dirs.is_empty() {
                return at.err(
                    offset,
                    format!("dataset glob `{pattern}` matches no directory"),
                );
            }
            dirs
        } else {
            vec![joined]
        };
        for dir in dirs {
            if !dir.join("manifest.json").is_file() {
                return at.err(
                    offset,
                    format!(
                        "dataset {}: expected a wbv-dataset/1 directory (with manifest.json)",
                        dir.display()
                    ),
                );
            }
            let name = dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if name.is_empty() || name.contains(['/', '+']) || name.starts_with('.') {
                return at.err(offset, format!("dataset {}: expected a directory name without `+` that does not start with `.`", dir.display()));
            }
            if let Some(prev) = out.iter().find(|d| d.name == name) {
                return at.err(
                    offset,
                    format!(
                        "two datasets named `{name}` ({} and {}): expected unique directory names",
                        prev.dir.display(),
                        dir.display()
                    ),
                );
            }
            out.push(DatasetRef { name, dir });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_table_of_strings_is_one_key_value_list() {
        let v: toml::Value = toml::from_str::<toml::Table>("sites = { lower_torso = \"pelvis\" }")
            .unwrap()["sites"]
            .clone();
        assert_eq!(
            super::option_values(&v),
            Some(Some((vec!["lower_torso=pelvis".to_string()], false)))
        );
        let bad: toml::Value =
            toml::from_str::<toml::Table>("sites = { a = 1 }").unwrap()["sites"].clone();
        assert_eq!(super::option_values(&bad), None);
    }

    use super::*;

    fn plan(text: &str) -> Result<Plan, PlanError> {
        let dir = tempfile::tempdir().unwrap();
        for name in ["pop-a", "pop-b"] {
            std::fs::create_dir(dir.path().join(name)).unwrap();
            std::fs::write(dir.path().join(name).join("manifest.json"), "{}").unwrap();
        }
        let file = dir.path().join("plan.toml");
        Plan::parse(&file, text).map_err(|mut e| {
            e.file = PathBuf::from("plan.toml");
            e
        })
    }

    #[test]
    fn items_expand_datasets_models_and_effect_sets_per_analysis() {
        let p = plan(
            "datasets = [\"pop-*\"]\nmodels = [\"bump-2dof\", \"suggs-3dof\"]\n\
             effects = [[], [\"seat-nonlinearity\"]]\n[analysis.armax]\n[analysis.fit]\nlevels = 2\n",
        )
        .unwrap();
        let keys: Vec<String> = p.items().into_iter().map(|i| i.key).collect();
        assert_eq!(
            keys,
            [
                "pop-a/fit/bump-2dof",
                "pop-a/fit/bump-2dof+seat-nonlinearity",
                "pop-a/fit/suggs-3dof",
                "pop-a/fit/suggs-3dof+seat-nonlinearity",
                "pop-a/armax",
                "pop-b/fit/bump-2dof",
                "pop-b/fit/bump-2dof+seat-nonlinearity",
                "pop-b/fit/suggs-3dof",
                "pop-b/fit/suggs-3dof+seat-nonlinearity",
                "pop-b/armax",
            ]
        );
    }

    #[test]
    fn shards_partition_the_items() {
        let p = plan("datasets = [\"pop-*\"]\nmodels = [\"bump-2dof\", \"suggs-3dof\"]\n[analysis.fit]\n[analysis.armax]\n")
            .unwrap();
        let items = p.items();
        let mut seen: Vec<String> = (1..=4)
            .flat_map(|i| shard(&items, i, 4))
            .map(|i| i.key)
            .collect();
        seen.sort();
        let mut all: Vec<String> = items.into_iter().map(|i| i.key).collect();
        all.sort();
        assert_eq!(seen, all);
    }

    #[test]
    fn identity_changes_with_options_and_dataset_only() {
        let a =
            plan("datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\"]\n[analysis.fit]\nlevels = 2\n")
                .unwrap();
        let b =
            plan("datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\"]\n[analysis.fit]\nlevels = 3\n")
                .unwrap();
        let id = |p: &Plan, h: &str| p.items()[0].identity(p.spec(Analysis::Fit).unwrap(), h);
        assert_eq!(id(&a, "h1"), id(&a, "h1"));
        assert_ne!(id(&a, "h1"), id(&b, "h1"));
        assert_ne!(id(&a, "h1"), id(&a, "h2"));
    }

    #[test]
    fn plan_errors_name_the_line() {
        let e =
            plan("datasets = [\"pop-a\"]\n\nmodels = [\"nope\"]\n[analysis.fit]\n").unwrap_err();
        assert_eq!(e.line, 3);
        assert!(
            e.to_string()
                .starts_with("plan.toml:3: unknown model `nope`"),
            "{e}"
        );
        let e = plan(
            "datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\"]\n[analysis.fit]\nlevels = {a = 1}\n",
        )
        .unwrap_err();
        assert_eq!(e.line, 4);
        let e = plan("datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\"]\n[analysis.fitt]\n")
            .unwrap_err();
        assert_eq!(e.line, 3);
        assert!(
            e.message
                .contains("expected one of fit, diagnose, armax, assess"),
            "{e}"
        );
    }
}
