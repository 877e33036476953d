//! Nonlinear occupant models (hardening and contact springs, delayed
//! feedback, rigid heads at large pitch angles) integrated with fixed-step
//! RK4 at `oversample` steps per input sample.
//!
//! A rigid head ([`crate::model::RigidHead`]) makes the mass matrix depend
//! on the pitch (a rank-two change of the rest posture's, inverted by the
//! Woodbury identity), and its sensor's site reads the head's own formula
//! instead of `W`.
//!
//! The delayed feedback needs the state at `t − τ`: every step's state and
//! derivative are kept and interpolated by cubic Hermite polynomials, whose
//! O(h⁴) error keeps the method fourth order. Before the start the
//! occupant is at rest.

use super::ode::{OdeSystem, Rk4, Rk4Fixed};
use super::SimError;
use crate::model::effects::G;
use crate::model::{Foam, FoamCubic, Model, Node, Spring};

/// A link with its coefficients evaluated.
#[derive(Clone, Copy, Debug)]
struct LinkEval {
    a: Option<usize>,
    b: usize,
    k: f64,
    c: f64,
    law: Law,
}

#[derive(Clone, Copy, Debug)]
enum Law {
    Linear,
    Hardening(FoamCubic),
    Contact { preload: f64 },
}

#[derive(Clone, Copy, Debug)]
struct FeedbackEval {
    on: usize,
    reference: usize,
    gain: f64,
    velocity_gain: f64,
    delay: f64,
}

/// A rigid head with its coefficients evaluated (see [`crate::model::RigidHead`]).
#[derive(Clone, Copy, Debug)]
struct HeadEval {
    joint: usize,
    pitch: usize,
    site: usize,
    mass: f64,
    com_forward: f64,
    com_up: f64,
    sensor_forward: f64,
    sensor_up: f64,
}

impl HeadEval {
    /// A point `forward`, `up` of the joint at rest, at pitch `phi`: its
    /// offsets forward and up.
    fn rotated(phi: f64, forward: f64, up: f64) -> (f64, f64) {
        let (sn, cs) = phi.sin_cos();
        (forward * cs - up * sn, up * cs + forward * sn)
    }

    /// The head sensor's reading (specific force along its pitched axis
    /// less the static g) from the state `x` (n dofs) and the absolute
    /// accelerations `acc`.
    fn reading(&self, n: usize, x: &[f64], acc: &[f64]) -> f64 {
        let (phi, om, al) = (x[self.pitch], x[n + self.pitch], acc[self.pitch]);
        let (xs, us) = Self::rotated(phi, self.sensor_forward, self.sensor_up);
        let a_fore = -us * al - xs * om * om;
        let a_up = acc[self.joint] + xs * al - us * om * om;
        let (sn, cs) = phi.sin_cos();
        -a_fore * sn + (a_up + G) * cs - G
    }
}

/// The equations of motion of a model in relative coordinates, state
/// `[y; ẏ]`, with the seat acceleration linear over the current sample
/// interval.
struct Equations {
    n: usize,
    /// The inverse of the mass matrix linearised about rest, row-major.
    minv: Vec<f64>,
    heads: Vec<HeadEval>,
    base: Vec<f64>,
    /// The site matrix `W`, row-major (a row per site).
    w: Vec<f64>,
    links: Vec<LinkEval>,
    feedbacks: Vec<FeedbackEval>,
    /// Input at the ends of the current sample interval and its start time.
    u0: f64,
    u1: f64,
    t0: f64,
    period: f64,
    /// States and derivatives at every step so far (flat, 2n each).
    hist_x: Vec<f64>,
    hist_dx: Vec<f64>,
    h: f64,
    /// Scratch for the forces of `rhs` (called four times per step).
    scratch: std::cell::RefCell<Vec<f64>>,
}

impl Equations {
    /// The number of dofs: `N` when known at compile time (the fast path
    /// for small models: every loop over the dofs unrolls), else `n`.
    #[inline(always)]
    fn dofs<const N: usize>(&self) -> usize {
        if N == 0 {
            self.n
        } else {
            N
        }
    }

