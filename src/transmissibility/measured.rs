//! H1 seat-to-segment transmissibility with coherence from continuous
//! records (random vibration, road rides): one Welch estimate per trial
//! ([`crate::dsp::spectrum::Welch`]) and the pooled estimate over trials,
//! whose auto- and cross-spectra are the segment-weighted means of the
//! trials' (the Welch estimate of all their segments together), so trials of
//! different lengths count by their length and none is stitched to another.

use super::TransmissibilityError;
use crate::dsp::spectrum::{Complex, Welch, WelchOptions};
use crate::model::Model;
use serde::Serialize;

/// One trial's seat input and segment output, sampled together.
#[derive(Clone, Copy, Debug)]
pub struct TrialRecord<'a> {
    /// Trial id for reports and errors (`S01/1`).
    pub id: &'a str,
    /// Seat acceleration.
    pub input: &'a [f64],
    /// Segment acceleration.
    pub output: &'a [f64],
}

/// An H1 estimate on the bins up to the requested maximum frequency.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct H1Curve {
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// |H1| = |Pxy| / Pxx.
    pub magnitude: Vec<f64>,
    /// arg H1, degrees in (−180, 180].
    pub phase_deg: Vec<f64>,
    /// Magnitude-squared coherence |Pxy|² / (Pxx Pyy), in [0, 1].
    pub coherence: Vec<f64>,
    /// Welch segments averaged.
    pub segments: usize,
}

/// One trial's estimate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialH1 {
    /// The trial.
    pub id: String,
    /// Its H1 and coherence.
    pub curve: H1Curve,
}

/// A model's analytic transmissibility on the same bins.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelCurve {
    /// The model's name.
    pub model: String,
    /// Magnitude.
    pub magnitude: Vec<f64>,
    /// Phase, degrees in (−180, 180].
    pub phase_deg: Vec<f64>,
}

/// Seat-to-`output` transmissibility of a set of trials: per trial, pooled,
/// and (when a model is given) the model's, for a report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SegmentTransmissibility {
    /// The segment channel.
    pub output: String,
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Welch segment length (samples; resolution `fs_hz / nperseg`).
    pub nperseg: usize,
    /// Per trial.
    pub trials: Vec<TrialH1>,
    /// Pooled over the trials.
    pub average: H1Curve,
    /// The model's, when one was given.
    pub model: Option<ModelCurve>,
}

impl SegmentTransmissibility {
    /// Per-trial and pooled H1 of `records` (see [`h1_transmissibility`]),
    /// with `model`'s analytic response at site `output` beside them.
    pub fn estimate(
        output: &str,
        records: &[TrialRecord],
        fs_hz: f64,
        opts: &WelchOptions,
        max_hz: f64,
        model: Option<&Model>,
    ) -> Result<Self, TransmissibilityError> {
        let (trials, average) = h1_transmissibility(records, fs_hz, opts, max_hz)?;
        let model = model
            .map(|m| {
                let r = m.transmissibility(output, &average.freq_hz)?;
                Ok::<_, TransmissibilityError>(ModelCurve {
                    model: m.name.clone(),
                    magnitude: r.iter().map(|v| v.0).collect(),
                    phase_deg: r.iter().map(|v| v.1).collect(),
                })
            })
            .transpose()?;
        Ok(SegmentTransmissibility {
            output: output.to_string(),
            fs_hz,
            nperseg: opts.nperseg,
            trials,
            average,
            model,
        })
    }
}

/// Spectra summed over segments (not yet divided by their number).
struct Sums {
    pxx: Vec<f64>,
    pyy: Vec<f64>,
    pxy: Vec<Complex<f64>>,
    segments: usize,
}

impl Sums {
    fn new(n: usize) -> Self {
        Sums {
            pxx: vec![0.0; n],
            pyy: vec![0.0; n],
            pxy: vec![Complex::new(0.0, 0.0); n],
            segments: 0,
        }
    }

