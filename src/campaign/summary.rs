//! The summary across a campaign's items: per dataset and fitted model the
//! population parameters and their mean ± SD across subjects, the
//! correlations and the head resonances; and, for several fits on one
//! dataset, a comparison of the models as seed 002 makes it (PCC and
//! normalised RMSD of each model per body site, population fits, ranked by
//! mean PCC).
//!
//! Only the items' reports go in (no times, hosts or paths), so a campaign
//! run on one host and one merged from Slurm shards give the same bytes.

use super::plan::{Analysis, Item, Plan};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Identifies the JSON layout.
pub const SCHEMA: &str = "biodyn-campaign-summary/1";

/// The fields of a fit report (`biodyn-fit-report/1`) the summary reads.
#[derive(Deserialize)]
struct FitReportView {
    parameters: BTreeMap<String, ParamRow>,
    channels: BTreeMap<String, ChannelRow>,
    population: PopulationView,
    subjects: BTreeMap<String, serde::de::IgnoredAny>,
    head_resonances_hz: Vec<ResonanceRow>,
}

#[derive(Deserialize)]
struct PopulationView {
    channels: BTreeMap<String, ScoreRow>,
}

/// A parameter: population fit, mean ± SD of the subject fits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamRow {
    /// Fitted to the population average.
    pub population: f64,
    /// Mean of the subject fits.
    pub mean: f64,
    /// Sample SD of the subject fits.
    pub sd: f64,
    /// Unit.
    pub unit: String,
}

/// Correlation on a channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelRow {
    /// Correlation percent of the population fit.
    pub population_correlation_percent: f64,
    /// Lowest and highest over the subject fits.
    pub correlation_percent_range: [f64; 2],
    /// Mean normalised RMSD of the subject fits.
    pub rmsd_mean: f64,
}

/// A head resonance, Hz.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResonanceRow {
    /// Of the population fit.
    pub population: f64,
    /// Mean of the subjects' nearest peaks.
    pub mean: f64,
    /// Their sample SD.
    pub sd: f64,
}

/// PCC and normalised RMSD of a population fit on a channel (seed 002's pair).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoreRow {
    /// Pearson correlation.
    pub pcc: f64,
    /// Normalised RMSD.
    pub rmsd: f64,
}

/// An item's outcome.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ItemRow {
    /// The item's key.
    pub item: String,
    /// `done`, `failed` or `pending`.
    pub status: &'static str,
    /// Its report, relative to the campaign directory (done items).
    pub report: Option<String>,
}

/// One fit of the campaign.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitRow {
    /// The item's key.
    pub item: String,
    /// Dataset name.
    pub dataset: String,
    /// Model name.
    pub model: String,
    /// Effects added.
    pub effects: Vec<String>,
    /// Subjects fitted.
    pub subjects: usize,
    /// Per free parameter.
    pub parameters: BTreeMap<String, ParamRow>,
    /// Per channel.
    pub channels: BTreeMap<String, ChannelRow>,
    /// Head resonances, ascending.
    pub head_resonances_hz: Vec<ResonanceRow>,
}

/// A model in a comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelScore {
    /// 1 = best mean PCC.
    pub rank: usize,
    /// The fit item's key.
    pub item: String,
    /// Model and effects, e.g. `bump-2dof+seat-nonlinearity`.
    pub model: String,
    /// Per channel, the population fit's PCC and RMSD.
    pub channels: BTreeMap<String, ScoreRow>,
    /// Mean PCC over the channels.
    pub mean_pcc: f64,
}

/// Several models fitted to one dataset, compared.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Dataset name.
    pub dataset: String,
    /// Best first.
    pub models: Vec<ModelScore>,
}

/// The whole summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// [`SCHEMA`].
    pub schema: &'static str,
    /// Every item, in plan order.
    pub items: Vec<ItemRow>,
    /// Every finished fit.
    pub fits: Vec<FitRow>,
    /// Per dataset with two or more finished fits.
    pub comparisons: Vec<Comparison>,
}

/// An item's outcome as the summary takes it.
pub enum Outcome {
    /// Its report: file name (relative to the campaign directory) and text.
    Done(String, String),
    /// It failed.
    Failed,
    /// Not run yet.
    Pending,
}

/// A fit report that the summary cannot read.
#[derive(Debug, thiserror::Error)]
#[error("report of {item}: expected a biodyn-fit-report/1: {source}")]
pub struct SummaryError {
    /// The item's key.
    pub item: String,
    /// The parse error.
    pub source: serde_json::Error,
}

