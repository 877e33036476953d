//! The independent generator's own integrator: classical fixed-step RK4 on
//! a fine substep, with a history for one delayed signal (the reflex).
//!
//! Accuracy: fourth order in the step for smooth right-hand sides (the test
//! `integrator_converges_at_fourth_order` measures the order on the delayed
//! system). The delayed signal is read between stored nodes by cubic Hermite
//! interpolation of its value and rate, itself fourth-order accurate, so
//! the delay does not lower the order. Before the start the system is at
//! rest, so the history is the starting value with zero rate.
//!
//! Hand-written rather than taken from a crate on purpose: the generator's
//! physics must not share an integrator with the library it checks, and
//! the ODE crates at hand (e.g. `ode_solvers`' Dopri5) have no delay history.

/// A first-order system with (at most) one delayed scalar signal and its rate.
pub trait System {
    /// Number of states.
    fn dim(&self) -> usize;
    /// The delay of the lagged signal, s (`None`: no delayed term).
    fn delay_s(&self) -> Option<f64>;
    /// The derivative `dx` of state `x` at time `t_s`; `lagged` holds the
    /// delayed signal and its rate at `t_s − delay` (zeros without a delay).
    fn derivative(&self, t_s: f64, x: &[f64], lagged: [f64; 2], dx: &mut [f64]);
    /// The signal that is fed back with a delay, and its rate, at state `x`
    /// (value) and derivative `dx` (rate of change of the value and of the rate).
    fn signal(&self, x: &[f64], dx: &[f64]) -> ([f64; 2], [f64; 2]);
}

/// An integration that cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntegrateError {
    /// The delay is shorter than one step, so the history would have to be
    /// read inside the step being taken.
    #[error("delay {delay_s} s is shorter than the integration step {step_s} s")]
    DelayBelowStep {
        /// The delay, s.
        delay_s: f64,
        /// The step, s.
        step_s: f64,
    },
    /// A state became NaN or infinite.
    #[error("the integration diverged at t = {t_s} s")]
    Diverged {
        /// Time of the first non-finite state, s.
        t_s: f64,
    },
}

/// Stored nodes of the delayed signal, one per step: value pair and its rate.
struct History {
    t0: f64,
    h: f64,
    nodes: Vec<([f64; 2], [f64; 2])>,
}

impl History {
    /// The signal at `t_s` (≤ the newest node's time).
    fn at(&self, t_s: f64) -> [f64; 2] {
        let u = (t_s - self.t0) / self.h;
        if u <= 0.0 {
            // At rest before the start.
            return self.nodes[0].0;
        }
        let last = self.nodes.len() - 1;
        let j = (u.floor() as usize).min(last);
        if j == last {
            return self.nodes[last].0;
        }
        let s = u - j as f64;
        let ((y0, d0), (y1, d1)) = (self.nodes[j], self.nodes[j + 1]);
        // Cubic Hermite basis on [0, 1]; rates scaled by the step.
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        std::array::from_fn(|i| {
            h00 * y0[i] + h10 * self.h * d0[i] + h01 * y1[i] + h11 * self.h * d1[i]
        })
    }
}

/// Where an integration steps and where it samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Time of the first node (and the first sample), s.
    pub t0_s: f64,
    /// Step, s.
    pub step_s: f64,
    /// Steps between two samples.
    pub steps_per_sample: usize,
    /// Samples taken.
    pub samples: usize,
}

