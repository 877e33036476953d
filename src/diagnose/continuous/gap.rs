//! The held-out gap of a model on the test runs: per channel the residual
//! energy `E` against the floor `F`, `Q = E / F` against its null, and the
//! share of the gap to a correct model's level (the null's mean `Q*`
//! times the floor) a candidate closes.

use super::design::ContinuousDesign;
use super::null::ChannelNull;
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::report::ChannelGap;
use crate::diagnose::shrink::{self, Levels, Shrink};
use crate::fit::ModelSpec;
use crate::metrics;
use std::collections::BTreeMap;

/// Per run and scored channel (after the warm-up): the measured series.
type Series = Vec<Vec<f64>>;

/// What every model's held-out gap is measured against.
pub(super) struct TestRuns {
    /// Measured test runs `[subject][run][k][sample]` after the warm-up.
    pub measured: Vec<Vec<Series>>,
    /// Floor `[subject][run][k]` of each test run.
    pub floor: Vec<Vec<Vec<f64>>>,
    /// The null per scored channel.
    pub null: Vec<ChannelNull>,
    /// Samples of the warm-up left out.
    pub skip: usize,
}

impl TestRuns {
    /// The test runs of `d` with their `floor` and `null`, the first
    /// `skip` samples left out.
    pub(super) fn new(
        cx: &Context,
        d: &ContinuousDesign,
        floor: Vec<Vec<Vec<f64>>>,
        null: Vec<ChannelNull>,
        skip: usize,
    ) -> Result<Self, DiagnoseError> {
        let measured = d
            .subjects
            .iter()
            .map(|sub| {
                sub.targets(true)
                    .iter()
                    .map(|&t| {
                        Ok(cx
                            .measured(t)?
                            .into_iter()
                            .map(|m| m[skip..].to_vec())
                            .collect())
                    })
                    .collect::<Result<Vec<Series>, DiagnoseError>>()
            })
            .collect::<Result<_, _>>()?;
        Ok(TestRuns {
            measured,
            floor,
            null,
            skip,
        })
    }
}

/// Held-out gap per scored channel of `spec` with `free` at `values[subject]`.
pub(super) fn gap(
    cx: &Context,
    d: &ContinuousDesign,
    runs: &TestRuns,
    spec: &ModelSpec,
    free: &[String],
    values: &[Vec<f64>],
) -> Result<BTreeMap<String, ChannelGap>, DiagnoseError> {
    let k = cx.scored.len();
    let (mut e, mut f, mut m2) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
    let mut pcc = vec![Vec::new(); k];
    let mut subject_energy = vec![vec![0.0; d.subjects.len()]; k];
    for (si, (sub, v)) in d.subjects.iter().zip(values).enumerate() {
        for (ri, &t) in sub.targets(true).iter().enumerate() {
            let pred = cx.predict(spec, t, free, v)?;
            for c in 0..k {
                let m = &runs.measured[si][ri][c];
                let p = &pred[c][runs.skip..];
                let run = m.iter().zip(p).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
                e[c] += run;
                subject_energy[c][si] += run;
                m2[c] += m.iter().map(|a| a * a).sum::<f64>();
                f[c] += runs.floor[si][ri][c];
                // A flat record has no PCC: NaN (null in the JSON).
                pcc[c].push(metrics::pcc(m, p).unwrap_or(f64::NAN));
            }
        }
    }
    Ok(cx
        .sites
        .iter()
        .zip(subject_energy)
        .enumerate()
        .map(|(c, (name, subject_energy))| {
            let q = e[c] / f[c];
            let null = &runs.null[c];
            (
                name.clone(),
                ChannelGap {
                    pcc: metrics::mean_sd(&pcc[c]).0,
                    rmsd: (e[c] / m2[c]).sqrt(),
                    noise_floor_rmsd: (f[c] / m2[c]).sqrt(),
                    above_floor_fraction: (1.0 - f[c] / e[c]).max(0.0),
                    q,
                    q_critical: null.critical,
                    significant: q > null.critical,
                    energy: e[c],
                    floor_energy: f[c],
                    subject_energy,
                },
            )
        })
        .collect())
}

/// What a correct model is expected to leave on the test runs,
/// `[k][subject]` (k: position among the scored channels): the null's mean
/// `Q*` times the subject's floor.
pub(super) fn correct_levels(runs: &TestRuns) -> Vec<Vec<f64>> {
    runs.null
        .iter()
        .enumerate()
        .map(|(k, n)| {
            runs.floor
                .iter()
                .map(|subject| n.mean * subject.iter().map(|run| run[k]).sum::<f64>())
                .collect()
        })
        .collect()
}

/// The share of the gap between `base` and the `correct` levels (from
/// [`correct_levels`]) that `with` closes, pooled over the channels
/// `sites` (in the order of `correct`), with its interval
/// ([`crate::diagnose::shrink`]).
pub(super) fn closed(
    sites: &[String],
    base: &BTreeMap<String, ChannelGap>,
    with: &BTreeMap<String, ChannelGap>,
    correct: &[Vec<f64>],
) -> Shrink {
    let levels: Vec<Levels> = sites
        .iter()
        .zip(correct)
        .filter_map(|(name, c)| {
            Some(Levels {
                base: &base.get(name)?.subject_energy,
                with: &with.get(name)?.subject_energy,
                correct: c,
            })
        })
        .collect();
    shrink::shrink(&levels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_correct_level_is_the_null_mean_times_the_floor_and_channels_pair_by_name() {
        let runs = TestRuns {
            measured: Vec::new(),
            // Two subjects, two runs, channels (trunk, head).
            floor: vec![
                vec![vec![1.0, 0.5], vec![1.0, 0.5]],
                vec![vec![2.0, 1.0], vec![2.0, 1.0]],
            ],
            null: vec![
                ChannelNull {
                    critical: 5.0,
                    mean: 2.0,
                },
                ChannelNull {
                    critical: 5.0,
                    mean: 3.0,
                },
            ],
            skip: 0,
        };
        let correct = correct_levels(&runs);
        assert_eq!(correct, vec![vec![4.0, 8.0], vec![3.0, 6.0]]);
        let gap = |trunk: [f64; 2], head: [f64; 2]| -> BTreeMap<String, ChannelGap> {
            let one = |e: [f64; 2]| ChannelGap {
                pcc: 1.0,
                rmsd: 0.0,
                noise_floor_rmsd: 0.0,
                above_floor_fraction: 0.0,
                q: 0.0,
                q_critical: 0.0,
                significant: false,
                energy: e[0] + e[1],
                floor_energy: 1.0,
                subject_energy: e.to_vec(),
            };
            [
                ("trunk".to_string(), one(trunk)),
                ("head".to_string(), one(head)),
            ]
            .into()
        };
        let sites = ["trunk".to_string(), "head".to_string()];
        // The trunk's gap (8 + 8) fully closed, the head's (0.5 + 1) not at
        // all: 16 / 17.5. Paired in the map's alphabetical order (head
        // first), the head would meet the trunk's level, lie under it and
        // drop out, and the trunk's gap would be 19: 16 / 19.
        let base = gap([12.0, 16.0], [3.5, 7.0]);
        let with = gap([4.0, 8.0], [3.5, 7.0]);
        let s = closed(&sites, &base, &with, &correct);
        assert!((s.fraction - 16.0 / 17.5).abs() < 1e-12, "{}", s.fraction);
    }
}