    /// Internal forces F(y, ẏ) at time `t` (the delayed terms read the history).
    #[inline(always)]
    fn forces<const N: usize>(&self, t: f64, x: &[f64], f: &mut [f64]) {
        let n = self.dofs::<N>();
        let (x, f) = (&x[..2 * n], &mut f[..n]);
        f.iter_mut().for_each(|v| *v = 0.0);
        let (y, v) = x.split_at(n);
        for l in &self.links {
            let (ya, va) = l.a.map_or((0.0, 0.0), |a| (y[a], v[a]));
            let d = y[l.b] - ya;
            let dd = v[l.b] - va;
            let force = match l.law {
                Law::Linear => l.k * d + l.c * dd,
                Law::Hardening(foam) => foam.force(d) + l.c * dd,
                Law::Contact { preload } => (l.k * d + l.c * dd).min(preload),
            };
            f[l.b] -= force;
            if let Some(a) = l.a {
                f[a] += force;
            }
        }
        for fb in &self.feedbacks {
            let (dy, dv) = self.delayed_relative::<N>(t - fb.delay, fb.on, fb.reference, x);
            let force = fb.gain * dy + fb.velocity_gain * dv;
            f[fb.on] -= force;
            f[fb.reference] += force;
        }
        // The heads' terms beyond the linearised ones: centripetal force
        // on the joint, gravity's moment past its linear part.
        for hd in &self.heads {
            let (phi, om) = (y[hd.pitch], v[hd.pitch]);
            let (xc, uc) = HeadEval::rotated(phi, hd.com_forward, hd.com_up);
            f[hd.joint] += hd.mass * uc * om * om;
            f[hd.pitch] -= hd.mass * G * (xc - hd.com_forward + hd.com_up * phi);
        }
    }

    /// Absolute accelerations `M(y)⁻¹·F` (translations absolute, rotations
    /// as they are) for state `x` and forces `f`: each head's coupling at
    /// its current pitch. `M(y) = M₀ + d·(e_j·e_pᵀ + e_p·e_jᵀ)` for a head
    /// on joint `j` with pitch `p` and `d = m·(X(φ) − e_f)`, so the
    /// Woodbury identity with `U = [e_j, e_p]`, `C = d·[[0, 1], [1, 0]]`,
    /// `M⁻¹ = M₀⁻¹ − M₀⁻¹·U·C·(I + Uᵀ·M₀⁻¹·U·C)⁻¹·Uᵀ·M₀⁻¹`, corrects
    /// `M₀⁻¹·F` by a 2 × 2 solve (no factorisation per evaluation; heads
    /// are corrected one after another, exact for one head).
    #[inline(always)]
    fn accelerations<const N: usize>(&self, x: &[f64], f: &[f64], acc: &mut [f64]) {
        let n = self.dofs::<N>();
        let (minv, f, acc) = (&self.minv[..n * n], &f[..n], &mut acc[..n]);
        for (i, a) in acc.iter_mut().enumerate() {
            *a = (0..n).map(|j| minv[i * n + j] * f[j]).sum();
        }
        for hd in &self.heads {
            let (xc, _) = HeadEval::rotated(x[hd.pitch], hd.com_forward, hd.com_up);
            let d = hd.mass * (xc - hd.com_forward);
            let (j, p) = (hd.joint, hd.pitch);
            let (bjj, bjp, bpj, bpp) = (
                minv[j * n + j],
                minv[j * n + p],
                minv[p * n + j],
                minv[p * n + p],
            );
            // S = I + B·C with B = Uᵀ·M₀⁻¹·U; w = C·S⁻¹·(Uᵀ·a).
            let (s00, s01, s10, s11) = (1.0 + d * bjp, d * bjj, d * bpp, 1.0 + d * bpj);
            let det = s00 * s11 - s01 * s10;
            let (yj, yp) = (acc[j], acc[p]);
            let (zj, zp) = ((s11 * yj - s01 * yp) / det, (s00 * yp - s10 * yj) / det);
            let (wj, wp) = (d * zp, d * zj);
            for (i, a) in acc.iter_mut().enumerate() {
                *a -= minv[i * n + j] * wj + minv[i * n + p] * wp;
            }
        }
    }

