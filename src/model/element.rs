//! The building blocks of a [`Model`](super::Model).

/// A number of the model: a constant or a named parameter (by index).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Coef {
    /// A fixed number that is not a parameter (a unit lever, a sign).
    Const(f64),
    /// The parameter with this index in [`Model::params`](super::Model::params).
    Param(usize),
    /// A share of a parameter: `values[of] · values[fraction]`, or
    /// `values[of] · (1 − values[fraction])` with `complement` (a mass split
    /// whose fraction is fitted while the total stays fixed).
    Share {
        /// The total (a parameter index).
        of: usize,
        /// The fraction in [0, 1] (a parameter index).
        fraction: usize,
        /// Take `1 − fraction` instead.
        complement: bool,
    },
}

impl Coef {
    /// The coefficient's value for the parameter vector `values`.
    #[inline]
    pub fn eval(self, values: &[f64]) -> f64 {
        match self {
            Coef::Const(v) => v,
            Coef::Param(i) => values[i],
            Coef::Share {
                of,
                fraction,
                complement,
            } => {
                let f = values[fraction];
                values[of] * if complement { 1.0 - f } else { f }
            }
        }
    }
}

/// A named number of a model.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Name, unique in the model (`k1`, `c_neck`, `m_head`, ...).
    pub name: String,
    /// Current value in SI units.
    pub value: f64,
    /// Unit, for reports (`N/m`, `N·s/m`, `kg`, ...).
    pub unit: String,
    /// Whether a fit varies it by default.
    pub free: bool,
}

/// What a degree of freedom measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DofKind {
    /// Vertical translation, m (moves with the seat in relative coordinates).
    Translation,
    /// Rotation, rad (unaffected by the seat's vertical motion).
    Rotation,
}

/// One degree of freedom.
#[derive(Clone, Debug, PartialEq)]
pub struct Dof {
    /// Name (`trunk`, `head`, `head_pitch`, ...).
    pub name: String,
    /// Translation or rotation.
    pub kind: DofKind,
    /// Mass (kg) or moment of inertia (kg·m²): the diagonal of M.
    pub inertia: Coef,
}

/// One end of a link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Node {
    /// The seat (the base whose acceleration is measured).
    Seat,
    /// A degree of freedom by index.
    Dof(usize),
}

/// The force law of a link's spring. The link's deflection is
/// `d = y_b − y_a` (extension positive), its force on `b` is `−f` and on `a`
/// is `+f`, with `f = spring(d) + c·ḋ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spring {
    /// `f = k·d + c·ḋ`.
    Linear,
    /// Hardening foam working about the static compression under the load
    /// it carries (cushion foam, soft tissue; EFFECTS.md `seat-nonlinearity`):
    /// the foam law `F(D) = k_f·D·(1 + α·(D/d_ref)²)` in the total
    /// compression `D = d₀ − d`, with `d₀` the static compression that
    /// carries `preload` (`F(d₀) = preload`). The link's `k` is the tangent
    /// stiffness at that operating point, `k = k_f·(1 + 3α·(d₀/d_ref)²)`
    /// (what a linear fit sees), and the dynamic force is
    /// `f = F(d₀) − F(d₀ − d) + c·ḋ = k_f·d·(1 + α·(3d₀² − 3d₀·d + d²)/d_ref²) + c·ḋ`:
    /// compression (d < 0) stiffer than extension. With zero preload it
    /// hardens symmetrically, `f = k·d·(1 + α·(d/d_ref)²) + c·ḋ`; with α = 0
    /// it is linear. See [`Foam`].
    Hardening {
        /// α, dimensionless.
        alpha: Coef,
        /// Reference deflection, m (fixed by the model).
        d_ref: f64,
        /// Static compressive force carried by the link, N (the weight above it).
        preload: Coef,
    },
    /// Unilateral contact that cannot pull: the total (static + dynamic)
    /// force stays compressive, so the dynamic force is capped at the static
    /// preload: `f = min(k·d + c·ḋ, preload)` (EFFECTS.md `seat-separation`).
    Contact {
        /// Static compressive force carried by the link, N (the weight above it).
        preload: Coef,
    },
}

