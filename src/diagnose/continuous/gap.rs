//! The held-out gap of a model on the test runs: per channel the residual
//! energy `E` against the floor `F`, `Q = E / F` against its null, and the
//! share of the base model's above-null gap a candidate closes.

use super::design::ContinuousDesign;
use super::null::ChannelNull;
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::report::ChannelGap;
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
    for (si, (sub, v)) in d.subjects.iter().zip(values).enumerate() {
        for (ri, &t) in sub.targets(true).iter().enumerate() {
            let pred = cx.predict(spec, t, free, v)?;
            for c in 0..k {
                let m = &runs.measured[si][ri][c];
                let p = &pred[c][runs.skip..];
                e[c] += m.iter().zip(p).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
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
        .enumerate()
        .map(|(c, name)| {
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
                },
            )
        })
        .collect())
}

/// Share of the base's above-null energy (`E − mean(Q*) F`, pooled over
/// channels) that `with` removes, clamped to [0, 1].
pub(super) fn closed(
    base: &BTreeMap<String, ChannelGap>,
    with: &BTreeMap<String, ChannelGap>,
    null: &[ChannelNull],
) -> f64 {
    let (mut above, mut gained) = (0.0, 0.0);
    for ((name, b), n) in base.iter().zip(null) {
        let expected = n.mean * b.floor_energy;
        let a = (b.energy - expected).max(0.0);
        above += a;
        if let Some(w) = with.get(name) {
            gained += (b.energy - w.energy.max(expected)).clamp(0.0, a);
        }
    }
    if above > 0.0 {
        (gained / above).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_share_counts_only_the_gap_above_the_null() {
        let gap = |energy: f64| ChannelGap {
            pcc: 1.0,
            rmsd: 0.0,
            noise_floor_rmsd: 0.0,
            above_floor_fraction: 0.0,
            q: 0.0,
            q_critical: 0.0,
            significant: false,
            energy,
            floor_energy: 1.0,
        };
        let null = [ChannelNull {
            critical: 3.0,
            mean: 2.0,
        }];
        let base: BTreeMap<String, ChannelGap> = [("head".to_string(), gap(10.0))].into();
        let half: BTreeMap<String, ChannelGap> = [("head".to_string(), gap(6.0))].into();
        let all: BTreeMap<String, ChannelGap> = [("head".to_string(), gap(1.0))].into();
        assert!((closed(&base, &half, &null) - 0.5).abs() < 1e-12);
        assert_eq!(closed(&base, &all, &null), 1.0);
        assert_eq!(closed(&base, &base, &null), 0.0);
    }
}
