//! The project's physically grounded measurement generator: simulated
//! `wbv-dataset/1` recordings of seated occupants in a car, with a known truth.
//!
//! The chain, each stage in its own module: a road [`profile`] (speed bump,
//! sticks, ISO 8608 roughness) → the [`vehicle`] (half-car and seat) → the
//! occupant (a `biodyn` model, optionally with unmodelled effects) → the
//! [`sensor`] (ADXL325-class accelerometer and a 16-bit DAQ). The campaigns of
//! the source studies (seeds 000, 002, 003) are described in `datasets/README.md`.

pub mod profile;
pub mod sensor;
pub mod vehicle;
