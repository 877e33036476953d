//! What the integrator carries: the occupant on the car's seat with its four
//! accelerometer mounts (a session's trial), or the occupant on a prescribed
//! seat motion (checks against analytic and library solutions).

use super::body::{Occupant, Site};
use super::integrate::System;
use super::mount::Mount;
use crate::vehicle::{Drive, STATES};

/// The accelerometers of a trial, in this order.
pub const SENSORS: [&str; 4] = ["seat", "trunk", "head_left", "head_right"];

/// The vehicle (driving over its road), the occupant on its seat pad, and
/// the mounts of [`SENSORS`]. State: the vehicle's [`STATES`], the
/// occupant's, then position and velocity of each sensor mass.
pub struct Coupled<'a> {
    /// The car on its road.
    pub drive: &'a Drive<'a>,
    /// The occupant.
    pub occupant: &'a Occupant,
    /// The mounts, in [`SENSORS`] order.
    pub mounts: [Mount; 4],
}

impl Coupled<'_> {
    fn mount_index(&self, i: usize) -> usize {
        STATES + self.occupant.dim() + 2 * i
    }

    /// The motion of each sensor's site, in [`SENSORS`] order.
    fn sites(&self, x: &[f64], dx: &[f64]) -> [Site; 4] {
        let o = STATES..STATES + self.occupant.dim();
        let head = self.occupant.head_site(&x[o.clone()], &dx[o.clone()]);
        [
            Site {
                z: x[8],
                v: x[9],
                a: dx[9],
                a_fore: 0.0,
                tilt: 0.0,
            },
            self.occupant.trunk_site(&x[o.clone()], &dx[o]),
            head,
            head,
        ]
    }

    /// The starting state: everything at rest in static equilibrium.
    pub fn equilibrium(&self) -> Vec<f64> {
        let n = self.occupant.dim();
        let mut x = vec![0.0; self.dim()];
        x[STATES..STATES + n].copy_from_slice(&self.occupant.equilibrium());
        let at_rest = vec![0.0; x.len()];
        for (i, s) in self.sites(&x, &at_rest).iter().enumerate() {
            x[self.mount_index(i)] = s.z;
        }
        x
    }

    /// The zeroed readings of the sensors at state `x` with derivative `dx`.
    pub fn readings(&self, x: &[f64], dx: &[f64]) -> [f64; 4] {
        let sites = self.sites(x, dx);
        std::array::from_fn(|i| {
            let m = self.mount_index(i);
            self.mounts[i].reading(dx[m + 1], sites[i].a_fore, sites[i].tilt)
        })
    }
}

impl System for Coupled<'_> {
    fn dim(&self) -> usize {
        STATES + self.occupant.dim() + 8
    }

    fn delay_s(&self) -> Option<f64> {
        self.occupant.delay_s()
    }

    fn derivative(&self, t_s: f64, x: &[f64], lagged: [f64; 2], dx: &mut [f64]) {
        let n = self.occupant.dim();
        self.drive.derivative(t_s, &x[..STATES], &mut dx[..STATES]);
        let (seat_z, seat_v) = (x[8], x[9]);
        self.occupant.derivative(
            seat_z,
            seat_v,
            &x[STATES..STATES + n],
            lagged,
            &mut dx[STATES..STATES + n],
        );
        // The sites read the occupant's part of dx (filled above), never
        // the mounts' part being filled here.
        let sites = self.sites(x, dx);
        for (i, s) in sites.iter().enumerate() {
            let m = self.mount_index(i);
            dx[m] = x[m + 1];
            dx[m + 1] = self.mounts[i].accel(s.z, s.v, x[m], x[m + 1]);
        }
    }

    fn signal(&self, x: &[f64], dx: &[f64]) -> ([f64; 2], [f64; 2]) {
        let o = STATES..STATES + self.occupant.dim();
        self.occupant.signal(&x[o.clone()], &dx[o])
    }
}

/// The occupant on a seat pad whose height, velocity and acceleration at
/// time `t` are given by `seat(t)` (static height 0).
pub struct Prescribed<'a, F: Fn(f64) -> (f64, f64, f64)> {
    /// The occupant.
    pub occupant: &'a Occupant,
    /// The seat motion.
    pub seat: F,
}

impl<F: Fn(f64) -> (f64, f64, f64)> System for Prescribed<'_, F> {
    fn dim(&self) -> usize {
        self.occupant.dim()
    }

    fn delay_s(&self) -> Option<f64> {
        self.occupant.delay_s()
    }

    fn derivative(&self, t_s: f64, x: &[f64], lagged: [f64; 2], dx: &mut [f64]) {
        let (z, v, _) = (self.seat)(t_s);
        self.occupant.derivative(z, v, x, lagged, dx);
    }

    fn signal(&self, x: &[f64], dx: &[f64]) -> ([f64; 2], [f64; 2]) {
        self.occupant.signal(x, dx)
    }
}
