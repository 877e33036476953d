//! A dataset generator whose occupant physics is its own, written apart
//! from the library's models and simulators (`biodyn::model`, `biodyn::sim`
//! are not used here): the library's models may check it, not be it.
//!
//! - [`body`]: the occupant in absolute coordinates with gravity, resting in
//!   static equilibrium; the effects of `shared/EFFECTS.md` from their
//!   physical description.
//! - [`seat`]: the preloaded foam law in the total compression, the contact.
//! - [`mount`]: how each accelerometer sits and what it reads (specific force
//!   along its tilted axis, zeroed at rest).
//! - [`systems`]: vehicle + occupant + mounts as one system (or the occupant
//!   on a prescribed seat motion).
//! - [`integrate`]: fixed-step RK4 with a delay history.
//! - [`population`]: masses, subject and trial scatter, mountings.
//! - [`generate`]: a session (`bump40`, `road30` excitation) into a dataset
//!   and its `wbv-key/1` key; CLI `datasets generate SESSION --physics independent`.
//!
//! The road, vehicle and sensor electronics are the crate's own
//! ([`crate::profile`], [`crate::vehicle`], [`crate::sensor`]), shared with
//! the model-based generator; none of them involves the library's models.

pub mod body;
pub mod effects;
pub mod generate;
pub mod integrate;
pub mod mount;
pub mod population;
pub mod seat;
pub mod systems;
