//! Lumped vertical occupant models: one generic representation for every
//! model of the source documents (seeds 000, 002, 003) and for the effect
//! augmentations of `shared/EFFECTS.md`.
//!
//! A [`Model`] is a set of degrees of freedom (vertical translations, or
//! rotations for effects such as head pitch), spring–damper [`Link`]s between
//! two degrees of freedom or between one and the seat, optional delayed
//! feedback forces, and a map from degrees of freedom to body sites. Every
//! number is a named [`Param`] that a fit may free or fix.
//!
//! Coordinates are relative to the seat (`y = z − z_seat` for translations),
//! so the measured seat acceleration enters as a base excitation and the
//! absolute acceleration of every site follows from the internal forces
//! alone: `M (ÿ + 1·z̈_seat) = F(y, ẏ)`.

pub mod anthropometry;
pub mod effects;
mod element;
pub mod library;
mod matrices;
pub mod modes;

pub use element::{
    Coef, DelayedFeedback, Dof, DofKind, Foam, FoamCubic, Link, MassCoupling, Node, Param,
    RigidHead, Site, Spring,
};
pub use matrices::{FixedMatrices, Matrices, SiteResponse, StateSpace};
pub use modes::{Mode, Modes, TransmissibilityPeak};

use thiserror::Error;

/// Errors from building or changing a model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A parameter name that the model does not have.
    #[error("model `{model}` has no parameter `{name}` (it has: {known})")]
    UnknownParam {
        /// The model's name.
        model: String,
        /// The name asked for.
        name: String,
        /// The model's parameter names, comma-separated.
        known: String,
    },
    /// A body site that the model does not have.
    #[error("model `{model}` has no body site `{name}` (it has: {known})")]
    UnknownSite {
        /// The model's name.
        model: String,
        /// The site asked for.
        name: String,
        /// The model's site names, comma-separated.
        known: String,
    },
    /// A model name that the library does not know.
    #[error("unknown model `{0}` (known: {known})", known = library::NAMES.join(", "))]
    UnknownModel(String),
    /// A parameter value outside what the physics allows.
    #[error("parameter `{name}` = {value} of model `{model}`: {expected}")]
    BadValue {
        /// The model's name.
        model: String,
        /// The parameter's name.
        name: String,
        /// The offending value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// A parameter vector of the wrong length.
    #[error("model `{model}` has {expected} parameters, {got} values were given")]
    WrongLength {
        /// The model's name.
        model: String,
        /// Number of parameters of the model.
        expected: usize,
        /// Number of values given.
        got: usize,
    },
    /// An effect that cannot be added to this model.
    #[error("effect `{effect}` cannot be added to model `{model}`: {why}")]
    Augment {
        /// The effect's canonical name.
        effect: &'static str,
        /// The base model's name.
        model: String,
        /// Why not.
        why: String,
    },
}

/// A lumped vertical occupant model with named parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Short name, as used on the command line (`bump-2dof`, ...).
    pub name: String,
    /// Where the structure and the published values come from.
    pub citation: String,
    /// Every number of the model.
    pub params: Vec<Param>,
    /// Degrees of freedom, in state order.
    pub dofs: Vec<Dof>,
    /// Off-diagonal mass-matrix entries (inertial coupling).
    pub couplings: Vec<MassCoupling>,
    /// Spring–damper links.
    pub links: Vec<Link>,
    /// Delayed feedback forces (active muscles).
    pub feedbacks: Vec<DelayedFeedback>,
    /// Rigid heads pitching on their neck joint (their large-angle terms).
    pub heads: Vec<RigidHead>,
    /// Body sites: which combination of degree-of-freedom accelerations a
    /// sensor there reads.
    pub sites: Vec<Site>,
}

impl Model {
    /// Starts an empty model.
    pub fn new(name: &str, citation: &str) -> Self {
        Model {
            name: name.to_string(),
            citation: citation.to_string(),
            params: Vec::new(),
            dofs: Vec::new(),
            couplings: Vec::new(),
            links: Vec::new(),
            feedbacks: Vec::new(),
            heads: Vec::new(),
            sites: Vec::new(),
        }
    }

    /// Adds a parameter and returns a coefficient referring to it.
    pub fn add_param(&mut self, name: &str, value: f64, unit: &str, free: bool) -> Coef {
        self.params.push(Param {
            name: name.to_string(),
            value,
            unit: unit.to_string(),
            free,
        });
        Coef::Param(self.params.len() - 1)
    }

