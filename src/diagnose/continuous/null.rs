//! The gap test's null on continuous records, calibrated as the transient
//! path's (`crate::diagnose::transient::Design::set_null`) but with a
//! derived shortcut: a correct model's test-run residual is the incoherent
//! part (its expected energy is the floor `F`) plus the part that the
//! run-to-run parameter scatter (posture, muscle tone) puts in the model's
//! own parameter space, `J_i (δ_i − δ̂)`, where `δ_i` is run `i`'s
//! log-parameter deviation and `δ̂` the refit of the fit runs. The
//! bootstrap takes the deviations from the per-run refits of the base
//! model (from the subject's optimum, centred per road, scaled by
//! `√(n/(n − 1))`), permutes them over the subject's runs with random
//! signs, refits the fit runs by the linearised least-squares step of the
//! RMSD objective (each run's channels weighted by `1/‖m‖²` as the
//! objective does) and scores the test runs:
//! `Q* = (Σ (δ_i − δ̂)ᵀ G_i (δ_i − δ̂) + F) / F` with `G_i = J_iᵀ J_i`.
//! The incoherent part enters by its expectation: over 63 s at 512 Hz its
//! relative scatter is under 1 %, far below the scatter term's.

use super::design::{ContinuousDesign, RunSplit};
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::stats::{self, solve_psd};
use crate::fit::trials::{fit_per_trial, Group, GroupFit};
use crate::fit::TrialPlan;
use nalgebra::{DMatrix, DVector};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The null of one channel.
pub(super) struct ChannelNull {
    /// The `1 − α/channels` quantile of `Q*`.
    pub critical: f64,
    /// The mean `Q*`.
    pub mean: f64,
}

/// The null per scored channel: the base model (`plan`, fitted as `base`)
/// refitted on every run, the refits' scatter through the linearised
/// refit against the test runs' `floor` (after `skip` samples).
pub(super) fn per_run_null(
    cx: &mut Context,
    d: &ContinuousDesign,
    plan: &TrialPlan,
    base: &[GroupFit],
    floor: &[Vec<Vec<f64>>],
    skip: usize,
) -> Result<Vec<ChannelNull>, DiagnoseError> {
    cx.note("base model: per-run refits");
    let all: Vec<GroupFit> = base
        .iter()
        .zip(&d.subjects)
        .map(|(g, sub)| GroupFit {
            group: Group {
                id: sub.id.clone(),
                targets: sub.runs.clone(),
            },
            ..g.clone()
        })
        .collect();
    let per_run = fit_per_trial(plan, &cx.view, &all, &mut *cx.exec, &mut |_| {})?;
    cx.evaluations += per_run.iter().map(|g| g.evaluations).sum::<u64>();
    let mut pools = Vec::new();
    let mut it = per_run.into_iter();
    for (k, (sub, g)) in d.subjects.iter().zip(base).enumerate() {
        let refits: Vec<Vec<f64>> = it
            .by_ref()
            .take(sub.runs.len())
            .map(|g| g.fit.best)
            .collect();
        pools.push(NullPool::new(
            cx,
            sub,
            &g.fit.best,
            &refits,
            &floor[k],
            skip,
        )?);
    }
    Ok(bootstrap(&pools, d.null_splits, cx.scored.len()))
}

/// One subject's part of the null: the runs' scaled log-parameter
/// deviations, the weighted Gram matrices of their sensitivities per
/// channel, the split and the test runs' floors.
struct NullPool {
    dev: Vec<DVector<f64>>,
    /// `J_iᵀ J_i / ‖m_i‖²` per run and channel (the objective's weights).
    weighted: Vec<Vec<DMatrix<f64>>>,
    /// `J_iᵀ J_i` per run and channel.
    gram: Vec<Vec<DMatrix<f64>>>,
    test: Vec<bool>,
    /// Σ floor over the test runs per channel.
    floor: Vec<f64>,
}

