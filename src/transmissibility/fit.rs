//! Fitting a library model to a transmissibility curve in the frequency
//! domain: least squares on the magnitude and, where the curve gives it, on
//! the phase, with the model's analytic response `Cy (jωI − A)⁻¹ B` built
//! from its M, C, K ([`crate::model::Matrices`]).
//!
//! Residuals at each frequency of the curve: `|H| − |Hₜ|`, and with phase
//! `w · |Hₜ| · Δφ` (Δφ in radians, wrapped to (−π, π]): for small errors
//! their squares sum to `|H − Hₜ|²` at `w = 1`, the complex misfit. Free
//! parameters are searched as logarithms of their values (they stay
//! positive; steps are relative) by MINPACK's Levenberg–Marquardt
//! (`levenberg-marquardt` crate) with a central-difference Jacobian, from
//! the published values and from a Halton set of starts in
//! [published / spread, published · spread]; the lowest cost wins, ties to
//! the earlier start, so the result does not depend on the thread count.

use super::{Curve, TransmissibilityError, MODEL_BAND_HZ};
use crate::model::{Matrices, Model};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};
use rayon::prelude::*;
use serde::Serialize;

/// Settings of a curve fit.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveFitOptions {
    /// Parameters fitted; empty = the model's free ones (its k and c).
    pub free: Vec<String>,
    /// Weight of the phase residuals (0 = magnitude only); used only when the
    /// curve has a phase.
    pub phase_weight: f64,
    /// Starts: the published values, then `starts − 1` Halton points.
    pub starts: usize,
    /// Starts lie within published / spread … published · spread (> 1).
    pub spread: f64,
    /// Fitted values stay within published / bound … published · bound
    /// (> spread): a link that the curve wants rigid or absent stops there
    /// and is reported `at_bound` instead of wandering off to 0 or ∞.
    pub bound: f64,
}

impl Default for CurveFitOptions {
    /// Every free parameter, phase weight 1, 16 starts within ×/÷ 4, values within ×/÷ 100.
    fn default() -> Self {
        CurveFitOptions {
            free: Vec::new(),
            phase_weight: 1.0,
            starts: 16,
            spread: 4.0,
            bound: 100.0,
        }
    }
}

/// How close a model's curve is to the target over the target's frequencies.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Quality {
    /// Frequency of the model's largest gain within the band, Hz.
    pub peak_hz: f64,
    /// That gain.
    pub peak_gain: f64,
    /// RMS of `|H| − |Hₜ|` over the target's frequencies.
    pub rms_magnitude_error: f64,
    /// Largest `||H| − |Hₜ||`.
    pub max_magnitude_error: f64,
    /// RMS phase error, degrees (wrapped), when the target has a phase.
    pub rms_phase_error_deg: Option<f64>,
}

/// One parameter, published and fitted.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FittedParam {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// The library's (published) value.
    pub published: f64,
    /// The fitted value.
    pub fitted: f64,
    /// Nominal relative standard error, `σ √diag((JᵀJ)⁺)` in log-parameters
    /// with the misfit taken as noise (`σ² = Σr² / (m − n)`); `null` when
    /// the curve does not determine it (a null direction of J).
    pub relative_se: Option<f64>,
    /// Within 1 % (in log terms) of the bound: the curve wants it beyond.
    pub at_bound: bool,
}

/// The sampled peak of the target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TargetPeak {
    /// Frequency of the largest sampled magnitude, Hz.
    pub freq_hz: f64,
    /// That magnitude.
    pub magnitude: f64,
}

/// Target and fitted curves on the target's frequencies.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitCurves {
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// Target magnitude.
    pub target_magnitude: Vec<f64>,
    /// Target phase, degrees, when given.
    pub target_phase_deg: Option<Vec<f64>>,
    /// Fitted model's magnitude.
    pub model_magnitude: Vec<f64>,
    /// Fitted model's phase, degrees in (−180, 180].
    pub model_phase_deg: Vec<f64>,
}

