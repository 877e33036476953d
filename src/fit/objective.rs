//! What a fit maximises: the bump study's correlation between simulated and
//! measured accelerations (seed 000), weighted over channels, or one minus
//! the normalised RMSD of seed 002 eq. 1.

use super::FitError;
use crate::metrics::{MetricsError, Scores, SimSums, TargetSums};
use crate::model::Model;
use crate::sim::batch::{score_batch, sums, LANES};
use crate::sim::{simulate_with, Discrete};
use crate::targets::TargetView;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The score to maximise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Criterion {
    /// Weighted mean Pearson correlation (the bump study's criterion).
    Pcc,
    /// Weighted mean of 1 − normalised RMSD.
    Rmsd,
}

impl Criterion {
    /// Every criterion with its name, as the command line spells it.
    pub const ALL: [(Criterion, &'static str); 2] = [
        (Criterion::Pcc, Criterion::Pcc.name()),
        (Criterion::Rmsd, Criterion::Rmsd.name()),
    ];

    /// The name (`pcc`, `rmsd`), as the JSON and the command line spell it.
    pub const fn name(self) -> &'static str {
        match self {
            Criterion::Pcc => "pcc",
            Criterion::Rmsd => "rmsd",
        }
    }
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Criterion {
    type Err = String;

    /// `pcc` or `rmsd`.
    fn from_str(s: &str) -> Result<Self, String> {
        Criterion::ALL
            .iter()
            .find(|(_, name)| *name == s)
            .map(|(c, _)| *c)
            .ok_or_else(|| {
                let names: Vec<&str> = Criterion::ALL.iter().map(|(_, n)| *n).collect();
                format!("unknown criterion `{s}`: expected {}", names.join(" or "))
            })
    }
}

/// The objective: a criterion and per-channel weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    /// Criterion.
    pub criterion: Criterion,
    /// (channel, weight); channels the model or the targets lack are an error.
    pub weights: Vec<(String, f64)>,
}

impl Objective {
    /// PCC with equal weights on `channels`.
    pub fn pcc(channels: &[&str]) -> Self {
        Objective {
            criterion: Criterion::Pcc,
            weights: channels.iter().map(|c| (c.to_string(), 1.0)).collect(),
        }
    }

    /// The scored channels, in order.
    pub fn channels(&self) -> Vec<String> {
        self.weights.iter().map(|(c, _)| c.clone()).collect()
    }
}

/// The scores of one parameter point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointScore {
    /// The objective (larger is better).
    pub objective: f64,
    /// PCC per scored channel.
    pub pcc: Vec<f64>,
    /// Normalised RMSD per scored channel.
    pub rmsd: Vec<f64>,
}

/// Scores parameter points of one model against one target.
pub struct Scorer<'a> {
    model: &'a Model,
    base: Vec<f64>,
    free: Vec<usize>,
    rows: Vec<usize>,
    weights: Vec<f64>,
    criterion: Criterion,
    input: &'a [f64],
    targets: Vec<&'a [f64]>,
    /// Sums of each scored target channel.
    target_sums: Vec<TargetSums>,
    fs: f64,
}

impl<'a> Scorer<'a> {
    /// Prepares scoring of `model` against target `target` with the
    /// parameters named in `free` varying.
    pub fn new(
        model: &'a Model,
        view: &TargetView<'a>,
        target: usize,
        free: &[String],
        objective: &Objective,
    ) -> Result<Self, FitError> {
        let free = free
            .iter()
            .map(|n| model.param_index(n))
            .collect::<Result<Vec<_>, _>>()?;
        let mut rows = Vec::new();
        let mut targets = Vec::new();
        let mut weights = Vec::new();
        for (ch, w) in &objective.weights {
            let c = view.require_channel(ch)?;
            rows.push(model.site_index(ch)?);
            targets.push(view.output(target, c)?);
            weights.push(*w);
        }
        if rows.is_empty() || weights.iter().sum::<f64>() <= 0.0 {
            return Err(FitError::Plan("the objective scores no channel".into()));
        }
        let target_sums = targets.iter().map(|m| TargetSums::of(m)).collect();
        Ok(Scorer {
            model,
            base: model.values(),
            free,
            rows,
            weights,
            criterion: objective.criterion,
            input: view.input(target)?,
            targets,
            target_sums,
            fs: view.index.fs_hz,
        })
    }

    /// The full parameter vector for a point of the free parameters.
    pub fn values_for(&self, point: &[f64]) -> Result<Vec<f64>, FitError> {
        let mut v = self.base.clone();
        self.fill_values(point, &mut v)?;
        Ok(v)
    }