    /// Relative displacement and velocity of `on` against `reference` at time
    /// `s` from the history (zero before the start; the newest stored state,
    /// or `x` itself when nothing is stored yet, for `s` past it).
    fn delayed_relative<const N: usize>(
        &self,
        s: f64,
        on: usize,
        reference: usize,
        x: &[f64],
    ) -> (f64, f64) {
        let n = self.dofs::<N>();
        let dim = 2 * n;
        let stored = self.hist_x.len() / dim;
        let rel = |st: &[f64]| (st[on] - st[reference], st[n + on] - st[n + reference]);
        if s <= 0.0 {
            return (0.0, 0.0);
        }
        if stored == 0 {
            return rel(x);
        }
        let pos = s / self.h;
        let j = pos.floor() as usize;
        if j + 1 >= stored {
            return rel(&self.hist_x[(stored - 1) * dim..stored * dim]);
        }
        let th = pos - j as f64;
        let (h00, h10, h01, h11) = (
            (1.0 + 2.0 * th) * (1.0 - th) * (1.0 - th),
            th * (1.0 - th) * (1.0 - th),
            th * th * (3.0 - 2.0 * th),
            th * th * (th - 1.0),
        );
        let at = |i: usize| {
            let xa = self.hist_x[j * dim + i];
            let xb = self.hist_x[(j + 1) * dim + i];
            let da = self.hist_dx[j * dim + i];
            let db = self.hist_dx[(j + 1) * dim + i];
            h00 * xa + h10 * self.h * da + h01 * xb + h11 * self.h * db
        };
        (at(on) - at(reference), at(n + on) - at(n + reference))
    }

    fn input(&self, t: f64) -> f64 {
        let th = (t - self.t0) / self.period;
        self.u0 + (self.u1 - self.u0) * th
    }

    /// The right-hand side `ẋ` with the forces' work space `f`.
    #[inline(always)]
    fn rhs_with<const N: usize>(&self, t: f64, x: &[f64], dx: &mut [f64], f: &mut [f64]) {
        let n = self.dofs::<N>();
        let (x, dx, base) = (&x[..2 * n], &mut dx[..2 * n], &self.base[..n]);
        self.forces::<N>(t, x, f);
        let u = self.input(t);
        dx[..n].copy_from_slice(&x[n..]);
        self.accelerations::<N>(x, f, &mut dx[n..]);
        for i in 0..n {
            dx[n + i] -= base[i] * u;
        }
    }
}

/// The equations seen as an ODE with `N` dofs (`N` = 0: as many as the
/// model has, the generic path).
struct Dofs<'a, const N: usize>(&'a Equations);

impl<const N: usize> OdeSystem for Dofs<'_, N> {
    fn dim(&self) -> usize {
        2 * self.0.dofs::<N>()
    }

    #[inline(always)]
    fn rhs(&self, t: f64, x: &[f64], dx: &mut [f64]) {
        if N == 0 {
            let mut f = self.0.scratch.borrow_mut();
            self.0.rhs_with::<N>(t, x, dx, &mut f);
        } else {
            let mut f = [0.0; N];
            self.0.rhs_with::<N>(t, x, dx, &mut f);
        }
    }
}

/// A fixed-step RK4 stepper: [`Rk4`] (any dimension) or [`Rk4Fixed`].
trait Stepper {
    fn step<S: OdeSystem>(&mut self, sys: &S, t: f64, h: f64, x: &mut [f64]);
    fn start_derivative(&self) -> &[f64];
}

impl Stepper for Rk4 {
    fn step<S: OdeSystem>(&mut self, sys: &S, t: f64, h: f64, x: &mut [f64]) {
        Rk4::step(self, sys, t, h, x);
    }
    fn start_derivative(&self) -> &[f64] {
        Rk4::start_derivative(self)
    }
}

impl<const D: usize> Stepper for Rk4Fixed<D> {
    #[inline(always)]
    fn step<S: OdeSystem>(&mut self, sys: &S, t: f64, h: f64, x: &mut [f64]) {
        let x: &mut [f64; D] = x.try_into().expect("the state has the stepper's dimension");
        Rk4Fixed::step(self, sys, t, h, x);
    }
    fn start_derivative(&self) -> &[f64] {
        Rk4Fixed::start_derivative(self)
    }
}

