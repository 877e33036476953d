//! The occupant of the independent physics: absolute vertical coordinates
//! (up positive, the seat pad's static height 0) with gravity, each body
//! resting on its springs under its weight.
//!
//! Bodies, bottom to top: the lower torso (the whole trunk without
//! `trunk-flexibility`) on the seat interface ([`super::seat`]); with
//! `trunk-flexibility` the upper torso on a spine spring and damper, carrying
//! the trunk sensor and the neck; the head on the neck spring and damper.
//! With `head-rotation` the head is a rigid body pitching about the neck
//! joint (the top of the neck spring), its centre of mass forward of and
//! above the joint, held by a rotational spring and damper against gravity.
//! With `muscle-reflex` the neck muscles add a force between head and trunk
//! (equal and opposite: an internal force) against the head's delayed
//! displacement and velocity relative to the trunk.
//!
//! State: position and velocity of each body (and pitch angle and rate), in
//! the order lower torso, [upper torso], head, [pitch].

use super::seat::Interface;

/// Standard gravity, m/s² (the same constant as the vehicle's).
pub const G: f64 = crate::vehicle::G;

/// Static height of the lower torso's (or trunk's) reference point above
/// the seat pad, m. Static heights are geometry only: they set the springs'
/// free lengths, not the dynamics.
pub const LOWER_ABOVE_SEAT_M: f64 = 0.20;
/// Static height of the upper torso above the lower torso, m.
pub const UPPER_ABOVE_LOWER_M: f64 = 0.20;
/// Static height of the neck joint above the trunk point it sits on, m.
pub const HEAD_ABOVE_TRUNK_M: f64 = 0.45;

/// The spine of `trunk-flexibility`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spine {
    /// Axial stiffness, N/m.
    pub k: f64,
    /// Axial damping, N·s/m.
    pub c: f64,
    /// Share of the trunk mass below the spine spring.
    pub split: f64,
}

/// The neck reflex of `muscle-reflex`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reflex {
    /// Gain on the delayed head–trunk displacement, N/m.
    pub gain: f64,
    /// Gain on the delayed head–trunk velocity, N·s/m.
    pub velocity_gain: f64,
    /// Delay, s.
    pub delay_s: f64,
}

/// The head pitch of `head-rotation`. Offsets are in the static posture,
/// from the neck joint: forward (x) and up (z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pitch {
    /// Rotational spring, N·m/rad (gravity's moment lowers the effective
    /// stiffness by `m·g·com_up_m`).
    pub k_spring: f64,
    /// Rotational damping, N·m·s/rad.
    pub c: f64,
    /// Head centre of mass forward of the joint, m.
    pub com_forward_m: f64,
    /// Head centre of mass above the joint, m.
    pub com_up_m: f64,
    /// Radius of gyration about the centre of mass in pitch, m.
    pub gyration_m: f64,
    /// Head sensor forward of the joint, m (the lever of the rotational term).
    pub sensor_forward_m: f64,
    /// Head sensor above the joint, m.
    pub sensor_up_m: f64,
}

/// What builds an occupant: masses, base springs and the effects' parts.
#[derive(Clone, Debug, PartialEq)]
pub struct Build {
    /// Trunk mass (with arms), kg.
    pub m_trunk: f64,
    /// Head (with neck) mass, kg.
    pub m_head: f64,
    /// The seat interface, its foam already set for the weight it carries.
    pub seat: Interface,
    /// Share of the trunk and head weight the seat–pelvis contact carries;
    /// the rest (thighs on the cushion front, feet, backrest friction) is a
    /// constant support force on the lower torso, whose dynamic stiffness is
    /// small beside the contact's.
    pub seat_load_share: f64,
    /// Neck stiffness, N/m.
    pub k_neck: f64,
    /// Neck damping, N·s/m.
    pub c_neck: f64,
    /// `trunk-flexibility`.
    pub spine: Option<Spine>,
    /// `muscle-reflex`.
    pub reflex: Option<Reflex>,
    /// `head-rotation`.
    pub pitch: Option<Pitch>,
}

/// An occupant ready to integrate: the build plus free lengths and layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Occupant {
    /// What it was built from.
    pub build: Build,
    /// Free (unloaded) length of the seat interface to the lower torso, m.
    seat_free_m: f64,
    spine_free_m: f64,
    neck_free_m: f64,
    /// Free angle of the pitch spring, rad (the head rests at angle 0).
    pitch_free_rad: f64,
    /// State index of the upper torso's position.
    upper: Option<usize>,
    /// State index of the head's (joint's) position.
    head: usize,
    /// State index of the pitch angle.
    pitch: Option<usize>,
    dim: usize,
}

/// A sensor site's motion: vertical position, velocity and acceleration,
/// fore-aft acceleration, and the pitch of the body it is fixed to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Site {
    /// Vertical position, m.
    pub z: f64,
    /// Vertical velocity, m/s.
    pub v: f64,
    /// Vertical acceleration, m/s².
    pub a: f64,
    /// Fore-aft acceleration, m/s².
    pub a_fore: f64,
    /// Pitch of the carrying body from its static posture, rad.
    pub tilt: f64,
}

