//! The project's physically grounded measurement generator: simulated
//! `wbv-dataset/1` recordings of seated occupants in a car, with a known truth.
//!
//! The chain, each stage in its own module: a road [`profile`] (speed bump,
//! sticks, ISO 8608 roughness) → the [`vehicle`] (half-car and seat) → the
//! [`occupant`] (a `biodyn` model, optionally with unmodelled effects) → the
//! [`sensor`] (ADXL325-class accelerometer and a 16-bit DAQ). [`session`]
//! holds the three sessions of the source studies (seeds 000, 002, 003),
//! [`generate`] runs one and collects its truth in a key; [`output`] writes
//! both. [`physics`] is a second generator whose occupant physics is its own
//! (not the library's models), to check the diagnosis against. Every value
//! and its source: `datasets/README.md`.

pub mod generate;
pub mod layout;
pub mod occupant;
pub mod output;
pub mod physics;
pub mod profile;
pub mod sensor;
pub mod session;
pub mod vehicle;
