//! Seed 002's assessment of lumped models against ride recordings: per
//! model, body segment and road, the PCC and normalised RMSD between the
//! measured acceleration and the model's driven by the trial's own seat
//! input, as the mean (± SD) over the road's runs, and per trial (its
//! Tables 1–3, Figs. 4–6).

use super::objective::PointScore;
use super::trials::{self, TrialPlan};
use super::FitError;
use crate::dataset::Manifest;
use crate::targets::TargetView;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The three models of seed 002.
pub const SEED_002_MODELS: [&str; 3] =
    ["wan-schimmels-4dof", "boileau-rakheja-4dof", "qassem-11dof"];

/// The road of every trial, by target id `<subject>/<trial>`: each trial
/// entry's `road` when every one has it, else the manifest's
/// `excitation.iso8608_class_by_trial` (`{"1-3": "C", …}`, ranges of trial
/// numbers) or `excitation.road_by_trial` (`{"1": "road 1", …}`), else
/// `all` for every trial ([`crate::contract::roads::RoadGrouping`]).
pub fn roads(manifest: &Manifest) -> BTreeMap<String, String> {
    crate::contract::roads::RoadGrouping::of(manifest).by_trial
}

use crate::metrics::mean_sd;

/// One trial's agreement per segment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialScores {
    /// Target id `<subject>/<trial>`.
    pub trial: String,
    /// Its road.
    pub road: String,
    /// PCC per segment (channel).
    pub pcc: BTreeMap<String, f64>,
    /// Normalised RMSD per segment.
    pub rmsd: BTreeMap<String, f64>,
}

/// A road's runs on one segment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RoadScores {
    /// Runs on the road.
    pub runs: usize,
    /// Mean PCC over the runs.
    pub pcc_mean: f64,
    /// Its sample SD.
    pub pcc_sd: f64,
    /// Mean normalised RMSD over the runs.
    pub rmsd_mean: f64,
    /// Its sample SD.
    pub rmsd_sd: f64,
}

/// One model's assessment with one parameter set.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Assessment {
    /// Model name.
    pub model: String,
    /// `published` or `fitted`.
    pub parameters: String,
    /// Per segment, per road (`all` = every trial).
    pub segments: BTreeMap<String, BTreeMap<String, RoadScores>>,
    /// Per trial, in trial order.
    pub trials: Vec<TrialScores>,
}

impl Assessment {
    /// The assessment of `plan.model` with the published parameters: every
    /// trial of every subject group of `plan` on `view`, scored here (one
    /// simulation each), their roads from `roads`.
    pub fn published(
        plan: &TrialPlan,
        view: &TargetView,
        roads: &BTreeMap<String, String>,
    ) -> Result<Assessment, FitError> {
        let mut ids = Vec::new();
        let mut scores = Vec::new();
        for g in &plan.groups {
            scores.extend(trials::score_group(
                &plan.model,
                view,
                &g.targets,
                &plan.free,
                &[],
                &plan.objective,
            )?);
            for &t in &g.targets {
                ids.push(view.meta(t)?.id.clone());
            }
        }
        let channels = plan.objective.channels();
        Ok(Assessment::new(
            &plan.model.name,
            "published",
            &ids,
            &channels,
            &scores,
            roads,
        ))
    }

    /// The assessment of `model` from the scores of trials `ids`
    /// (channel order `channels`), their roads from `roads`.
    pub fn new(
        model: &str,
        parameters: &str,
        ids: &[String],
        channels: &[String],
        scores: &[PointScore],
        roads: &BTreeMap<String, String>,
    ) -> Self {
        let trials: Vec<TrialScores> = ids
            .iter()
            .zip(scores)
            .map(|(id, s)| TrialScores {
                trial: id.clone(),
                road: roads.get(id).cloned().unwrap_or_else(|| "all".into()),
                pcc: channels
                    .iter()
                    .cloned()
                    .zip(s.pcc.iter().copied())
                    .collect(),
                rmsd: channels
                    .iter()
                    .cloned()
                    .zip(s.rmsd.iter().copied())
                    .collect(),
            })
            .collect();
        let mut road_names: Vec<String> = Vec::new();
        for t in &trials {
            if !road_names.contains(&t.road) {
                road_names.push(t.road.clone());
            }
        }
        if road_names.len() > 1 {
            road_names.push("all".into());
        }
        let segments = channels
            .iter()
            .map(|c| {
                let per_road = road_names
                    .iter()
                    .map(|r| {
                        let mine: Vec<&TrialScores> = trials
                            .iter()
                            .filter(|t| r == "all" || &t.road == r)
                            .collect();
                        let p: Vec<f64> = mine.iter().map(|t| t.pcc[c]).collect();
                        let e: Vec<f64> = mine.iter().map(|t| t.rmsd[c]).collect();
                        let ((pm, ps), (em, es)) = (mean_sd(&p), mean_sd(&e));
                        (
                            r.clone(),
                            RoadScores {
                                runs: mine.len(),
                                pcc_mean: pm,
                                pcc_sd: ps,
                                rmsd_mean: em,
                                rmsd_sd: es,
                            },
                        )
                    })
                    .collect();
                (c.clone(), per_road)
            })
            .collect();
        Assessment {
            model: model.to_string(),
            parameters: parameters.to_string(),
            segments,
            trials,
        }
    }
}