/// The result of [`fit_curve`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CurveFit {
    /// The model.
    pub model: String,
    /// The body site compared with the curve.
    pub site: String,
    /// The target's band, Hz.
    pub band_hz: (f64, f64),
    /// Frequencies of the target.
    pub points: usize,
    /// Whether phase residuals entered (the target has a phase and the weight is > 0).
    pub phase_fitted: bool,
    /// Weight of the phase residuals.
    pub phase_weight: f64,
    /// Every fitted parameter.
    pub parameters: Vec<FittedParam>,
    /// The fitted model's full parameter vector, in model order.
    pub values: Vec<f64>,
    /// The target's sampled peak.
    pub target_peak: TargetPeak,
    /// The published parameters' closeness.
    pub published: Quality,
    /// The fitted parameters' closeness.
    pub fitted: Quality,
    /// Starts tried.
    pub starts: usize,
    /// The winning start (0 = the published values).
    pub best_start: usize,
    /// Evaluations over all starts (residual vectors and Jacobians, one each).
    pub evaluations: usize,
    /// Why the winning start stopped (MINPACK's reason).
    pub termination: CurveTermination,
    /// Half the sum of squared residuals at the optimum.
    pub cost: f64,
    /// Target and fitted curves.
    pub curves: FitCurves,
}

/// Errors unless the options are usable: spread > 1, a finite bound
/// beyond it, a start, a finite phase weight ≥ 0.
fn check_options(opts: &CurveFitOptions) -> Result<(), TransmissibilityError> {
    if !(opts.spread.is_finite() && opts.spread > 1.0 && opts.bound.is_finite())
        || opts.bound <= opts.spread
        || opts.starts == 0
    {
        return Err(TransmissibilityError::Options(format!(
            "spread {} (expected > 1), bound {} (expected finite and > spread), starts {} (expected >= 1)",
            opts.spread, opts.bound, opts.starts
        )));
    }
    if !(opts.phase_weight.is_finite() && opts.phase_weight >= 0.0) {
        return Err(TransmissibilityError::Options(format!(
            "phase weight {}: expected a finite number >= 0",
            opts.phase_weight
        )));
    }
    Ok(())
}

/// The curve's band, `(lo, hi)` Hz, unless it leaves [`MODEL_BAND_HZ`].
fn check_band(
    model: &Model,
    curve: &Curve,
    file: &str,
) -> Result<(f64, f64), TransmissibilityError> {
    let (lo, hi) = curve.band_hz();
    let (range_lo, range_hi) = MODEL_BAND_HZ;
    // A tolerance of 1e-9 Hz accepts bands written with rounding (20 as 19.99…9).
    if lo < range_lo - 1e-9 || hi > range_hi + 1e-9 {
        return Err(TransmissibilityError::OutOfRange {
            file: file.to_string(),
            lo_hz: lo,
            hi_hz: hi,
            model: model.name.clone(),
            range_lo_hz: range_lo,
            range_hi_hz: range_hi,
        });
    }
    Ok((lo, hi))
}

/// The best of the runs from every start (ties to the earlier start):
/// its index and outcome, with the evaluations over all runs.
fn multi_start(
    setup: &Setup,
    starts: &[Vec<f64>],
    file: &str,
) -> Result<(usize, Run, usize), TransmissibilityError> {
    let runs: Vec<Option<Run>> = starts
        .par_iter()
        .map(|start| {
            let p = Problem {
                setup,
                phi: DVector::from_iterator(start.len(), start.iter().map(|&t| setup.phi(t))),
                evaluations: std::cell::Cell::new(0),
            };
            let (p, report) = LevenbergMarquardt::new()
                .with_ftol(TOLERANCE)
                .with_xtol(TOLERANCE)
                .minimize(p);
            let cost = p.residuals()?.norm_squared() / 2.0;
            cost.is_finite().then(|| {
                (
                    cost,
                    p.phi.clone(),
                    CurveTermination::from(&report.termination),
                    p.evaluations.get(),
                )
            })
        })
        .collect();
    let evaluations = runs.iter().flatten().map(|r| r.3).sum();
    let (best_start, best) = runs
        .into_iter()
        .enumerate()
        .filter_map(|(i, r)| r.map(|r| (i, r)))
        .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0).then(a.0.cmp(&b.0)))
        .ok_or_else(|| {
            TransmissibilityError::Underdetermined(format!(
                "{file}: model `{}`'s response could not be computed from any start",
                setup.model.name
            ))
        })?;
    Ok((best_start, best, evaluations))
}

