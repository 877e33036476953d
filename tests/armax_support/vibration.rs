//! The random-vibration experiment of tests/armax_continuous.rs (issue 12.6) and the ARMAX
//! bench: a known seat-to-head ARMAX system and a road-like random seat input at 62.5 Hz.

use biodyn::armax::ArmaxModel;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Seed 003's sample rate, Hz.
pub const FS_HZ: f64 = 62.5;

/// `1 − 2 r cos(2π f / fs) z⁻¹ + r² z⁻²` without its leading 1.
pub fn resonance(r: f64, f_hz: f64) -> [f64; 2] {
    [
        -2.0 * r * (2.0 * std::f64::consts::PI * f_hz / FS_HZ).cos(),
        r * r,
    ]
}

/// Seat-to-head ARMAX `[2 2 1 2]`: a resonance at 4.5 Hz (ISO 5982's peak), unit static gain,
/// seed 003's delay of 2 samples.
pub fn truth() -> ArmaxModel {
    let a = resonance(0.92, 4.5);
    let gain = 1.0 + a[0] + a[1];
    ArmaxModel {
        a: a.to_vec(),
        b: vec![0.6 * gain, 0.4 * gain],
        c: vec![0.5],
        nk: 2,
    }
}

/// Seat-to-head ARMAX `[4 3 2 2]`, the truth of the noise-model test of tests/armax_continuous.rs: A the product of two
/// resonances, 4.5 Hz (pole radius 0.92, ISO 5982's peak) and 9 Hz (radius 0.85), so stable with
/// poles at |z| ≤ 0.92; B proportional to `[0.5 0.3 0.2]` (zeros at |z| ≈ 0.63) scaled to unit
/// static gain; C = (1 − 0.7 z⁻¹)(1 + 0.5 z⁻¹), invertible with roots 0.7 and −0.5; seed 003's
/// delay of 2 samples. Every coefficient is far from zero, so BIC can tell each order.
#[allow(dead_code)] // the example and the bench use the `[2 2 1 2]` truth only
pub fn truth_4322() -> ArmaxModel {
    let (p, q) = (resonance(0.92, 4.5), resonance(0.85, 9.0));
    let a = vec![
        p[0] + q[0],
        p[1] + p[0] * q[0] + q[1],
        p[0] * q[1] + p[1] * q[0],
        p[1] * q[1],
    ];
    let gain = 1.0 + a.iter().sum::<f64>();
    ArmaxModel {
        a,
        b: [0.5, 0.3, 0.2].iter().map(|b| b * gain).collect(),
        c: vec![-0.2, -0.35],
        nk: 2,
    }
}

/// A road-like seat acceleration: white noise through the car's body-bounce (1.3 Hz) and
/// wheel-hop (11 Hz) resonances, scaled to about 1 m/s² r.m.s.
pub fn road_like(rng: &mut ChaCha8Rng, len: usize) -> Vec<f64> {
    let normal = Normal::new(0.0, 1.0).unwrap();
    let (p, q) = (resonance(0.97, 1.3), resonance(0.85, 11.0));
    let mut x = vec![0.0; len];
    let (mut body, mut wheel) = ([0.0f64; 2], [0.0f64; 2]);
    for v in x.iter_mut() {
        let w = normal.sample(rng);
        let b = w - p[0] * body[0] - p[1] * body[1];
        body = [b, body[0]];
        let h = w - q[0] * wheel[0] - q[1] * wheel[1];
        wheel = [h, wheel[0]];
        *v = 0.08 * b + 0.4 * h;
    }
    x
}