/// The evaluated force law of a spring whose link stiffness is `k`.
fn law(spring: Spring, k: f64, values: &[f64]) -> Law {
    match spring {
        Spring::Linear => Law::Linear,
        Spring::Hardening {
            alpha,
            d_ref,
            preload,
        } => Law::Hardening(
            Foam::at_operating_point(k, alpha.eval(values), d_ref, preload.eval(values)).cubic(),
        ),
        Spring::Contact { preload } => Law::Contact {
            preload: preload.eval(values),
        },
    }
}

/// Simulates `model` (any elements) from rest with RK4 at `oversample`
/// steps per sample; returns `accel[site][sample]`, the absolute site
/// accelerations `W·M⁻¹·F` at the sample times.
pub fn simulate(
    model: &Model,
    values: &[f64],
    fs_hz: f64,
    input: &[f64],
    oversample: usize,
) -> Result<Vec<Vec<f64>>, SimError> {
    simulate_on(model, values, fs_hz, input, oversample, true)
}

/// [`simulate`], on the fixed-size fast path for models of 1–4 dofs when
/// `fixed`, else on the generic path (the same numbers to the bit).
fn simulate_on(
    model: &Model,
    values: &[f64],
    fs_hz: f64,
    input: &[f64],
    oversample: usize,
    fixed: bool,
) -> Result<Vec<Vec<f64>>, SimError> {
    super::check_input(fs_hz, input)?;
    let mats = super::matrices(model, values)?;
    let minv = mats
        .m
        .clone()
        .try_inverse()
        .ok_or_else(|| SimError::SingularMass(model.name.clone()))?
        .transpose()
        .as_slice()
        .to_vec();
    let n = mats.dofs();
    let period = 1.0 / fs_hz;
    let oversample = oversample.max(1);
    let h = period / oversample as f64;
    let links = model
        .links
        .iter()
        .map(|l| LinkEval {
            a: match l.a {
                Node::Seat => None,
                Node::Dof(a) => Some(a),
            },
            b: l.b,
            k: l.k.eval(values),
            c: l.c.eval(values),
            law: law(l.spring, l.k.eval(values), values),
        })
        .collect();
    let feedbacks = model
        .feedbacks
        .iter()
        .map(|fb| FeedbackEval {
            on: fb.on,
            reference: fb.reference,
            gain: fb.gain.eval(values),
            velocity_gain: fb.velocity_gain.eval(values),
            delay: fb.delay_s.eval(values),
        })
        .collect();
    let heads = model
        .heads
        .iter()
        .map(|h| HeadEval {
            joint: h.joint,
            pitch: h.pitch,
            site: h.site,
            mass: h.mass.eval(values),
            com_forward: h.com_forward.eval(values),
            com_up: h.com_up.eval(values),
            sensor_forward: h.sensor_forward.eval(values),
            sensor_up: h.sensor_up.eval(values),
        })
        .filter(|_| model.has_large_angles())
        .collect();
    let mut eq = Equations {
        n,
        minv,
        heads,
        base: mats.base.iter().copied().collect(),
        w: mats.w.transpose().as_slice().to_vec(),
        links,
        feedbacks,
        u0: 0.0,
        u1: 0.0,
        t0: 0.0,
        period,
        hist_x: Vec::new(),
        hist_dx: Vec::new(),
        h,
        scratch: std::cell::RefCell::new(vec![0.0; n]),
    };
    let run = Run {
        model,
        input,
        oversample,
    };
    match (fixed, n) {
        (true, 1) => run.on::<1, _>(&mut eq, &mut Rk4Fixed::<2>::default()),
        (true, 2) => run.on::<2, _>(&mut eq, &mut Rk4Fixed::<4>::default()),
        (true, 3) => run.on::<3, _>(&mut eq, &mut Rk4Fixed::<6>::default()),
        (true, 4) => run.on::<4, _>(&mut eq, &mut Rk4Fixed::<8>::default()),
        _ => run.on::<0, _>(&mut eq, &mut Rk4::new(2 * n)),
    }
}

/// What one simulation integrates.
struct Run<'a> {
    model: &'a Model,
    input: &'a [f64],
    oversample: usize,
}