/// Fits `model`'s parameters (see [`CurveFitOptions::free`]) so that its
/// seat-to-`site` transmissibility matches `curve`; `file` names the curve
/// in errors.
///
/// Errors: a band outside [`MODEL_BAND_HZ`], an unknown site or parameter,
/// fewer residuals than free parameters, bad options, or a model whose
/// response cannot be computed at any start.
pub fn fit_curve(
    model: &Model,
    site: &str,
    curve: &Curve,
    file: &str,
    opts: &CurveFitOptions,
) -> Result<CurveFit, TransmissibilityError> {
    check_options(opts)?;
    let (lo, hi) = check_band(model, curve, file)?;
    let site_index = model.site_index(site)?;
    let free: Vec<usize> = if opts.free.is_empty() {
        model.free_indices()
    } else {
        opts.free
            .iter()
            .map(|n| model.param_index(n))
            .collect::<Result<_, _>>()?
    };
    let phase = curve
        .phase_deg
        .as_deref()
        .filter(|_| opts.phase_weight > 0.0);
    let residuals = curve.freq_hz.len() * if phase.is_some() { 2 } else { 1 };
    if free.is_empty() || residuals < free.len() {
        return Err(TransmissibilityError::Underdetermined(format!(
            "{file}: {residuals} residuals for {} free parameters of model `{}`: expected at least one parameter and no more parameters than residuals",
            free.len(),
            model.name
        )));
    }
    let setup = Setup {
        model,
        site: site_index,
        curve,
        phase,
        phase_weight: opts.phase_weight,
        base: model.values(),
        free: free.clone(),
        log_bound: opts.bound.ln(),
    };
    let published = setup.base.clone();
    // The published values must give a response (a singular model fails here, named).
    response(&setup, &published)?;
    let starts = halton_starts(free.len(), opts.starts, opts.spread.ln());
    let (best_start, (cost, phi, termination, _), evaluations) =
        multi_start(&setup, &starts, file)?;
    let values = setup.values(phi.as_slice());
    let (relative_se, at_bound) = uncertainty(&setup, &phi, cost, residuals);
    let fitted_response = response(&setup, &values)?;
    let quality = |values: &[f64]| quality(model, site, curve, values);
    Ok(CurveFit {
        model: model.name.clone(),
        site: site.to_string(),
        band_hz: (lo, hi),
        points: curve.freq_hz.len(),
        phase_fitted: phase.is_some(),
        phase_weight: opts.phase_weight,
        parameters: free
            .iter()
            .enumerate()
            .map(|(j, &i)| FittedParam {
                name: model.params[i].name.clone(),
                unit: model.params[i].unit.clone(),
                published: published[i],
                fitted: values[i],
                relative_se: relative_se[j],
                at_bound: at_bound[j],
            })
            .collect(),
        target_peak: {
            let (freq_hz, magnitude) = curve.peak();
            TargetPeak { freq_hz, magnitude }
        },
        published: quality(&published)?,
        fitted: quality(&values)?,
        starts: starts.len(),
        best_start,
        evaluations,
        termination,
        cost,
        curves: FitCurves {
            freq_hz: curve.freq_hz.clone(),
            target_magnitude: curve.magnitude.clone(),
            target_phase_deg: curve.phase_deg.clone(),
            model_magnitude: fitted_response.iter().map(|r| r.0).collect(),
            model_phase_deg: fitted_response.iter().map(|r| r.1).collect(),
        },
        values,
    })
}

