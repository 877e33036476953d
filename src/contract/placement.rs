//! The placement hint: with the published parameters, each measured
//! channel correlated with every model site's response to the same seat
//! input. A sensor placed on another mass than the one its name suggests
//! matches that mass clearly better, whatever the parameters; a fit would
//! instead bend the parameters until the wrong site looks right.

use super::sites::SiteUse;
use super::ContractError;
use crate::metrics::pcc;
use crate::model::Model;
use crate::sim::simulate_with;
use serde::Serialize;
use std::collections::BTreeMap;

/// Another site is named when its PCC exceeds the compared site's by at
/// least this much ...
pub const MIN_GAIN: f64 = 0.01;

/// ... and leaves at most this share of the compared site's `1 − PCC`
/// (0.996 against 0.964 leaves 0.11 of it).
pub const MAX_LEFT: f64 = 0.5;

/// A channel not compared with any site is named with a site it matches
/// at least this well.
pub const MIN_UNMATCHED: f64 = 0.95;

/// One channel's agreement with every model site.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Placement {
    /// The dataset's name of the channel.
    pub channel: String,
    /// The site it is compared with (`None`: none).
    pub compared_with: Option<String>,
    /// PCC with each model site's response, published parameters.
    pub pcc: BTreeMap<String, f64>,
    /// A site that matches clearly better ([`MIN_GAIN`], [`MAX_LEFT`],
    /// [`MIN_UNMATCHED`]), if any.
    pub better_site: Option<String>,
}

/// The placement of every used channel: `outputs[c]` is the measured
/// series of `uses[c]`'s channel, `input` the seat input at `fs_hz`, and
/// `model` carries the published parameters.
pub fn placement(
    model: &Model,
    fs_hz: f64,
    input: &[f64],
    uses: &[SiteUse],
    outputs: &[&[f64]],
) -> Result<Vec<Placement>, ContractError> {
    let response = simulate_with(model, &model.values(), fs_hz, input)
        .map_err(|e| ContractError::Simulation(e.to_string()))?;
    let mut out = Vec::with_capacity(uses.len());
    for (u, measured) in uses.iter().zip(outputs) {
        let mut scores = BTreeMap::new();
        for (name, sim) in response.sites.iter().zip(&response.accel) {
            if let Ok(r) = pcc(measured, sim) {
                if r.is_finite() {
                    scores.insert(name.clone(), r);
                }
            }
        }
        let best = scores
            .iter()
            .max_by(|a, b| a.1.total_cmp(b.1).then_with(|| b.0.cmp(a.0)))
            .map(|(s, r)| (s.clone(), *r));
        let better_site = match (&u.site, best) {
            (Some(site), Some((b, rb))) if &b != site => {
                let own = scores.get(site).copied().unwrap_or(f64::NEG_INFINITY);
                (rb - own >= MIN_GAIN && 1.0 - rb <= MAX_LEFT * (1.0 - own)).then_some(b)
            }
            (None, Some((b, rb))) => (rb >= MIN_UNMATCHED).then_some(b),
            _ => None,
        };
        out.push(Placement {
            channel: u.channel.clone(),
            compared_with: u.site.clone(),
            pcc: scores,
            better_site,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::sites::SiteMap;
    use crate::model::library::by_name;

    #[test]
    fn a_sensor_on_another_mass_is_named_and_a_right_one_is_not() {
        let model = by_name("boileau-rakheja-4dof", None).unwrap();
        let fs = 256.0;
        // A broadband seat input: a sum of sines from 1 to 20 Hz.
        let input: Vec<f64> = (0..4096)
            .map(|n| {
                let t = n as f64 / fs;
                (1..=20)
                    .map(|k| (2.0 * std::f64::consts::PI * k as f64 * t + k as f64).sin())
                    .sum()
            })
            .collect();
        let r = simulate_with(&model, &model.values(), fs, &input).unwrap();
        let pelvis = r.site("pelvis").unwrap();
        let head = r.site("head").unwrap();
        let channels = vec!["lower_torso".to_string(), "head".to_string()];
        let uses = SiteMap::default().uses(&channels, &model);
        let p = placement(&model, fs, &input, &uses, &[pelvis, head]).unwrap();
        assert_eq!(p[0].better_site.as_deref(), Some("pelvis"), "{p:#?}");
        assert!((p[0].pcc["pelvis"] - 1.0).abs() < 1e-12);
        assert_eq!(p[1].better_site, None, "{p:#?}");
    }
}