impl Occupant {
    /// Solves the static equilibrium of `build` (from the top down: each
    /// spring carries the weight above it) and sets the free lengths so that
    /// the bodies rest at their static heights.
    pub fn new(build: Build) -> Self {
        let (m_lower, m_upper) = match build.spine {
            Some(s) => (build.m_trunk * s.split, build.m_trunk * (1.0 - s.split)),
            None => (build.m_trunk, 0.0),
        };
        let neck_load = build.m_head * G;
        let spine_load = (m_upper + build.m_head) * G;
        let seat_load = build.seat_load_share * (m_lower + m_upper + build.m_head) * G;
        let seat_free_m = LOWER_ABOVE_SEAT_M + build.seat.foam.compression_under(seat_load);
        let spine_free_m = build
            .spine
            .map_or(0.0, |s| UPPER_ABOVE_LOWER_M + spine_load / s.k);
        let neck_free_m = HEAD_ABOVE_TRUNK_M + neck_load / build.k_neck;
        // At angle 0 the spring holds gravity's moment m·g·x_cm.
        let pitch_free_rad = build
            .pitch
            .map_or(0.0, |p| -build.m_head * G * p.com_forward_m / p.k_spring);
        let upper = build.spine.map(|_| 2);
        let head = if upper.is_some() { 4 } else { 2 };
        let pitch = build.pitch.map(|_| head + 2);
        let dim = pitch.unwrap_or(head) + 2;
        Self {
            build,
            seat_free_m,
            spine_free_m,
            neck_free_m,
            pitch_free_rad,
            upper,
            head,
            pitch,
            dim,
        }
    }

    /// Number of states.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Mass below the spine (the whole trunk without one), kg.
    pub fn m_lower(&self) -> f64 {
        self.build
            .spine
            .map_or(self.build.m_trunk, |s| self.build.m_trunk * s.split)
    }

    /// The weight the seat–pelvis contact carries, N (its preload).
    pub fn seat_load_n(&self) -> f64 {
        self.build.seat_load_share * (self.build.m_trunk + self.build.m_head) * G
    }

    /// The constant support of the weight the contact does not carry, N.
    fn support_n(&self) -> f64 {
        (1.0 - self.build.seat_load_share) * (self.build.m_trunk + self.build.m_head) * G
    }

    /// Static compression of the seat interface, m.
    pub fn seat_static_compression_m(&self) -> f64 {
        self.seat_free_m - LOWER_ABOVE_SEAT_M
    }

    /// Static compressions of the spine (with `trunk-flexibility`) and the
    /// neck, m.
    pub fn chain_static_compressions_m(&self) -> (Option<f64>, f64) {
        (
            self.upper.map(|_| self.spine_free_m - UPPER_ABOVE_LOWER_M),
            self.neck_free_m - HEAD_ABOVE_TRUNK_M,
        )
    }

    /// The linearised pitch stiffness about the rest posture, N·m/rad:
    /// the spring less gravity's destabilising `m·g·z_cm`.
    pub fn pitch_stiffness_linear(&self) -> Option<f64> {
        self.build
            .pitch
            .map(|p| p.k_spring - self.build.m_head * G * p.com_up_m)
    }

    /// The state at static equilibrium (seat pad at rest at height 0).
    pub fn equilibrium(&self) -> Vec<f64> {
        let mut x = vec![0.0; self.dim];
        x[0] = LOWER_ABOVE_SEAT_M;
        let mut top = x[0];
        if let Some(u) = self.upper {
            x[u] = top + UPPER_ABOVE_LOWER_M;
            top = x[u];
        }
        x[self.head] = top + HEAD_ABOVE_TRUNK_M;
        x
    }

    /// State index of the body carrying the neck and the trunk sensor.
    fn top(&self) -> usize {
        self.upper.unwrap_or(0)
    }

    /// The reflex delay, s.
    pub fn delay_s(&self) -> Option<f64> {
        self.build.reflex.map(|r| r.delay_s)
    }

    /// The delayed signal of the reflex: the head's displacement relative
    /// to the trunk from the static posture, and its velocity; with their
    /// rates from the derivative `dx`.
    pub fn signal(&self, x: &[f64], dx: &[f64]) -> ([f64; 2], [f64; 2]) {
        let (h, t) = (self.head, self.top());
        let rel = x[h] - x[t] - HEAD_ABOVE_TRUNK_M;
        (
            [rel, x[h + 1] - x[t + 1]],
            [dx[h] - dx[t], dx[h + 1] - dx[t + 1]],
        )
    }