/// Assessments side by side, laid out like seed 002's Tables 1–3: one
/// table per segment, a row per trial (then per road's mean), RMSD and PCC
/// per model and parameter set.
pub fn table(assessments: &[Assessment]) -> String {
    let mut s = String::new();
    let Some(first) = assessments.first() else {
        return s;
    };
    for seg in first.segments.keys() {
        let _ = writeln!(s, "\nRMSD and PCC, {seg}");
        let _ = write!(s, "{:<22}", "road, trial");
        for a in assessments {
            let label = format!("{} ({})", a.model, a.parameters);
            let _ = write!(s, " {label:>30}");
        }
        let _ = write!(s, "\n{:<22}", "");
        for _ in assessments {
            let _ = write!(s, " {:>14} {:>15}", "RMSD", "PCC");
        }
        s.push('\n');
        for (i, t) in first.trials.iter().enumerate() {
            let _ = write!(s, "{:<22}", format!("{}, {}", t.road, t.trial));
            for a in assessments {
                match a.trials.get(i) {
                    Some(u) if u.rmsd.contains_key(seg) => {
                        let _ = write!(s, " {:>14.3} {:>15.3}", u.rmsd[seg], u.pcc[seg]);
                    }
                    _ => {
                        let _ = write!(s, " {:>14} {:>15}", "-", "-");
                    }
                }
            }
            s.push('\n');
        }
        for road in first.segments[seg].keys() {
            let _ = write!(s, "{:<22}", format!("{road}, mean ± SD"));
            for a in assessments {
                match a.segments.get(seg).and_then(|r| r.get(road)) {
                    Some(r) => {
                        let _ = write!(
                            s,
                            " {:>14} {:>15}",
                            format!("{:.3}±{:.3}", r.rmsd_mean, r.rmsd_sd),
                            format!("{:.3}±{:.3}", r.pcc_mean, r.pcc_sd)
                        );
                    }
                    None => {
                        let _ = write!(s, " {:>14} {:>15}", "-", "-");
                    }
                }
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn road_means_are_over_the_road_runs() {
        let manifest: Manifest = serde_json::from_value(serde_json::json!({
            "format": "wbv-dataset/1", "name": "r", "sample_rate_hz": 512.0, "units": "m/s^2",
            "input": "seat", "channels": ["seat", "head"],
            "excitation": {"kind": "road", "iso8608_class_by_trial": {"1-2": "C", "3-3": "A"}},
            "filtered": null, "subjects": [{"id": "S01", "mass_kg": 55.0}],
            "trials": (1..=3).map(|i| serde_json::json!({"subject": "S01", "trial": i,
                "file": format!("t{i}.csv")})).collect::<Vec<_>>(),
        }))
        .unwrap();
        let roads = roads(&manifest);
        assert_eq!(roads["S01/1"], "C");
        assert_eq!(roads["S01/3"], "A");
        let ids: Vec<String> = (1..=3).map(|i| format!("S01/{i}")).collect();
        let score = |p: f64, r: f64| PointScore {
            objective: 0.0,
            pcc: vec![p],
            rmsd: vec![r],
        };
        let a = Assessment::new(
            "m",
            "published",
            &ids,
            &["head".into()],
            &[score(0.5, 1.0), score(0.7, 0.8), score(0.9, 0.2)],
            &roads,
        );
        let c = &a.segments["head"]["C"];
        assert_eq!(c.runs, 2);
        assert!((c.pcc_mean - 0.6).abs() < 1e-12 && (c.rmsd_mean - 0.9).abs() < 1e-12);
        assert!((c.pcc_sd - 0.02f64.sqrt()).abs() < 1e-12);
        assert_eq!(a.segments["head"]["all"].runs, 3);
        assert!(table(&[a]).contains("C, S01/1"));
    }
}
