//! Comfort of a fit (ISO 2631-1 clause 6): the weighted
//! r.m.s., VDV, MTVV and crest factor of each measured series of a target
//! (the seat input and the averaged outputs) beside those of the fitted
//! model's predicted response at the same sites, so that a report says
//! whether the model predicts the vibration the occupant felt, not only its
//! waveform. Each channel is weighted by
//! [`crate::comfort::default_weighting`] (Wk for vertical seat and body
//! sites).

use super::trust::Spread;
use crate::comfort::{self, Assessment, ComfortError, Weighting};
use crate::sim::Response;
use crate::targets::{TargetError, TargetView};
use serde::Serialize;
use std::collections::BTreeMap;

/// One channel of a target: measured, and as the fitted model predicts it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelComfort {
    /// Of the measured series (for an average: the average's record).
    pub measured: Assessment,
    /// Of the fitted model's response at this site; `None` for the input
    /// and for channels the model has no site for.
    pub predicted: Option<Assessment>,
}

/// A target's comfort: every channel, or why none could be assessed.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FitComfort {
    /// Per channel name (the input first in the table, then the outputs).
    pub channels: BTreeMap<String, ChannelComfort>,
    /// Why the target was not assessed (a rate too low for the weighting, a
    /// record shorter than the 1 s running r.m.s.), else `None`.
    pub not_assessed: Option<String>,
}

/// Assesses `target` of `view` and the fitted model's `response` to its
/// input. A comfort error (rate, length) is recorded, not raised: the fit
/// stands without it.
pub fn of_target(
    view: &TargetView,
    target: usize,
    response: &Response,
) -> Result<FitComfort, TargetError> {
    let fs = view.index.fs_hz;
    let mut series = vec![(view.index.input.clone(), view.input(target)?, None)];
    for (c, name) in view.index.channels.iter().enumerate() {
        series.push((name.clone(), view.output(target, c)?, response.site(name)));
    }
    let assessed: Result<BTreeMap<_, _>, (String, ComfortError)> = series
        .into_iter()
        .map(|(name, measured, predicted)| {
            let w = comfort::default_weighting(&name);
            let one = |x: &[f64]| comfort::assess(x, fs, w).map_err(|e| (name.clone(), e));
            let c = ChannelComfort {
                measured: one(measured)?,
                predicted: predicted.map(one).transpose()?,
            };
            Ok((name, c))
        })
        .collect();
    Ok(match assessed {
        Ok(channels) => FitComfort {
            channels,
            not_assessed: None,
        },
        Err((channel, e)) => FitComfort {
            channels: BTreeMap::new(),
            not_assessed: Some(format!("channel `{channel}`: {e}")),
        },
    })
}

/// A channel across the fits: weighted r.m.s. and VDV, measured and
/// predicted, each as population value and mean ± SD over subjects.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComfortSummary {
    /// The weighting applied.
    pub weighting: Weighting,
    /// Measured `a_w`, m/s².
    pub a_w_measured: Spread,
    /// Measured VDV, m/s^1.75.
    pub vdv_measured: Spread,
    /// Predicted `a_w`, m/s² (`None` for the input).
    pub a_w_predicted: Option<Spread>,
    /// Predicted VDV, m/s^1.75 (`None` for the input).
    pub vdv_predicted: Option<Spread>,
    /// Predicted over measured `a_w`, population fit.
    pub a_w_ratio_population: Option<f64>,
}