impl NullPool {
    fn new(
        cx: &Context,
        sub: &RunSplit,
        opt: &[f64],
        refits: &[Vec<f64>],
        floor: &[Vec<f64>],
        skip: usize,
    ) -> Result<Self, DiagnoseError> {
        let p = opt.len();
        let logs: Vec<Vec<f64>> = refits
            .iter()
            .map(|r| r.iter().map(|v| v.ln()).collect())
            .collect();
        let mut dev = vec![DVector::zeros(p); sub.runs.len()];
        for road in &sub.roads {
            let mine: Vec<usize> = (0..sub.runs.len())
                .filter(|&i| sub.road[i] == road.road)
                .collect();
            let n = mine.len() as f64;
            let scale = (n / (n - 1.0)).sqrt();
            for j in 0..p {
                let mean = mine.iter().map(|&i| logs[i][j]).sum::<f64>() / n;
                for &i in &mine {
                    dev[i][j] = (logs[i][j] - mean) * scale;
                }
            }
        }
        let (mut weighted, mut gram) = (Vec::new(), Vec::new());
        for &t in &sub.runs {
            let jac = cx.log_sensitivities(t, opt)?;
            let (mut w, mut g) = (Vec::new(), Vec::new());
            for (k, &c) in cx.scored.iter().enumerate() {
                let m2: f64 = cx.view.output(t, c)?[skip..].iter().map(|v| v * v).sum();
                let gk = DMatrix::from_fn(p, p, |a, b| {
                    jac[a][k][skip..]
                        .iter()
                        .zip(&jac[b][k][skip..])
                        .map(|(x, y)| x * y)
                        .sum()
                });
                w.push(&gk / m2.max(f64::MIN_POSITIVE));
                g.push(gk);
            }
            weighted.push(w);
            gram.push(g);
        }
        let channels = cx.scored.len();
        let floor = (0..channels)
            .map(|k| floor.iter().map(|r| r[k]).sum())
            .collect();
        Ok(NullPool {
            dev,
            weighted,
            gram,
            test: sub.test.clone(),
            floor,
        })
    }
}

/// The null of `Q` per channel over `pools` (see the module doc), seeded.
fn bootstrap(pools: &[NullPool], replicates: usize, channels: usize) -> Vec<ChannelNull> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x726f_6164);
    let mut q = vec![Vec::with_capacity(replicates); channels];
    let floor: Vec<f64> = (0..channels)
        .map(|k| pools.iter().map(|p| p.floor[k]).sum())
        .collect();
    for _ in 0..replicates {
        let mut num = vec![0.0; channels];
        for pool in pools {
            let n = pool.dev.len();
            let mut order: Vec<usize> = (0..n).collect();
            order.shuffle(&mut rng);
            let delta: Vec<DVector<f64>> = order
                .iter()
                .map(|&i| {
                    let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                    &pool.dev[i] * sign
                })
                .collect();
            let p = delta[0].len();
            let (mut a, mut b) = (DMatrix::zeros(p, p), DVector::zeros(p));
            for (i, d) in delta.iter().enumerate().filter(|(i, _)| !pool.test[*i]) {
                for w in &pool.weighted[i] {
                    a += w;
                    b += w * d;
                }
            }
            let fitted = solve_psd(a, &b);
            for (i, d) in delta.iter().enumerate().filter(|(i, _)| pool.test[*i]) {
                let r = d - &fitted;
                for (k, g) in pool.gram[i].iter().enumerate() {
                    num[k] += (g * &r).dot(&r);
                }
            }
        }
        for k in 0..channels {
            q[k].push((num[k] + floor[k]) / floor[k]);
        }
    }
    let level = 1.0 - stats::ALPHA / channels.max(1) as f64;
    q.iter()
        .map(|q| ChannelNull {
            critical: stats::quantile(q, level),
            mean: stats::mean_sd(q).0,
        })
        .collect()
}