    /// The equations of motion: `dx` at state `x` with the seat pad at
    /// `seat_z` moving at `seat_v`, the reflex signal `lagged` at `t − delay`.
    pub fn derivative(
        &self,
        seat_z: f64,
        seat_v: f64,
        x: &[f64],
        lagged: [f64; 2],
        dx: &mut [f64],
    ) {
        let b = &self.build;
        let t = self.top();
        let h = self.head;
        // Seat interface: total compression and its rate.
        let d1 = self.seat_free_m - (x[0] - seat_z);
        let f_seat = b.seat.force(d1, seat_v - x[1]);
        let mut f_lower = f_seat + self.support_n() - self.m_lower() * G;
        // Spine.
        let mut f_top = 0.0;
        if let (Some(u), Some(s)) = (self.upper, b.spine) {
            let d = self.spine_free_m - (x[u] - x[0]);
            let f = s.k * d + s.c * (x[1] - x[u + 1]);
            f_lower -= f;
            f_top = f - b.m_trunk * (1.0 - s.split) * G;
        }
        // Neck and reflex (both between the trunk top and the head joint).
        let dn = self.neck_free_m - (x[h] - x[t]);
        let mut f_neck = b.k_neck * dn + b.c_neck * (x[t + 1] - x[h + 1]);
        if let Some(r) = b.reflex {
            f_neck += -r.gain * lagged[0] - r.velocity_gain * lagged[1];
        }
        if self.upper.is_some() {
            f_top -= f_neck;
        } else {
            f_lower -= f_neck;
        }
        dx[0] = x[1];
        dx[1] = f_lower / self.m_lower();
        if let Some(u) = self.upper {
            dx[u] = x[u + 1];
            dx[u + 1] = f_top / (b.m_trunk - self.m_lower());
        }
        dx[h] = x[h + 1];
        match (self.pitch, b.pitch) {
            (Some(p), Some(pp)) => {
                // Lagrange's equations of the rigid head on a joint that
                // moves vertically: with s = e·sin(β+θ), c = e·cos(β+θ)
                // (β: the centre of mass's angle from vertical),
                //   m·z̈ − m·s·θ̈ = F_neck − m·g + m·c·ω²
                //   −m·s·z̈ + I_j·θ̈ = m·g·s − k·(θ − θ_free) − c_θ·ω.
                let (th, om) = (x[p], x[p + 1]);
                let m = b.m_head;
                let (sn, cs) = th.sin_cos();
                let s = pp.com_forward_m * cs + pp.com_up_m * sn;
                let c = pp.com_up_m * cs - pp.com_forward_m * sn;
                let ij =
                    m * (pp.gyration_m.powi(2) + pp.com_forward_m.powi(2) + pp.com_up_m.powi(2));
                let rz = f_neck - m * G + m * c * om * om;
                let rt = m * G * s - pp.k_spring * (th - self.pitch_free_rad) - pp.c * om;
                // [m, −m s; −m s, I_j] · [z̈, θ̈] = [rz, rt]
                let det = m * ij - m * m * s * s;
                dx[h + 1] = (ij * rz + m * s * rt) / det;
                dx[p] = om;
                dx[p + 1] = (m * s * rz + m * rt) / det;
            }
            _ => {
                dx[h + 1] = (f_neck - b.m_head * G) / b.m_head;
            }
        }
    }

    /// The trunk sensor's site (on the upper torso with `trunk-flexibility`).
    pub fn trunk_site(&self, x: &[f64], dx: &[f64]) -> Site {
        let t = self.top();
        Site {
            z: x[t],
            v: x[t + 1],
            a: dx[t + 1],
            a_fore: 0.0,
            tilt: 0.0,
        }
    }

    /// The head sensors' site (on the rigid head with `head-rotation`, the
    /// rotational terms of its offset from the joint included).
    pub fn head_site(&self, x: &[f64], dx: &[f64]) -> Site {
        let h = self.head;
        match (self.pitch, self.build.pitch) {
            (Some(p), Some(pp)) => {
                let (th, om, al) = (x[p], x[p + 1], dx[p + 1]);
                let (sn, cs) = th.sin_cos();
                // r·sin(γ+θ) and r·cos(γ+θ) for the sensor at (x_s, z_s).
                let rs = pp.sensor_forward_m * cs + pp.sensor_up_m * sn;
                let rc = pp.sensor_up_m * cs - pp.sensor_forward_m * sn;
                Site {
                    z: x[h] + rc - pp.sensor_up_m,
                    v: x[h + 1] - rs * om,
                    a: dx[h + 1] - rs * al - rc * om * om,
                    a_fore: rc * al - rs * om * om,
                    tilt: th,
                }
            }
            _ => Site {
                z: x[h],
                v: x[h + 1],
                a: dx[h + 1],
                a_fore: 0.0,
                tilt: 0.0,
            },
        }
    }

    /// State index of the head's vertical position.
    pub fn head_index(&self) -> usize {
        self.head
    }

    /// State index of the trunk sensor's body.
    pub fn trunk_index(&self) -> usize {
        self.top()
    }
}
