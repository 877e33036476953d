//! A bump input shared by the fit tests.

use std::f64::consts::PI;

/// Sample rate of the synthetic targets, Hz.
pub const FS: f64 = 1000.0;

/// Front and rear axle hits of a bump at 40 km/h, 2.6 m wheelbase.
pub fn bump_input(n: usize) -> Vec<f64> {
    let hit = |t: f64, a: f64| {
        if (0.0..0.06).contains(&t) {
            a * (PI * t / 0.06).sin() * (2.0 * PI * t / 0.06).cos()
        } else {
            0.0
        }
    };
    (0..n)
        .map(|k| {
            let t = k as f64 / FS - 0.3;
            hit(t, 15.0) + hit(t - 2.6 / (40.0 / 3.6), 10.0)
        })
        .collect()
}
