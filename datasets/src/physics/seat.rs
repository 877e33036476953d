//! The seat–pelvis interface (cushion foam and buttock tissue) in the
//! independent physics: a foam law in the TOTAL compression `d` (static
//! compression under the weight carried plus the dynamic part), a viscous
//! damper, and optionally a contact that cannot pull.
//!
//! Foam law (EFFECTS.md, `seat-nonlinearity`): `F = k·d·(1 + α·(d/d_ref)²)`.
//! Because `d` is the total compression, the force about the static operating
//! point `d₀` is `F(d₀ + δ) − F(d₀) = k_t·δ + (3kα·d₀/d_ref²)·δ² + (kα/d_ref²)·δ³`
//! with the tangent `k_t = k·(1 + 3α·(d₀/d_ref)²)`: the quadratic term makes
//! compression stiffer than extension, so the response is asymmetric.

/// Reference compression of the foam law, m (10 mm: the order of the
/// dynamic cushion compression at a speed bump; EFFECTS.md leaves it to the model).
pub const D_REF_M: f64 = 0.010;

/// The foam's force–compression law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Foam {
    /// Linear coefficient `k`, N/m.
    pub k: f64,
    /// Hardening `α` (0: linear).
    pub alpha: f64,
    /// Reference compression `d_ref`, m.
    pub d_ref: f64,
}

impl Foam {
    /// Force at total compression `d` (negative `d`: extension, the law is odd).
    pub fn force(&self, d: f64) -> f64 {
        let u = d / self.d_ref;
        self.k * d * (1.0 + self.alpha * u * u)
    }

    /// Tangent stiffness `dF/dd` at `d`.
    pub fn tangent(&self, d: f64) -> f64 {
        let u = d / self.d_ref;
        self.k * (1.0 + 3.0 * self.alpha * u * u)
    }

    /// The compression that carries `load_n` (≥ 0): the law is increasing for
    /// `α ≥ 0`, and `F(d) ≥ k·d`, so the root lies in `[0, load/k]`; bisection
    /// to the last bit.
    pub fn compression_under(&self, load_n: f64) -> f64 {
        bisect(0.0, load_n / self.k, |d| self.force(d) - load_n)
    }

    /// The foam whose tangent stiffness under `load_n` is `tangent`: the
    /// static compression `d₀ = u·d_ref` solves
    /// `u(1 + αu²)/(1 + 3αu²) = load / (tangent·d_ref)`, whose left side is
    /// increasing (its derivative is `(1 + 3α²u⁴)/(1 + 3αu²)²`) and exceeds
    /// `u/3`, so the root lies in `[0, 3·load/(tangent·d_ref)]`.
    pub fn with_tangent_under(tangent: f64, alpha: f64, d_ref: f64, load_n: f64) -> Self {
        let r = load_n / (tangent * d_ref);
        let u = bisect(0.0, 3.0 * r, |u| {
            u * (1.0 + alpha * u * u) / (1.0 + 3.0 * alpha * u * u) - r
        });
        Self {
            k: tangent / (1.0 + 3.0 * alpha * u * u),
            alpha,
            d_ref,
        }
    }
}

/// The root of the increasing `f` in `[lo, hi]` (`f(lo) ≤ 0 ≤ f(hi)`), to
/// the last representable bit.
fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The whole interface: foam, damper, and whether it can pull.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interface {
    /// The foam.
    pub foam: Foam,
    /// Viscous damping, N·s/m.
    pub damping: f64,
    /// `true`: a contact that cannot pull (`seat-separation`); the pelvis
    /// leaves the cushion when the total force would be tensile, and no
    /// force acts while the cushion is not compressed (`d ≤ 0`).
    pub unilateral: bool,
}

impl Interface {
    /// Force pushing the pelvis up, at compression `d` and compression rate `d_rate`.
    pub fn force(&self, d: f64, d_rate: f64) -> f64 {
        let f = self.foam.force(d) + self.damping * d_rate;
        if self.unilateral {
            if d <= 0.0 {
                0.0
            } else {
                f.max(0.0)
            }
        } else {
            f
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compression_under_a_load_carries_it() {
        let f = Foam {
            k: 2_000.0,
            alpha: 1.0,
            d_ref: D_REF_M,
        };
        let d = f.compression_under(520.0);
        assert!((f.force(d) - 520.0).abs() < 1e-9);
    }

    #[test]
    fn the_foam_of_a_tangent_has_that_tangent_under_its_load() {
        for alpha in [0.0, 0.3, 1.0, 4.0] {
            let f = Foam::with_tangent_under(48_000.0, alpha, D_REF_M, 520.0);
            let d = f.compression_under(520.0);
            assert!((f.tangent(d) / 48_000.0 - 1.0).abs() < 1e-9, "α {alpha}");
        }
    }

    #[test]
    fn a_unilateral_contact_never_pulls() {
        let s = Interface {
            foam: Foam {
                k: 48_000.0,
                alpha: 0.0,
                d_ref: D_REF_M,
            },
            damping: 1_500.0,
            unilateral: true,
        };
        assert_eq!(s.force(-0.001, 0.0), 0.0);
        assert_eq!(s.force(0.002, -1.0), 0.0);
        assert!(s.force(0.002, 0.0) > 0.0);
    }
}