    /// Adds a degree of freedom whose inertia is the parameter `inertia`.
    pub fn add_dof(&mut self, name: &str, kind: DofKind, inertia: Coef) -> usize {
        self.dofs.push(Dof {
            name: name.to_string(),
            kind,
            inertia,
        });
        self.dofs.len() - 1
    }

    /// Adds a linear spring–damper link from `a` to degree of freedom `b`.
    pub fn add_link(&mut self, a: Node, b: usize, k: Coef, c: Coef) -> usize {
        self.links.push(Link {
            a,
            b,
            k,
            c,
            spring: Spring::Linear,
        });
        self.links.len() - 1
    }

    /// Adds a body site read by degree of freedom `dof` alone.
    pub fn add_site(&mut self, name: &str, dof: usize) {
        self.sites.push(Site {
            name: name.to_string(),
            terms: vec![(dof, Coef::Const(1.0))],
        });
    }

    /// Index of the parameter called `name`.
    pub fn param_index(&self, name: &str) -> Result<usize, ModelError> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| ModelError::UnknownParam {
                model: self.name.clone(),
                name: name.to_string(),
                known: self.param_names().join(", "),
            })
    }

    /// Value of the parameter called `name`, if the model has one.
    pub fn param(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|p| p.name == name).map(|p| p.value)
    }

    /// Sets the parameter called `name`.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), ModelError> {
        let i = self.param_index(name)?;
        self.params[i].value = value;
        Ok(())
    }

    /// Marks the parameter called `name` as free (fitted) or fixed.
    pub fn set_free(&mut self, name: &str, free: bool) -> Result<(), ModelError> {
        let i = self.param_index(name)?;
        self.params[i].free = free;
        Ok(())
    }

    /// Parameter names in order.
    pub fn param_names(&self) -> Vec<&str> {
        self.params.iter().map(|p| p.name.as_str()).collect()
    }

    /// Current parameter values in order.
    pub fn values(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.value).collect()
    }

    /// Indices of the free parameters.
    pub fn free_indices(&self) -> Vec<usize> {
        (0..self.params.len())
            .filter(|&i| self.params[i].free)
            .collect()
    }

    /// Site names in order.
    pub fn site_names(&self) -> Vec<&str> {
        self.sites.iter().map(|s| s.name.as_str()).collect()
    }

    /// Index of the body site called `name`.
    pub fn site_index(&self, name: &str) -> Result<usize, ModelError> {
        self.sites
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| ModelError::UnknownSite {
                model: self.name.clone(),
                name: name.to_string(),
                known: self.site_names().join(", "),
            })
    }

    /// Index of the degree of freedom called `name`.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.dofs.iter().position(|d| d.name == name)
    }

    /// Whether every element is linear (then the model has an exact
    /// state-space discretisation).
    pub fn is_linear(&self) -> bool {
        self.feedbacks.is_empty() && self.has_linear_links() && !self.has_large_angles()
    }

    /// Whether a [`RigidHead`] keeps its large-angle terms (then the model
    /// is simulated by RK4).
    pub fn has_large_angles(&self) -> bool {
        let v = self.values();
        self.heads.iter().any(|h| h.large_angle.eval(&v) != 0.0)
    }

    /// Whether the model is simulated by a recurrence (linear springs,
    /// delayed feedbacks allowed, no large-angle head), not by RK4
    /// (`crate::sim`).
    pub fn simulated_by_recurrence(&self) -> bool {
        self.has_linear_links() && !self.has_large_angles()
    }

    /// The first element that makes the model nonlinear, described for an
    /// error message (`link seat–pelvis: hardening spring`, `delayed
    /// feedback on head`), or `None` when the model [is linear](Self::is_linear).
    pub fn nonlinear_element(&self) -> Option<String> {
        let node = |n: &Node| match n {
            Node::Seat => "seat",
            Node::Dof(i) => self.dofs[*i].name.as_str(),
        };
        let link = self.links.iter().find_map(|l| {
            let law = match l.spring {
                Spring::Linear => return None,
                Spring::Hardening { .. } => "hardening spring",
                Spring::Contact { .. } => "contact that cannot pull",
            };
            Some(format!(
                "link {}–{}: {law}",
                node(&l.a),
                self.dofs[l.b].name
            ))
        });
        link.or_else(|| {
            self.feedbacks
                .first()
                .map(|f| format!("delayed feedback on {}", self.dofs[f.on].name))
        })
        .or_else(|| {
            self.has_large_angles().then(|| {
                format!(
                    "rigid head on {}: large-angle pitch",
                    self.heads
                        .first()
                        .map_or("?", |h| self.dofs[h.joint].name.as_str())
                )
            })
        })
    }

    /// Whether some spring is a contact (it can lift off).
    pub fn has_contact_links(&self) -> bool {
        self.links
            .iter()
            .any(|l| matches!(l.spring, Spring::Contact { .. }))
    }

    /// Whether every spring is linear (delayed feedbacks and heads aside).
    pub fn has_linear_links(&self) -> bool {
        self.links.iter().all(|l| l.spring == Spring::Linear)
    }

    /// Checks a full parameter vector: right length, finite, inertias and
    /// spring/damper coefficients non-negative (inertias positive).
    pub fn check_values(&self, values: &[f64]) -> Result<(), ModelError> {
        if values.len() != self.params.len() {
            return Err(ModelError::WrongLength {
                model: self.name.clone(),
                expected: self.params.len(),
                got: values.len(),
            });
        }
        let bad = |i: usize, expected: &'static str| ModelError::BadValue {
            model: self.name.clone(),
            name: self.params[i].name.clone(),
            value: values[i],
            expected,
        };
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(bad(i, "expected a finite number"));
        }
        for d in &self.dofs {
            if let Coef::Param(i) = d.inertia {
                if values[i] <= 0.0 {
                    return Err(bad(i, "expected an inertia > 0"));
                }
            }
        }
        for l in &self.links {
            for coef in [l.k, l.c] {
                if let Coef::Param(i) = coef {
                    if values[i] < 0.0 {
                        return Err(bad(i, "expected a stiffness or damping >= 0"));
                    }
                }
            }
        }
        for h in &self.heads {
            if let Coef::Param(i) = h.large_angle {
                if values[i] != 0.0 && values[i] != 1.0 {
                    return Err(bad(i, "expected 0 (linearised) or 1 (large angles)"));
                }
            }
        }
        for f in &self.feedbacks {
            if let Coef::Param(i) = f.delay_s {
                if values[i] < 0.0 {
                    return Err(bad(i, "expected a delay >= 0"));
                }
            }
        }
        Ok(())
    }
}

