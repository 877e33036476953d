//! How an accelerometer sits on its site and what it reads, before the
//! electronics of [`crate::sensor`].
//!
//! Mounting: the sensor on its strap, skin or pad is a small mass on a
//! spring and damper driven by the site's motion (a resonance of tens to a
//! hundred hertz: Kitazaki & Griffin 1995, *J. Biomech.* 28, on skin-mounted
//! accelerometers; the SAE seat pad's rubber disc is stiffer). Its two
//! states are integrated with the body, so its resonance is exact.
//!
//! Reading: the sensor measures specific force (acceleration minus gravity)
//! along its own axis, which is the site's vertical tilted by the body's
//! pitch and by a small mounting misalignment ψ:
//! `f = a_fore·sin(θ+ψ) + (a_vertical + g)·cos(θ+ψ)`, times its calibration
//! gain. At rest it reads `g·cos ψ`; the laboratory zeroes every channel at
//! rest, so the file holds `f − g·cos ψ`: vertical acceleration with gravity
//! removed (DATASET_FORMAT.md), plus whatever residual bias the sensor model
//! adds.

use super::body::G;

/// One accelerometer's mounting and misalignment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mount {
    /// Mounting resonance, Hz.
    pub freq_hz: f64,
    /// Mounting damping ratio.
    pub zeta: f64,
    /// Calibration gain (1: exact).
    pub gain: f64,
    /// Misalignment of the sensing axis from the vertical in the static posture, rad.
    pub tilt_rad: f64,
}

impl Mount {
    /// Vertical acceleration of the sensor mass at (`z`, `v`) on a site at
    /// (`site_z`, `site_v`).
    pub fn accel(&self, site_z: f64, site_v: f64, z: f64, v: f64) -> f64 {
        let w = std::f64::consts::TAU * self.freq_hz;
        -2.0 * self.zeta * w * (v - site_v) - w * w * (z - site_z)
    }

    /// The zeroed reading for a sensor-mass vertical acceleration `a`, the
    /// site's fore-aft acceleration `a_fore` and the body's pitch `tilt`.
    pub fn reading(&self, a: f64, a_fore: f64, tilt: f64) -> f64 {
        let (sn, cs) = (tilt + self.tilt_rad).sin_cos();
        self.gain * (a_fore * sn + (a + G) * cs - G * self.tilt_rad.cos())
    }
}