/// Why a Levenberg–Marquardt run stopped: MINPACK's reasons as the
/// `levenberg-marquardt` crate names them. Shown and serialised as that
/// crate's debug text (`Converged { ftol: true, xtol: false }`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveTermination {
    /// The residuals or the Jacobian could not be computed.
    User(&'static str),
    /// A NaN or an infinity was met.
    Numerical(&'static str),
    /// The residuals are zero.
    ResidualsZero,
    /// The residuals are almost orthogonal to the Jacobian's columns (`gtol`).
    Orthogonal,
    /// The `ftol` or `xtol` criterion was met.
    Converged {
        /// The relative reduction of the cost fell below `ftol`.
        ftol: bool,
        /// The relative step fell below `xtol`.
        xtol: bool,
    },
    /// A tolerance below machine precision cannot be met.
    NoImprovementPossible(&'static str),
    /// The evaluation limit was reached.
    LostPatience,
    /// No free parameter.
    NoParameters,
    /// No residual.
    NoResiduals,
    /// The residuals or the Jacobian had the wrong shape.
    WrongDimensions(&'static str),
}

impl From<&TerminationReason> for CurveTermination {
    fn from(r: &TerminationReason) -> Self {
        use CurveTermination as C;
        match *r {
            TerminationReason::User(s) => C::User(s),
            TerminationReason::Numerical(s) => C::Numerical(s),
            TerminationReason::ResidualsZero => C::ResidualsZero,
            TerminationReason::Orthogonal => C::Orthogonal,
            TerminationReason::Converged { ftol, xtol } => C::Converged { ftol, xtol },
            TerminationReason::NoImprovementPossible(s) => C::NoImprovementPossible(s),
            TerminationReason::LostPatience => C::LostPatience,
            TerminationReason::NoParameters => C::NoParameters,
            TerminationReason::NoResiduals => C::NoResiduals,
            TerminationReason::WrongDimensions(s) => C::WrongDimensions(s),
        }
    }
}

impl std::fmt::Display for CurveTermination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{self:?}")
    }
}

impl Serialize for CurveTermination {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// One start's outcome: cost, search point, termination, evaluations.
type Run = (f64, DVector<f64>, CurveTermination, usize);

/// Nominal relative standard errors and bound flags of the fitted
/// parameters at search point `phi` (see [`FittedParam::relative_se`]).
fn uncertainty(
    setup: &Setup,
    phi: &DVector<f64>,
    cost: f64,
    residuals: usize,
) -> (Vec<Option<f64>>, Vec<bool>) {
    let d = phi.len();
    let at_bound = phi
        .iter()
        .map(|&x| setup.log_ratio(x).abs() > 0.99 * setup.log_bound)
        .collect();
    let p = Problem {
        setup,
        phi: phi.clone(),
        evaluations: std::cell::Cell::new(0),
    };
    let Some(mut j) = p.jacobian() else {
        return (vec![None; d], at_bound);
    };
    // d ln p / d phi = sech²(phi / B): columns per unit log-parameter.
    for (k, &x) in phi.iter().enumerate() {
        let slope = 1.0 - (x / setup.log_bound).tanh().powi(2);
        j.column_mut(k).unscale_mut(slope.max(f64::MIN_POSITIVE));
    }
    let sigma2 = 2.0 * cost / (residuals - d).max(1) as f64;
    let svd = (j.transpose() * &j).svd(true, true);
    let cut = svd.singular_values.max() * 1e-10;
    let Some(v) = svd.v_t.as_ref().map(|vt| vt.transpose()) else {
        return (vec![None; d], at_bound);
    };
    let se = (0..d)
        .map(|k| {
            let mut var = 0.0;
            for (i, &sv) in svd.singular_values.iter().enumerate() {
                if sv > cut {
                    var += v[(k, i)].powi(2) / sv;
                } else if v[(k, i)].abs() > 1e-3 {
                    // The parameter has a share in a direction the curve does not see.
                    return None;
                }
            }
            Some((sigma2 * var).sqrt())
        })
        .collect();
    (se, at_bound)
}

/// The response at the curve's frequencies for `values`, or the model's error.
fn response(setup: &Setup, values: &[f64]) -> Result<Vec<(f64, f64)>, TransmissibilityError> {
    let mut m = setup.model.clone();
    for (param, &v) in m.params.iter_mut().zip(values) {
        param.value = v;
    }
    Ok(m.transmissibility(&m.sites[setup.site].name, &setup.curve.freq_hz)?)
}

/// Closeness of `model` with `values` to `curve` at site `site`.
fn quality(
    model: &Model,
    site: &str,
    curve: &Curve,
    values: &[f64],
) -> Result<Quality, TransmissibilityError> {
    let mut m = model.clone();
    for (param, &v) in m.params.iter_mut().zip(values) {
        param.value = v;
    }
    let r = m.transmissibility(site, &curve.freq_hz)?;
    let (lo, hi) = curve.band_hz();
    let (peak_hz, peak_gain) = m.transmissibility_peak(site, lo, hi)?;
    let n = r.len() as f64;
    let errors: Vec<f64> = r
        .iter()
        .zip(&curve.magnitude)
        .map(|(h, t)| h.0 - t)
        .collect();
    Ok(Quality {
        peak_hz,
        peak_gain,
        rms_magnitude_error: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        max_magnitude_error: errors.iter().fold(0.0, |a, e| a.max(e.abs())),
        rms_phase_error_deg: curve.phase_deg.as_ref().map(|ph| {
            (r.iter()
                .zip(ph)
                .map(|(h, t)| wrap_deg(h.1 - t).powi(2))
                .sum::<f64>()
                / n)
                .sqrt()
        }),
    })
}

/// `d` wrapped to (−180, 180].
fn wrap_deg(d: f64) -> f64 {
    let w = d.rem_euclid(360.0);
    if w > 180.0 {
        w - 360.0
    } else {
        w
    }
}

/// Start points in log space: the origin (the published values), then the
/// Halton sequence (bases the first primes) scaled to [−half, half]ⁿ.
fn halton_starts(dims: usize, count: usize, half: f64) -> Vec<Vec<f64>> {
    let mut primes: Vec<u64> = Vec::with_capacity(dims);
    let mut candidate = 2;
    while primes.len() < dims {
        if primes.iter().all(|p| candidate % p != 0) {
            primes.push(candidate);
        }
        candidate += 1;
    }
    (0..count as u64)
        .map(|i| {
            primes
                .iter()
                .map(|&base| {
                    if i == 0 {
                        return 0.0;
                    }
                    let (mut f, mut r, mut k) = (1.0, 0.0, i);
                    while k > 0 {
                        f /= base as f64;
                        r += f * (k % base) as f64;
                        k /= base;
                    }
                    half * (2.0 * r - 1.0)
                })
                .collect()
        })
        .collect()
}

/// What every start shares: the model, the target and the fitted parameters.
struct Setup<'a> {
    model: &'a Model,
    site: usize,
    curve: &'a Curve,
    phase: Option<&'a [f64]>,
    phase_weight: f64,
    /// The published full parameter vector (θ = 0).
    base: Vec<f64>,
    /// Indices of the fitted parameters.
    free: Vec<usize>,
    /// `ln` of [`CurveFitOptions::bound`].
    log_bound: f64,
}

/// Relative reduction of the cost, and relative step, below which a start
/// has converged (MINPACK's `ftol` and `xtol`; the crate's default of 30 ε
/// keeps crawling along the flat valleys of the 4-DOF models).
const TOLERANCE: f64 = 1e-10;

impl Setup<'_> {
    /// `ln(p / p_published)` for search coordinate `phi`: `B tanh(phi / B)`,
    /// `B = ln bound`, so every value stays within published ÷ bound … × bound.
    fn log_ratio(&self, phi: f64) -> f64 {
        self.log_bound * (phi / self.log_bound).tanh()
    }

    /// The search coordinate of log-ratio `theta` (|theta| < B).
    fn phi(&self, theta: f64) -> f64 {
        self.log_bound * (theta / self.log_bound).atanh()
    }

    /// The full parameter vector for search coordinates `phi`.
    fn values(&self, phi: &[f64]) -> Vec<f64> {
        let mut v = self.base.clone();
        for (&i, &x) in self.free.iter().zip(phi) {
            v[i] = self.base[i] * self.log_ratio(x).exp();
        }
        v
    }

    /// Residuals at search coordinates `phi`, with their Jacobian when
    /// asked (analytic: [`Matrices::site_response_sensitivities`] and the
    /// chain rule through |H|, arg H and the bounded log map); `None` when
    /// the response cannot be computed.
    fn evaluate(
        &self,
        phi: &[f64],
        jacobian: bool,
    ) -> Option<(DVector<f64>, Option<DMatrix<f64>>)> {
        let values = self.values(phi);
        let mats = Matrices::new(self.model, &values).ok()?;
        let directions: Vec<Matrices> = if jacobian {
            self.free
                .iter()
                .map(|&i| Matrices::derivative(self.model, &values, i).ok())
                .collect::<Option<_>>()?
        } else {
            Vec::new()
        };
        // d p / d phi = p · sech²(phi / B).
        let dp: Vec<f64> = self
            .free
            .iter()
            .zip(phi)
            .map(|(&i, &x)| values[i] * (1.0 - (x / self.log_bound).tanh().powi(2)))
            .collect();
        let c = self.curve;
        let n = c.freq_hz.len();
        let rows = if self.phase.is_some() { 2 * n } else { n };
        let mut r = DVector::zeros(rows);
        let mut jac = jacobian.then(|| DMatrix::zeros(rows, self.free.len()));
        for (i, &f) in c.freq_hz.iter().enumerate() {
            let (h, dh) = mats.site_response_sensitivities(f, &directions)?;
            let (h, norm) = (h[self.site], h[self.site].norm());
            let phase_scale = self.phase_weight * c.magnitude[i];
            r[i] = norm - c.magnitude[i];
            if let Some(target) = self.phase {
                r[n + i] = phase_scale * wrap_deg(h.arg().to_degrees() - target[i]).to_radians();
            }
            if let Some(jac) = &mut jac {
                for (j, d) in dh.iter().enumerate() {
                    let d = d[self.site] * dp[j];
                    jac[(i, j)] = (h.conj() * d).re / norm;
                    if self.phase.is_some() {
                        jac[(n + i, j)] = phase_scale * (d / h).im;
                    }
                }
            }
        }
        (r.iter().all(|v| v.is_finite())
            && jac.as_ref().is_none_or(|j| j.iter().all(|v| v.is_finite())))
        .then_some((r, jac))
    }
}