/// A spring–damper between `a` and degree of freedom `b`.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// First end (the seat or a degree of freedom).
    pub a: Node,
    /// Second end.
    pub b: usize,
    /// Stiffness, N/m (or N·m/rad between rotations).
    pub k: Coef,
    /// Damping, N·s/m (or N·m·s/rad).
    pub c: Coef,
    /// Force law of the spring.
    pub spring: Spring,
}

/// A symmetric off-diagonal entry of the mass matrix, `M[a][b] = M[b][a]`.
#[derive(Clone, Debug, PartialEq)]
pub struct MassCoupling {
    /// First degree of freedom.
    pub a: usize,
    /// Second degree of freedom.
    pub b: usize,
    /// The entry, kg·m (translation–rotation) or kg.
    pub value: Coef,
}

/// An active force between two degrees of freedom that reacts to their
/// relative motion after a delay (EFFECTS.md `muscle-reflex`): the force on
/// `on` is `−(gain·Δy(t−τ) + velocity_gain·Δẏ(t−τ))` with `Δy = y_on − y_reference`,
/// and the opposite force acts on `reference`.
#[derive(Clone, Debug, PartialEq)]
pub struct DelayedFeedback {
    /// The degree of freedom pushed back.
    pub on: usize,
    /// The degree of freedom the motion is measured against.
    pub reference: usize,
    /// Displacement gain, N/m.
    pub gain: Coef,
    /// Velocity gain, N·s/m.
    pub velocity_gain: Coef,
    /// Delay τ, s.
    pub delay_s: Coef,
}

/// A body site: a sensor there reads `Σ w·(absolute acceleration of dof)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Site {
    /// Site name as in the dataset channels (`head`, `trunk`, ...).
    pub name: String,
    /// (degree of freedom, weight) pairs.
    pub terms: Vec<(usize, Coef)>,
}

/// The hardening foam of [`Spring::Hardening`] at its operating point: the
/// foam coefficient and static compression that give tangent stiffness
/// `tangent` under the load `preload`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Foam {
    /// Linear coefficient `k_f` of the foam law, N/m.
    pub k_f: f64,
    /// Hardening α.
    pub alpha: f64,
    /// Reference deflection, m.
    pub d_ref: f64,
    /// Static compression `d₀`, m.
    pub d0: f64,
}

impl Foam {
    /// The foam with tangent stiffness `tangent` (> 0) at the compression
    /// that carries `preload` (≥ 0), for `alpha` ≥ 0.
    ///
    /// With `u = d₀/d_ref` and `r = preload/(tangent·d_ref)` the two
    /// conditions `k_f·d₀·(1 + αu²) = preload` and `k_f·(1 + 3αu²) = tangent`
    /// leave the cubic `αu³ − 3αr·u² + u − r = 0`. Its left side over
    /// `1 + 3αu²` is increasing in `u`, so it has one real root; with
    /// `u = r + t` it is the depressed cubic `t³ + p·t + q = 0`,
    /// `p = 1/α − 3r²`, `q = −2r³`, solved by the hyperbolic form of
    /// Cardano's formula (stable for either sign of `p`), then one Newton
    /// step. Hand-written: a closed form of a few lines.
    pub fn at_operating_point(tangent: f64, alpha: f64, d_ref: f64, preload: f64) -> Foam {
        let r = preload / (tangent * d_ref);
        let u = if alpha <= 0.0 || r <= 0.0 {
            r.max(0.0)
        } else {
            let p = 1.0 / alpha - 3.0 * r * r;
            let q = -2.0 * r * r * r;
            let t = if p > 0.0 {
                let s = (p / 3.0).sqrt();
                -2.0 * s * ((1.5 * q / (p * s)).asinh() / 3.0).sinh()
            } else if p < 0.0 {
                let s = (-p / 3.0).sqrt();
                2.0 * s * ((-1.5 * q / (-p * s)).acosh() / 3.0).cosh()
            } else {
                (-q).cbrt()
            };
            let u = r + t;
            let g = alpha * u * u * u - 3.0 * alpha * r * u * u + u - r;
            let dg = 3.0 * alpha * u * u - 6.0 * alpha * r * u + 1.0;
            if dg != 0.0 {
                u - g / dg
            } else {
                u
            }
        };
        Foam {
            k_f: tangent / (1.0 + 3.0 * alpha * u * u),
            alpha,
            d_ref,
            d0: u * d_ref,
        }
    }

