//! The vehicle: a pitch-plane (half-car) model driving over a road profile at
//! constant speed, with the passenger seat's own transmission on top. It turns
//! a road profile into the seat-pad acceleration that excites the occupant.
//!
//! Four degrees of freedom (body heave `z`, body pitch `θ` nose-up positive,
//! front and rear axle heave), both wheels of an axle lumped into one, the rear
//! wheels on the same track as the front ones `wheelbase / speed` later. The
//! tyres are springs that cannot pull (a wheel that leaves the ground carries
//! no load). Displacements are measured from static equilibrium. Values: see
//! [`HalfCar::compact_car`] and `datasets/README.md`.
//!
//! The seat: the floor at the seat position drives the seat pad through a
//! base-excited single-degree-of-freedom transmission (cushion and frame of the
//! occupied seat), the usual description of a car seat's vertical
//! transmissibility (Griffin 1990, *Handbook of Human Vibration*, ch. 13:
//! occupied car seats resonate at about 4 Hz). The occupant does not feed back
//! onto the vehicle: its mass is part of the sprung mass and its dynamic force
//! is small beside the car's.

use crate::profile::Profile;
use biodyn::sim::ode::{OdeSystem, Rk4};

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// Half-car and seat parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct HalfCar {
    /// Sprung mass (body, with occupants), kg.
    pub sprung_kg: f64,
    /// Pitch inertia of the sprung mass about its centre of mass, kg·m².
    pub pitch_inertia_kgm2: f64,
    /// Centre of mass to front axle, m.
    pub cg_to_front_m: f64,
    /// Centre of mass to rear axle, m.
    pub cg_to_rear_m: f64,
    /// Front axle (both wheels) unsprung mass, kg.
    pub unsprung_front_kg: f64,
    /// Rear axle unsprung mass, kg.
    pub unsprung_rear_kg: f64,
    /// Front suspension stiffness (both wheels), N/m.
    pub susp_front_n_per_m: f64,
    /// Rear suspension stiffness, N/m.
    pub susp_rear_n_per_m: f64,
    /// Front suspension damping, N·s/m.
    pub damp_front_ns_per_m: f64,
    /// Rear suspension damping, N·s/m.
    pub damp_rear_ns_per_m: f64,
    /// Tyre vertical stiffness per axle (both tyres), N/m.
    pub tyre_n_per_m: f64,
    /// Tyre radius for the rigid-wheel enveloping of obstacles, m.
    pub tyre_radius_m: f64,
    /// Seat position, m ahead of the centre of mass (negative: behind).
    pub seat_ahead_of_cg_m: f64,
    /// Natural frequency of the occupied seat's transmission, Hz.
    pub seat_freq_hz: f64,
    /// Damping ratio of the seat's transmission.
    pub seat_damping_ratio: f64,
}

impl HalfCar {
    /// A compact passenger car (about 1.1 t, 2.6 m wheelbase). Chosen to give
    /// the textbook ride figures (Gillespie 1992, *Fundamentals of Vehicle
    /// Dynamics*, ch. 5): body bounce 1.2 Hz front / 1.35 Hz rear (rear a
    /// little stiffer, Olley's flat-ride rule), suspension damping ratio about
    /// 0.3, wheel hop about 12 Hz, tyres 200 kN/m each. The front passenger's
    /// seat is 1.25 m behind the front axle.
    pub fn compact_car() -> Self {
        Self {
            sprung_kg: 1100.0,
            pitch_inertia_kgm2: 1700.0,
            cg_to_front_m: 1.10,
            cg_to_rear_m: 1.50,
            unsprung_front_kg: 70.0,
            unsprung_rear_kg: 60.0,
            susp_front_n_per_m: 40_000.0,
            susp_rear_n_per_m: 36_000.0,
            damp_front_ns_per_m: 2_900.0,
            damp_rear_ns_per_m: 2_400.0,
            tyre_n_per_m: 400_000.0,
            tyre_radius_m: 0.30,
            seat_ahead_of_cg_m: -0.15,
            seat_freq_hz: 4.0,
            seat_damping_ratio: 0.25,
        }
    }

    /// Wheelbase, m.
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_m + self.cg_to_rear_m
    }

    /// Static tyre loads (front, rear), N: what a tyre can lose before it lifts off.
    fn static_tyre_loads(&self) -> (f64, f64) {
        let l = self.wheelbase_m();
        let front = (self.sprung_kg * self.cg_to_rear_m / l + self.unsprung_front_kg) * G;
        let rear = (self.sprung_kg * self.cg_to_front_m / l + self.unsprung_rear_kg) * G;
        (front, rear)
    }
}