    /// Writes `point` into the free entries of `values`, a copy of the
    /// model's values (the grid reuses one vector per block of points).
    fn fill_values(&self, point: &[f64], values: &mut [f64]) -> Result<(), FitError> {
        if point.len() != self.free.len() {
            return Err(FitError::Plan(format!(
                "a point has {} values for {} free parameters",
                point.len(),
                self.free.len()
            )));
        }
        for (&i, &x) in self.free.iter().zip(point) {
            values[i] = x;
        }
        Ok(())
    }

    /// Scores from the sums. A simulation that does not move (a constant
    /// history) has no correlation: it scores PCC 0 rather than failing the
    /// whole block.
    fn finish(&self, sums: &[SimSums]) -> Result<PointScore, FitError> {
        let mut pcc = Vec::with_capacity(sums.len());
        let mut rmsd = Vec::with_capacity(sums.len());
        for (s, t) in sums.iter().zip(&self.target_sums) {
            let sc = match Scores::from_sums(t, s) {
                Err(MetricsError::ZeroVariance("simulated")) => Scores {
                    pcc: 0.0,
                    rmsd: crate::metrics::rmsd_from_sums(t, s)?,
                },
                other => other?,
            };
            pcc.push(sc.pcc);
            rmsd.push(sc.rmsd);
        }
        let per: &[f64] = match self.criterion {
            Criterion::Pcc => &pcc,
            Criterion::Rmsd => &rmsd,
        };
        let wsum: f64 = self.weights.iter().sum();
        let mean = per
            .iter()
            .zip(&self.weights)
            .map(|(v, w)| v * w)
            .sum::<f64>()
            / wsum;
        let objective = match self.criterion {
            Criterion::Pcc => mean,
            Criterion::Rmsd => 1.0 - mean,
        };
        Ok(PointScore {
            objective,
            pcc,
            rmsd,
        })
    }

    /// The objective of every point of `points`, `dims()` values each
    /// after another (a grid block as it travels): linear models go
    /// through the lane kernel in blocks of [`LANES`], the others one by one
    /// through [`simulate_with`], both in parallel. Each depends only on its
    /// point. A point with a channel's PCC or RMSD not finite gets a NaN
    /// objective, which the grid's check refuses.
    pub fn objectives(&self, points: &[f64]) -> Result<Vec<f64>, FitError> {
        let d = self.dims();
        if d == 0 || points.len() % d != 0 {
            return Err(FitError::Plan(format!(
                "{} grid values do not make points of {d} free parameters",
                points.len()
            )));
        }
        let blocks: Vec<Result<Vec<f64>, FitError>> = points
            .par_chunks(LANES * d)
            .map(|chunk| {
                self.score_chunk(chunk.chunks(d), |sums| {
                    let s = self.finish(sums)?;
                    let finite = s.pcc.iter().chain(&s.rmsd).all(|v| v.is_finite());
                    Ok(if finite { s.objective } else { f64::NAN })
                })
            })
            .collect();
        let mut out = Vec::with_capacity(points.len() / d);
        for b in blocks {
            out.extend(b?);
        }
        Ok(out)
    }

    /// Scores one point.
    pub fn score(&self, point: &[f64]) -> Result<PointScore, FitError> {
        let mut one = self.score_chunk(std::iter::once(point), |sums| self.finish(sums))?;
        Ok(one.remove(0))
    }

    /// Scores up to [`LANES`] points with `each` from their sums: the lane
    /// kernel for linear models, [`simulate_with`] for the others. Kept out
    /// of line so that profiles name the evaluation it is (inlined, it
    /// showed as rayon's closure).
    #[inline(never)]
    fn score_chunk<'p, T>(
        &self,
        points: impl Iterator<Item = &'p [f64]>,
        each: impl Fn(&[SimSums]) -> Result<T, FitError>,
    ) -> Result<Vec<T>, FitError> {
        if self.model.is_linear() {
            let mut values = self.base.clone();
            let systems = points
                .map(|p| {
                    self.fill_values(p, &mut values)?;
                    Ok(Discrete::new(self.model, &values, 1.0 / self.fs)?)
                })
                .collect::<Result<Vec<_>, FitError>>()?;
            score_batch(&systems, self.input, &self.rows, &self.targets)
                .iter()
                .map(|s| each(s))
                .collect()
        } else {
            points
                .map(|p| {
                    let v = self.values_for(p)?;
                    let out = simulate_with(self.model, &v, self.fs, self.input)?.accel;
                    let sums: Vec<SimSums> = self
                        .rows
                        .iter()
                        .zip(&self.targets)
                        .map(|(&r, m)| sums(&out[r], m))
                        .collect();
                    each(&sums)
                })
                .collect()
        }
    }

    /// Number of free parameters.
    pub fn dims(&self) -> usize {
        self.free.len()
    }
}
