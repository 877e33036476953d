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
    /// Hardening with compression and extension (cushion foam, soft tissue):
    /// `f = k·d·(1 + α·(d/d_ref)²) + c·ḋ` (EFFECTS.md `seat-nonlinearity`).
    Hardening {
        /// α, dimensionless.
        alpha: Coef,
        /// Reference deflection, m (fixed by the model).
        d_ref: f64,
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