impl Summary {
    /// Builds the summary of `plan`'s `items` with their outcomes.
    pub fn build(plan: &Plan, items: &[(Item, Outcome)]) -> Result<Summary, SummaryError> {
        let mut rows = Vec::new();
        let mut fits = Vec::new();
        let mut scores: BTreeMap<String, Vec<ModelScore>> = BTreeMap::new();
        for (item, outcome) in items {
            let (status, report) = match outcome {
                Outcome::Done(file, _) => ("done", Some(file.clone())),
                Outcome::Failed => ("failed", None),
                Outcome::Pending => ("pending", None),
            };
            rows.push(ItemRow {
                item: item.key.clone(),
                status,
                report,
            });
            let (Outcome::Done(_, text), Analysis::Fit) = (outcome, item.analysis) else {
                continue;
            };
            let r: FitReportView = serde_json::from_str(text).map_err(|source| SummaryError {
                item: item.key.clone(),
                source,
            })?;
            let dataset = plan.datasets[item.dataset].name.clone();
            let model = item.model.clone().unwrap_or_default();
            let label = std::iter::once(model.clone())
                .chain(item.effects.iter().cloned())
                .collect::<Vec<_>>()
                .join("+");
            let n = r.population.channels.len().max(1) as f64;
            scores.entry(dataset.clone()).or_default().push(ModelScore {
                rank: 0,
                item: item.key.clone(),
                model: label,
                mean_pcc: r.population.channels.values().map(|c| c.pcc).sum::<f64>() / n,
                channels: r.population.channels,
            });
            fits.push(FitRow {
                item: item.key.clone(),
                dataset,
                model,
                effects: item.effects.clone(),
                subjects: r.subjects.len(),
                parameters: r.parameters,
                channels: r.channels,
                head_resonances_hz: r.head_resonances_hz,
            });
        }
        let comparisons = scores
            .into_iter()
            .filter(|(_, m)| m.len() >= 2)
            .map(|(dataset, mut models)| {
                models.sort_by(|a, b| b.mean_pcc.total_cmp(&a.mean_pcc).then(a.item.cmp(&b.item)));
                for (i, m) in models.iter_mut().enumerate() {
                    m.rank = i + 1;
                }
                Comparison { dataset, models }
            })
            .collect();
        Ok(Summary {
            schema: SCHEMA,
            items: rows,
            fits,
            comparisons,
        })
    }

    /// The summary as a table for people.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let count = |st: &str| self.items.iter().filter(|i| i.status == st).count();
        let _ = writeln!(
            s,
            "campaign: {} items: {} done, {} failed, {} pending",
            self.items.len(),
            count("done"),
            count("failed"),
            count("pending")
        );
        for i in self.items.iter().filter(|i| i.status != "done") {
            let _ = writeln!(s, "  {:<8} {}", i.status, i.item);
        }
        for f in &self.fits {
            let _ = writeln!(s, "\n{} ({} subjects)", f.item, f.subjects);
            let _ = writeln!(
                s,
                "  {:<14} {:>12} {:>12} {:>10}  unit",
                "parameter", "population", "mean", "sd"
            );
            for (name, p) in &f.parameters {
                let _ = writeln!(
                    s,
                    "  {:<14} {:>12.4} {:>12.4} {:>10.4}  {}",
                    name, p.population, p.mean, p.sd, p.unit
                );
            }
            for (ch, c) in &f.channels {
                let _ = writeln!(
                    s,
                    "  correlation {:<8} {:>6.2} % population, {:.2}–{:.2} % subjects, RMSD mean {:.3}",
                    ch,
                    c.population_correlation_percent,
                    c.correlation_percent_range[0],
                    c.correlation_percent_range[1],
                    c.rmsd_mean
                );
            }
            for r in &f.head_resonances_hz {
                let _ = writeln!(
                    s,
                    "  head resonance {:>6.2} Hz population, {:.2} ± {:.2} Hz subjects",
                    r.population, r.mean, r.sd
                );
            }
        }
        for c in &self.comparisons {
            let _ = writeln!(
                s,
                "\nmodels on {} (population fits, seed 002's PCC and RMSD)",
                c.dataset
            );
            for m in &c.models {
                let per: String = m
                    .channels
                    .iter()
                    .map(|(ch, v)| format!("  {ch} {:.3}/{:.3}", v.pcc, v.rmsd))
                    .collect();
                let _ = writeln!(
                    s,
                    "  {:>2}. {:<36} mean PCC {:.4}{per}",
                    m.rank, m.model, m.mean_pcc
                );
            }
        }
        s
    }
}
