//! A fixed-step classical Runge–Kutta integrator for any ODE system.
//!
//! Hand-written rather than taken from `ode_solvers`: the occupant and
//! vehicle models need a fixed step aligned with the samples of a measured
//! input (so the piecewise-linear input is smooth inside every step) and
//! access to the stage derivatives for the delay history; adaptive
//! steppers give neither. `ode_solvers`' Dopri5 serves as the independent
//! tight-tolerance reference in the tests instead.

/// An ODE `ẋ = f(t, x)`.
pub trait OdeSystem {
    /// Dimension of the state.
    fn dim(&self) -> usize;
    /// Writes `f(t, x)` into `dx`.
    fn rhs(&self, t: f64, x: &[f64], dx: &mut [f64]);
}

/// Work space of the fourth-order Runge–Kutta method (order 4, global error
/// O(h⁴) for smooth right-hand sides).
#[derive(Clone, Debug)]
pub struct Rk4 {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl Rk4 {
    /// Work space for systems of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Rk4 {
            k: std::array::from_fn(|_| vec![0.0; dim]),
            tmp: vec![0.0; dim],
        }
    }

    /// Advances `x` from `t` to `t + h`.
    pub fn step<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, h: f64, x: &mut [f64]) {
        let [k1, k2, k3, k4] = &mut self.k;
        step_with(sys, t, h, x, [k1, k2, k3, k4], &mut self.tmp);
    }

    /// `f(t, x)` at the start of the last step.
    pub fn start_derivative(&self) -> &[f64] {
        &self.k[0]
    }
}

/// [`Rk4`] with its work space on the stack for systems of dimension `D`
/// known at compile time (the small occupant models: the loops unroll and
/// the stages stay in registers). The same arithmetic in the same order as
/// [`Rk4`], so the same numbers to the bit.
#[derive(Clone, Debug)]
pub struct Rk4Fixed<const D: usize> {
    k: [[f64; D]; 4],
    tmp: [f64; D],
}

impl<const D: usize> Default for Rk4Fixed<D> {
    fn default() -> Self {
        Rk4Fixed {
            k: [[0.0; D]; 4],
            tmp: [0.0; D],
        }
    }
}

impl<const D: usize> Rk4Fixed<D> {
    /// Advances `x` (of length `D`) from `t` to `t + h`.
    pub fn step<S: OdeSystem + ?Sized>(&mut self, sys: &S, t: f64, h: f64, x: &mut [f64; D]) {
        let [k1, k2, k3, k4] = &mut self.k;
        step_with(sys, t, h, x, [k1, k2, k3, k4], &mut self.tmp);
    }

    /// `f(t, x)` at the start of the last step.
    pub fn start_derivative(&self) -> &[f64] {
        &self.k[0]
    }
}

/// One RK4 step with the stage derivatives `k` and the stage state `tmp`
/// (each as long as `x`); inlined so that fixed-size callers unroll it.
#[inline(always)]
fn step_with<S: OdeSystem + ?Sized>(
    sys: &S,
    t: f64,
    h: f64,
    x: &mut [f64],
    k: [&mut [f64]; 4],
    tmp: &mut [f64],
) {
    let [k1, k2, k3, k4] = k;
    let d = x.len();
    let (k1, k2, k3, k4, tmp) = (
        &mut k1[..d],
        &mut k2[..d],
        &mut k3[..d],
        &mut k4[..d],
        &mut tmp[..d],
    );
    sys.rhs(t, x, k1);
    for i in 0..d {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    sys.rhs(t + 0.5 * h, tmp, k2);
    for i in 0..d {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    sys.rhs(t + 0.5 * h, tmp, k3);
    for i in 0..d {
        tmp[i] = x[i] + h * k3[i];
    }
    sys.rhs(t + h, tmp, k4);
    for i in 0..d {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = −x: the error at t = 1 must fall 16× when h halves.
    struct Decay;
    impl OdeSystem for Decay {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, x: &[f64], dx: &mut [f64]) {
            dx[0] = -x[0];
        }
    }

    fn error(steps: usize) -> f64 {
        let mut rk = Rk4::new(1);
        let mut x = [1.0];
        let h = 1.0 / steps as f64;
        for i in 0..steps {
            rk.step(&Decay, i as f64 * h, h, &mut x);
        }
        (x[0] - (-1.0f64).exp()).abs()
    }

    #[test]
    fn fourth_order() {
        let ratio = error(40) / error(80);
        assert!((ratio - 16.0).abs() < 0.5, "ratio {ratio}");
    }
}