/// The least-squares problem of one start, in search coordinates `phi`.
struct Problem<'a> {
    setup: &'a Setup<'a>,
    phi: DVector<f64>,
    /// Evaluations (a `Cell`: the trait's methods take `&self`).
    evaluations: std::cell::Cell<usize>,
}

impl Problem<'_> {
    fn count(&self) {
        self.evaluations.set(self.evaluations.get() + 1);
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.phi.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.phi.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.count();
        self.setup
            .evaluate(self.phi.as_slice(), false)
            .map(|(r, _)| r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.count();
        self.setup.evaluate(self.phi.as_slice(), true)?.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_the_half_open_interval() {
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-190.0), 170.0);
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert_eq!(wrap_deg(-25.0), -25.0);
    }

    #[test]
    fn halton_starts_begin_at_the_published_values_and_fill_the_box() {
        let s = halton_starts(2, 5, 1.0);
        assert_eq!(s[0], vec![0.0, 0.0]);
        // Base 2: 1/2, 1/4, 3/4, 1/8 → 0, −0.5, 0.5, −0.75; base 3: 1/3, 2/3, 1/9, 4/9.
        let want = [
            [0.0, -1.0 / 3.0],
            [-0.5, 1.0 / 3.0],
            [0.5, -7.0 / 9.0],
            [-0.75, -1.0 / 9.0],
        ];
        for (got, want) in s[1..].iter().zip(want) {
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-12, "{got:?} vs {want:?}");
            }
        }
    }
}