impl Run<'_> {
    /// Integrates `eq` (with `N` dofs, 0: any) from rest by `rk`.
    fn on<const N: usize, R: Stepper>(
        &self,
        eq: &mut Equations,
        rk: &mut R,
    ) -> Result<Vec<Vec<f64>>, SimError> {
        let (model, input, oversample) = (self.model, self.input, self.oversample);
        let (n, period, h) = (eq.dofs::<N>(), eq.period, eq.h);
        let keep_history = !model.feedbacks.is_empty();
        let dim = 2 * n;
        let sites = model.sites.len();
        let mut x = vec![0.0; dim];
        let mut f = vec![0.0; n];
        let mut acc = vec![0.0; n];
        let mut dx = vec![0.0; dim];
        let mut out = vec![vec![0.0; input.len()]; sites];
        for (k, &u) in input.iter().enumerate() {
            let t = k as f64 * period;
            eq.forces::<N>(t, &x, &mut f);
            eq.accelerations::<N>(&x, &f, &mut acc);
            let w = &eq.w[..sites * n];
            for (s, o) in out.iter_mut().enumerate() {
                o[k] = (0..n).map(|i| w[s * n + i] * acc[i]).sum();
            }
            for hd in &eq.heads {
                out[hd.site][k] = hd.reading(n, &x, &acc);
            }
            eq.u0 = u;
            eq.u1 = input.get(k + 1).copied().unwrap_or(u);
            eq.t0 = t;
            for i in 0..oversample {
                let ti = t + i as f64 * h;
                rk.step(&Dofs::<N>(eq), ti, h, &mut x);
                if keep_history {
                    // History holds the state at every step start, beginning
                    // with the rest state at t = 0.
                    if eq.hist_x.is_empty() {
                        eq.hist_x.extend(std::iter::repeat_n(0.0, dim));
                        eq.hist_dx.extend_from_slice(rk.start_derivative());
                    }
                    eq.hist_x.extend_from_slice(&x);
                    Dofs::<N>(eq).rhs(ti + h, &x, &mut dx);
                    eq.hist_dx.extend_from_slice(&dx);
                }
            }
            if x.iter().any(|v| !v.is_finite()) {
                return Err(SimError::Diverged {
                    model: model.name.clone(),
                    sample: k,
                });
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::effects::{augment, Effect};
    use crate::model::library::bump_2dof_for_mass;

    /// The fixed-size fast path must give the generic path's numbers to the
    /// bit, for every nonlinear element (hardening and contact springs,
    /// delayed feedback, a rigid head, a third dof); every model here has
    /// 1–4 dofs, so `simulate` takes the fast path for it.
    #[test]
    fn fixed_size_path_gives_the_generic_paths_numbers_to_the_bit() {
        let fs = 500.0;
        let u: Vec<f64> = (0..400)
            .map(|k| {
                let t = k as f64 / fs;
                12.0 * (2.0 * std::f64::consts::PI * 4.0 * t).sin()
                    * (-(t - 0.3).powi(2) / 0.01).exp()
            })
            .collect();
        let effects = [
            Effect::SeatNonlinearity,
            Effect::SeatSeparation,
            Effect::MuscleReflex,
            Effect::HeadRotation,
            Effect::TrunkFlexibility,
        ];
        let mut dofs = Vec::new();
        for effect in effects {
            let mut m = augment(&bump_2dof_for_mass(80.0), effect).unwrap();
            if effect == Effect::SeatNonlinearity {
                m.set_param("seat_alpha", 30.0).unwrap();
            }
            let v = m.values();
            let fast = simulate_on(&m, &v, fs, &u, 8, true).unwrap();
            let generic = simulate_on(&m, &v, fs, &u, 8, false).unwrap();
            let peak = generic.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
            assert!(peak > 1.0, "{effect}: the input must excite the model");
            for (a, b) in fast.iter().flatten().zip(generic.iter().flatten()) {
                assert_eq!(a.to_bits(), b.to_bits(), "{effect}: {a} vs {b}");
            }
            dofs.push(super::super::matrices(&m, &v).unwrap().dofs());
        }
        assert!(dofs.iter().all(|&n| (1..=4).contains(&n)), "dofs {dofs:?}");
    }
}