/// A drive over a profile at constant speed: the road under the front and
/// rear wheels as functions of time.
pub struct Drive<'a> {
    car: &'a HalfCar,
    profile: &'a Profile,
    speed_m_s: f64,
    front_start_m: f64,
    static_loads: (f64, f64),
}

/// Vertical accelerations along a drive, one value per simulation step, m/s².
#[derive(Clone, Debug, PartialEq)]
pub struct Ride {
    /// Floor under the seat.
    pub floor: Vec<f64>,
    /// Seat pad (what excites the occupant).
    pub seat: Vec<f64>,
}

/// Number of states: z, ż, θ, θ̇, front axle z and ż, rear axle z and ż, seat pad z and ż.
pub const STATES: usize = 10;

impl<'a> Drive<'a> {
    /// `car` driving at `speed_m_s` over `profile` (the front wheels' path),
    /// the front axle at `front_start_m` at time zero.
    pub fn new(car: &'a HalfCar, profile: &'a Profile, speed_m_s: f64, front_start_m: f64) -> Self {
        let static_loads = car.static_tyre_loads();
        Self {
            car,
            profile,
            speed_m_s,
            front_start_m,
            static_loads,
        }
    }

    /// Integrates `n` steps of `1 / fs_hz` from static equilibrium and returns
    /// floor and seat-pad accelerations at every step (the first at `t = 0`).
    pub fn run(&self, fs_hz: f64, n: usize) -> Ride {
        let h = 1.0 / fs_hz;
        let d = self.car.seat_ahead_of_cg_m;
        let mut x = [0.0; STATES];
        let mut rk = Rk4::new(STATES);
        let mut ride = Ride {
            floor: Vec::with_capacity(n),
            seat: Vec::with_capacity(n),
        };
        for i in 0..n {
            rk.step(self, i as f64 * h, h, &mut x);
            // The derivative at the start of the step is the state's at t_i.
            let dx = rk.start_derivative();
            ride.floor.push(dx[1] + d * dx[3]);
            ride.seat.push(dx[9]);
        }
        ride
    }

    /// Road heights under the front and rear wheels at time `t_s`.
    fn road(&self, t_s: f64) -> (f64, f64) {
        let xf = self.front_start_m + self.speed_m_s * t_s;
        (
            self.profile.height(xf),
            self.profile.height(xf - self.car.wheelbase_m()),
        )
    }
}

impl Drive<'_> {
    /// The equations of motion: the time derivative `dx` of the state `x`
    /// (layout of [`STATES`]) at `t_s`. Public so that another integrator
    /// (the independent occupant physics) can carry the vehicle along.
    pub fn derivative(&self, t_s: f64, x: &[f64], dx: &mut [f64]) {
        let c = self.car;
        let &[z, zd, th, thd, zf, zfd, zr, zrd, zs, zsd] = x else {
            unreachable!("the integrator passes states of dim() = {STATES}")
        };
        let (rf, rr) = self.road(t_s);
        let (wf, wr) = self.static_loads;
        // Suspension deflections: body point above the axle minus the axle.
        let sf = z + c.cg_to_front_m * th - zf;
        let sfd = zd + c.cg_to_front_m * thd - zfd;
        let sr = z - c.cg_to_rear_m * th - zr;
        let srd = zd - c.cg_to_rear_m * thd - zrd;
        let ff = -c.susp_front_n_per_m * sf - c.damp_front_ns_per_m * sfd;
        let fr = -c.susp_rear_n_per_m * sr - c.damp_rear_ns_per_m * srd;
        // Tyre force change from static; a tyre pushes only (lift-off).
        let tf = (wf + c.tyre_n_per_m * (rf - zf)).max(0.0) - wf;
        let tr = (wr + c.tyre_n_per_m * (rr - zr)).max(0.0) - wr;
        // Floor under the seat and the seat pad on it.
        let d = c.seat_ahead_of_cg_m;
        let (fl, fld) = (z + d * th, zd + d * thd);
        let w = std::f64::consts::TAU * c.seat_freq_hz;
        let zsdd = -2.0 * c.seat_damping_ratio * w * (zsd - fld) - w * w * (zs - fl);
        dx.copy_from_slice(&[
            zd,
            (ff + fr) / c.sprung_kg,
            thd,
            (c.cg_to_front_m * ff - c.cg_to_rear_m * fr) / c.pitch_inertia_kgm2,
            zfd,
            (tf - ff) / c.unsprung_front_kg,
            zrd,
            (tr - fr) / c.unsprung_rear_kg,
            zsd,
            zsdd,
        ]);
    }
}

impl OdeSystem for Drive<'_> {
    fn dim(&self) -> usize {
        STATES
    }

    fn rhs(&self, t_s: f64, x: &[f64], dx: &mut [f64]) {
        self.derivative(t_s, x, dx);
    }
}