    /// The dynamic spring force at link deflection `d` (extension positive):
    /// `F(d₀) − F(d₀ − d)`; see [`Foam::cubic`].
    pub fn force(&self, d: f64) -> f64 {
        self.cubic().force(d)
    }

    /// [`Foam::force`] as the cubic `d·(a₀ + a₁·d + a₂·d²)` in the deflection,
    /// expanded about `d₀` so that small `d` loses no digits: `a₀ = k_f·(1 +
    /// 3α·d₀²/d_ref²)` (the tangent), `a₁ = −3·k_f·α·d₀/d_ref²`, `a₂ =
    /// k_f·α/d_ref²`. Its coefficients are computed once per parameter set,
    /// so a simulation step divides by nothing.
    pub fn cubic(&self) -> FoamCubic {
        let a2 = self.k_f * self.alpha / (self.d_ref * self.d_ref);
        FoamCubic {
            a: [
                self.k_f + 3.0 * a2 * self.d0 * self.d0,
                -3.0 * a2 * self.d0,
                a2,
            ],
        }
    }
}

/// A [`Foam`]'s dynamic force as a cubic in the deflection ([`Foam::cubic`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FoamCubic {
    /// `a₀, a₁, a₂` of `d·(a₀ + a₁·d + a₂·d²)`.
    pub a: [f64; 3],
}

impl FoamCubic {
    /// The force at deflection `d`.
    #[inline]
    pub fn force(&self, d: f64) -> f64 {
        let [a0, a1, a2] = self.a;
        d * (a0 + d * (a1 + d * a2))
    }
}

/// A rigid head pitching on the neck joint (EFFECTS.md `head-rotation`),
/// its centre of mass and its sensor offset from the joint. Pitch `φ` is
/// positive backward (chin up), so that a point forward of the joint rises.
///
/// In the rest posture the centre of mass lies `com_forward` forward and
/// `com_up` above the joint; at pitch `φ` it is at `X = e_f·cos φ − e_u·sin φ`
/// forward and `U = e_u·cos φ + e_f·sin φ` up. With head mass `m`, the joint
/// height `z` and the pitch dof's own inertia `J` (about the centre of mass),
/// Lagrange's equations of the joint sliding vertically are
///
/// - `m·z̈ + m·X·φ̈ = F_z + m·U·φ̇²` (centripetal term),
/// - `m·X·z̈ + (J + m·(e_f² + e_u²))·φ̈ = T − m·g·(X − e_f + e_u·φ)`,
///
/// where `F_z` is the dynamic neck force and `T = −k·φ − c·φ̇` the pitch
/// link's torque with `k` the stiffness linearised about rest (the spring
/// less gravity's moment `m·g·e_u`; the spring's free angle holds the head
/// at `φ = 0` against gravity). The sensor `sensor_forward` forward and
/// `sensor_up` above the joint reads the specific force along its own
/// pitched axis less the static `g`:
/// `−a_x·sin φ + (a_z + g)·cos φ − g`, with `a_x`, `a_z` its absolute
/// accelerations. Linearised about rest this is the mass coupling `m·e_f`,
/// the inertia about the joint and the site term `sensor_forward·φ̈`
/// (what [`Matrices`](super::Matrices) holds); with `large_angle` = 1 the
/// simulation keeps the full terms (`crate::sim`, RK4).
#[derive(Clone, Debug, PartialEq)]
pub struct RigidHead {
    /// The neck joint's vertical translation (the head dof).
    pub joint: usize,
    /// The pitch rotation dof.
    pub pitch: usize,
    /// The head sensor's site (index in the model's sites).
    pub site: usize,
    /// Head mass, kg.
    pub mass: Coef,
    /// Centre of mass forward of the joint at rest, m.
    pub com_forward: Coef,
    /// Centre of mass above the joint at rest, m.
    pub com_up: Coef,
    /// Sensor forward of the joint at rest, m (the lever of the site term).
    pub sensor_forward: Coef,
    /// Sensor above the joint at rest, m.
    pub sensor_up: Coef,
    /// 1: the large-angle equations; 0: linearised about rest.
    pub large_angle: Coef,
}