/// Summarises the population's and the subjects' comfort per channel of the
/// population (subjects not assessed are left out of the spread).
pub fn summarise(
    population: &FitComfort,
    subjects: &[&FitComfort],
) -> BTreeMap<String, ComfortSummary> {
    population
        .channels
        .iter()
        .map(|(name, c)| {
            let others: Vec<&ChannelComfort> = subjects
                .iter()
                .filter_map(|s| s.channels.get(name))
                .collect();
            let measured = |metric: fn(&Assessment) -> f64| {
                let values: Vec<f64> = others.iter().map(|o| metric(&o.measured)).collect();
                Spread::of(metric(&c.measured), &values)
            };
            let predicted = |metric: fn(&Assessment) -> f64| {
                let values: Vec<f64> = others
                    .iter()
                    .filter_map(|o| o.predicted.as_ref().map(metric))
                    .collect();
                c.predicted.as_ref().map(|p| Spread::of(metric(p), &values))
            };
            let a_w = |a: &Assessment| a.metrics.a_w;
            let vdv = |a: &Assessment| a.metrics.vdv;
            let summary = ComfortSummary {
                weighting: c.measured.weighting,
                a_w_measured: measured(a_w),
                vdv_measured: measured(vdv),
                a_w_predicted: predicted(a_w),
                vdv_predicted: predicted(vdv),
                a_w_ratio_population: c
                    .predicted
                    .as_ref()
                    .map(|p| p.metrics.a_w / c.measured.metrics.a_w),
            };
            (name.clone(), summary)
        })
        .collect()
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::targets::{TargetKind, TargetMeta, TargetSeries, TargetStore};

    const FS: f64 = 500.0;

    /// One target of `seconds` with a 4 Hz seat input and trunk/head outputs
    /// of gain 1.5 and 2 (also the trial-by-trial fit's test target).
    pub(in crate::fit) fn store(seconds: f64) -> TargetStore {
        let n = (seconds * FS) as usize;
        let sine = |a: f64| -> Vec<f64> {
            (0..n)
                .map(|k| a * (2.0 * std::f64::consts::PI * 4.0 * k as f64 / FS).sin())
                .collect()
        };
        let mut store = TargetStore::new("t", FS, 0.0, "seat", vec!["trunk".into(), "head".into()]);
        store
            .push(TargetSeries {
                meta: TargetMeta {
                    id: "S01".into(),
                    kind: TargetKind::Subject,
                    subject: Some("S01".into()),
                    trials: 1,
                    mass_kg: 70.0,
                    given_segments_kg: BTreeMap::new(),
                    segments_kg: BTreeMap::new(),
                    peak_input: 1.0,
                    len: 0,
                    offset: 0,
                },
                input: sine(1.0),
                outputs: vec![sine(1.5), sine(2.0)],
                se: vec![vec![0.0; n]; 2],
            })
            .unwrap();
        store
    }

    /// A model response: trunk and head at twice the measured outputs.
    fn response(store: &TargetStore) -> Response {
        let v = store.view();
        Response {
            sites: vec!["head".into(), "trunk".into()],
            accel: vec![
                v.output(0, 1).unwrap().iter().map(|x| 2.0 * x).collect(),
                v.output(0, 0).unwrap().iter().map(|x| 2.0 * x).collect(),
            ],
        }
    }

    #[test]
    fn each_channel_is_paired_with_the_models_site_of_its_name() {
        let store = store(4.0);
        let view = store.view();
        let c = of_target(&view, 0, &response(&store)).unwrap();
        assert_eq!(c.not_assessed, None);
        let seat = &c.channels["seat"];
        assert_eq!(seat.predicted, None);
        let direct = comfort::assess(view.input(0).unwrap(), FS, Weighting::Wk).unwrap();
        assert_eq!(seat.measured, direct);
        for (name, gain) in [("trunk", 1.5), ("head", 2.0)] {
            let ch = &c.channels[name];
            let p = ch.predicted.as_ref().unwrap();
            // Linear metrics scale with the signal: twice the measured.
            assert!((p.metrics.a_w / ch.measured.metrics.a_w - 2.0).abs() < 1e-12);
            assert!((ch.measured.metrics.a_w / seat.measured.metrics.a_w - gain).abs() < 1e-12);
        }
        let summary = summarise(&c, &[&c, &c]);
        assert_eq!(summary["seat"].a_w_predicted, None);
        let head = &summary["head"];
        assert!((head.a_w_ratio_population.unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(head.a_w_measured.subjects, 2);
        assert_eq!(head.a_w_measured.sd, 0.0);
    }

    #[test]
    fn a_record_shorter_than_the_running_rms_is_recorded_not_raised() {
        let store = store(0.5);
        let c = of_target(&store.view(), 0, &response(&store)).unwrap();
        assert!(c.channels.is_empty());
        let why = c.not_assessed.unwrap();
        assert!(why.starts_with("channel `seat`: "), "{why}");
    }
}