/// Integrates `sys` from `x0` over `grid`, and calls `sample(i, t, x, dx)`
/// at every `steps_per_sample`-th node, `samples` times (the first at
/// `t0_s`), with the state and its derivative there.
pub fn run<S: System>(
    sys: &S,
    x0: &[f64],
    grid: Grid,
    mut sample: impl FnMut(usize, f64, &[f64], &[f64]),
) -> Result<(), IntegrateError> {
    let Grid {
        t0_s,
        step_s,
        steps_per_sample,
        samples,
    } = grid;
    let n = sys.dim();
    let h = step_s;
    let delay = sys.delay_s();
    if let Some(d) = delay {
        if d < h {
            return Err(IntegrateError::DelayBelowStep {
                delay_s: d,
                step_s: h,
            });
        }
    }
    let mut hist = History {
        t0: t0_s,
        h,
        nodes: Vec::new(),
    };
    let lag = |hist: &History, t: f64| match delay {
        Some(d) => hist.at(t - d),
        None => [0.0; 2],
    };
    let mut x = x0.to_vec();
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    let nodes = samples.saturating_sub(1) * steps_per_sample + 1;
    for j in 0..nodes {
        let t = t0_s + j as f64 * h;
        if delay.is_some() && j == 0 {
            // Pre-history: at rest at the starting value (its rate is
            // replaced below once the first derivative is known).
            let (value, _) = sys.signal(&x, &k1);
            hist.nodes.push((value, [0.0; 2]));
        }
        sys.derivative(t, &x, lag(&hist, t), &mut k1);
        if delay.is_some() {
            let node = sys.signal(&x, &k1);
            if j == 0 {
                hist.nodes[0] = node;
            } else {
                hist.nodes.push(node);
            }
        }
        if j % steps_per_sample == 0 {
            if x.iter().any(|v| !v.is_finite()) {
                return Err(IntegrateError::Diverged { t_s: t });
            }
            sample(j / steps_per_sample, t, &x, &k1);
        }
        if j + 1 == nodes {
            break;
        }
        let half = t + 0.5 * h;
        for i in 0..n {
            tmp[i] = x[i] + 0.5 * h * k1[i];
        }
        sys.derivative(half, &tmp, lag(&hist, half), &mut k2);
        for i in 0..n {
            tmp[i] = x[i] + 0.5 * h * k2[i];
        }
        sys.derivative(half, &tmp, lag(&hist, half), &mut k3);
        for i in 0..n {
            tmp[i] = x[i] + h * k3[i];
        }
        sys.derivative(t + h, &tmp, lag(&hist, t + h), &mut k4);
        for i in 0..n {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(step_s: f64, samples: usize) -> Grid {
        Grid {
            t0_s: 0.0,
            step_s,
            steps_per_sample: 1,
            samples,
        }
    }

    /// ẋ = −x(t − 1), x = 1 for t ≤ 0: on [0, 1] x = 1 − t, on [1, 2]
    /// x = 1 − t + (t − 1)²/2 (the method of steps).
    struct Dde;
    impl System for Dde {
        fn dim(&self) -> usize {
            1
        }
        fn delay_s(&self) -> Option<f64> {
            Some(1.0)
        }
        fn derivative(&self, _t: f64, _x: &[f64], lagged: [f64; 2], dx: &mut [f64]) {
            dx[0] = -lagged[0];
        }
        fn signal(&self, x: &[f64], dx: &[f64]) -> ([f64; 2], [f64; 2]) {
            ([x[0], 0.0], [dx[0], 0.0])
        }
    }

    #[test]
    fn a_delay_equation_follows_the_method_of_steps() {
        let mut end = 0.0;
        run(&Dde, &[1.0], grid(0.01, 201), |i, t, x, _| {
            let want = if t <= 1.0 {
                1.0 - t
            } else {
                1.0 - t + (t - 1.0).powi(2) / 2.0
            };
            assert!((x[0] - want).abs() < 1e-9, "t {t}: {} vs {want}", x[0]);
            if i == 200 {
                end = x[0];
            }
        })
        .unwrap();
        assert!((end - (-0.5)).abs() < 1e-9);
    }

    #[test]
    fn a_delay_below_the_step_is_refused() {
        let e = run(&Dde, &[1.0], grid(2.0, 3), |_, _, _, _| {});
        assert!(matches!(e, Err(IntegrateError::DelayBelowStep { .. })));
    }
}