    /// Adds spectra that are means over `segments` segments.
    fn add(&mut self, pxx: &[f64], pyy: &[f64], pxy: &[Complex<f64>], segments: usize) {
        let w = segments as f64;
        for k in 0..self.pxx.len() {
            self.pxx[k] += w * pxx[k];
            self.pyy[k] += w * pyy[k];
            self.pxy[k] += pxy[k] * w;
        }
        self.segments += segments;
    }

    /// H1 and coherence on the first `bins` bins of `freqs`.
    fn curve(&self, freqs: &[f64], bins: usize) -> H1Curve {
        let mut c = H1Curve {
            freq_hz: freqs[..bins].to_vec(),
            magnitude: Vec::with_capacity(bins),
            phase_deg: Vec::with_capacity(bins),
            coherence: Vec::with_capacity(bins),
            segments: self.segments,
        };
        for k in 0..bins {
            let (pxx, pyy, pxy) = (self.pxx[k], self.pyy[k], self.pxy[k]);
            let h = if pxx > 0.0 {
                pxy / pxx
            } else {
                Complex::new(f64::NAN, f64::NAN)
            };
            c.magnitude.push(h.norm());
            c.phase_deg.push(h.arg().to_degrees());
            c.coherence.push(if pxx > 0.0 && pyy > 0.0 {
                pxy.norm_sqr() / (pxx * pyy)
            } else {
                f64::NAN
            });
        }
        c
    }
}

/// H1 transmissibility `Pxy / Pxx` from input to output, with coherence, of
/// every trial and pooled over all trials, on the Welch bins from 0 Hz to
/// `max_hz` (inclusive). Bins where the input has no power give NaN.
///
/// Errors: no trials, input and output of different lengths, a trial
/// shorter than one segment (named by id), bad Welch options or rate, a
/// `max_hz` that is not positive.
pub fn h1_transmissibility(
    records: &[TrialRecord],
    fs_hz: f64,
    opts: &WelchOptions,
    max_hz: f64,
) -> Result<(Vec<TrialH1>, H1Curve), TransmissibilityError> {
    if records.is_empty() {
        return Err(TransmissibilityError::Records {
            trial: "-".into(),
            message: "no trials to estimate a transmissibility from".into(),
        });
    }
    if !(max_hz.is_finite() && max_hz > 0.0) {
        return Err(TransmissibilityError::Options(format!(
            "max_hz {max_hz}: expected a frequency > 0"
        )));
    }
    let mut welch = Welch::new(fs_hz, opts)?;
    let n = welch.n_freqs();
    let freqs = welch.freqs();
    let bins = freqs.iter().take_while(|&&f| f <= max_hz).count();
    let (mut pxx, mut pyy) = (vec![0.0; n], vec![0.0; n]);
    let mut pxy = vec![Complex::new(0.0, 0.0); n];
    let mut pooled = Sums::new(n);
    let mut trials = Vec::with_capacity(records.len());
    for r in records {
        let err = |message: String| TransmissibilityError::Records {
            trial: r.id.to_string(),
            message,
        };
        if r.input.len() != r.output.len() {
            return Err(err(format!(
                "input has {} samples, output {}: expected the same",
                r.input.len(),
                r.output.len()
            )));
        }
        let segments = welch.n_segments(r.input.len());
        if segments == 0 {
            return Err(err(format!(
                "{} samples is shorter than one Welch segment of {}",
                r.input.len(),
                opts.nperseg
            )));
        }
        welch.cross_into(r.input, r.output, &mut pxx, &mut pyy, &mut pxy)?;
        let mut one = Sums::new(n);
        one.add(&pxx, &pyy, &pxy, segments);
        pooled.add(&pxx, &pyy, &pxy, segments);
        trials.push(TrialH1 {
            id: r.id.to_string(),
            curve: one.curve(&freqs, bins),
        });
    }
    Ok((trials, pooled.curve(&freqs, bins)))
}