/// Seat-to-site transmissibility of a linear(ised) model.
impl Model {
    /// Magnitude and phase (degrees) of the absolute acceleration at `site`
    /// over the seat acceleration, at each frequency of `freqs_hz`, for the
    /// current parameter values. Nonlinear elements enter linearised.
    pub fn transmissibility(
        &self,
        site: &str,
        freqs_hz: &[f64],
    ) -> Result<Vec<(f64, f64)>, ModelError> {
        let s = self.site_index(site)?;
        let ss = self.state_space()?;
        Ok(freqs_hz
            .iter()
            .map(|&f| {
                ss.frequency_response(f)
                    .map_or((f64::NAN, f64::NAN), |h| h[s])
            })
            .collect())
    }

    /// The frequency (Hz) and gain of the largest transmissibility peak at
    /// `site` between `lo_hz` and `hi_hz`: a 0.01 Hz scan, then golden-section
    /// refinement to 1e-9 Hz around the best scan point.
    pub fn transmissibility_peak(
        &self,
        site: &str,
        lo_hz: f64,
        hi_hz: f64,
    ) -> Result<(f64, f64), ModelError> {
        let s = self.site_index(site)?;
        let ss = self.state_space()?;
        let gain = |f: f64| modes::site_gain(&ss, s, f);
        let (grid, g) = modes::gain_scan(&ss, s, lo_hz, hi_hz);
        let steps = grid.len() - 1;
        let best = (0..grid.len())
            .max_by(|&a, &b| g[a].total_cmp(&g[b]))
            .unwrap_or(0);
        let f = modes::golden_max(
            gain,
            grid[best.saturating_sub(1)],
            grid[(best + 1).min(steps)],
        );
        Ok((f, gain(f)))
    }

    /// The continuous state-space form for the current parameter values.
    pub fn state_space(&self) -> Result<StateSpace, ModelError> {
        Matrices::new(self, &self.values())?
            .state_space()
            .ok_or_else(|| ModelError::BadValue {
                model: self.name.clone(),
                name: "mass matrix".into(),
                value: 0.0,
                expected: "expected a non-singular mass matrix",
            })
    }
}
