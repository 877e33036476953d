//! Road height profiles along the wheel path: the speed bump of the bump study
//! (seed 000), the row of wooden sticks of the seat-to-head study (seed 003) and
//! ISO 8608 random roughness (seed 002 roads, and the faint roughness under the
//! obstacles while cruising).
//!
//! Heights are sampled on a uniform grid in metres and read back by linear
//! interpolation, so the vehicle integrator can ask for any position.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use realfft::RealFftPlanner;

/// A road height profile `h(x)` sampled every `dx_m` from `x0_m`; zero outside.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// Position of the first sample, m.
    pub x0_m: f64,
    /// Sample spacing, m.
    pub dx_m: f64,
    /// Heights, m, positive up.
    pub h_m: Vec<f64>,
}

impl Profile {
    /// A flat profile of `len_m` metres starting at `x0_m`.
    pub fn flat(x0_m: f64, len_m: f64, dx_m: f64) -> Self {
        let n = (len_m / dx_m).ceil() as usize + 1;
        Self {
            x0_m,
            dx_m,
            h_m: vec![0.0; n],
        }
    }

    /// Position of sample `i`, m.
    pub fn x(&self, i: usize) -> f64 {
        self.x0_m + i as f64 * self.dx_m
    }

    /// Height at `x_m` by linear interpolation; zero outside the grid.
    pub fn height(&self, x_m: f64) -> f64 {
        let u = (x_m - self.x0_m) / self.dx_m;
        if u < 0.0 || self.h_m.is_empty() {
            return 0.0;
        }
        let i = u.floor() as usize;
        if i + 1 >= self.h_m.len() {
            return if i + 1 == self.h_m.len() {
                self.h_m[i]
            } else {
                0.0
            };
        }
        let f = u - i as f64;
        self.h_m[i] * (1.0 - f) + self.h_m[i + 1] * f
    }

    /// Adds a haversine hump `H/2·(1 − cos 2πs/L)`, `0 ≤ s ≤ L`, starting at `start_m`.
    pub fn add_haversine(&mut self, start_m: f64, length_m: f64, height_m: f64) {
        for i in 0..self.h_m.len() {
            let s = self.x(i) - start_m;
            if (0.0..=length_m).contains(&s) {
                self.h_m[i] +=
                    0.5 * height_m * (1.0 - (2.0 * std::f64::consts::PI * s / length_m).cos());
            }
        }
    }

    /// Adds a rectangular block (a stick lying across the lane) of `length_m`
    /// along the travel direction and `height_m`, starting at `start_m`.
    pub fn add_block(&mut self, start_m: f64, length_m: f64, height_m: f64) {
        for i in 0..self.h_m.len() {
            let s = self.x(i) - start_m;
            if (0.0..length_m).contains(&s) {
                self.h_m[i] += height_m;
            }
        }
    }

    /// The path of the centre of a rigid wheel of radius `radius_m` rolling on
    /// this profile, minus the radius: the geometric "enveloping" filter that
    /// turns a sharp obstacle into the smooth lift a tyre actually follows
    /// (a rigid wheel lifts off the ground `√(2Rh)` before a step of height `h`).
    /// The tyre's own vertical compliance is in the vehicle model.
    pub fn rigid_wheel_envelope(&self, radius_m: f64) -> Profile {
        let reach = (radius_m / self.dx_m).floor() as isize;
        let n = self.h_m.len() as isize;
        let h = (0..n)
            .map(|i| {
                let mut best = f64::NEG_INFINITY;
                for j in (i - reach).max(0)..=(i + reach).min(n - 1) {
                    let d = (j - i) as f64 * self.dx_m;
                    let lift =
                        self.h_m[j as usize] - radius_m + (radius_m * radius_m - d * d).sqrt();
                    best = best.max(lift);
                }
                best
            })
            .collect();
        Profile {
            x0_m: self.x0_m,
            dx_m: self.dx_m,
            h_m: h,
        }
    }
}

/// ISO 8608:2016 road classes by their geometric-mean displacement PSD
/// `Gd(n0)` at `n0 = 0.1 cycles/m` (Table 1 of the standard), m³.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum RoadClass {
    /// Very good: Gd(n0) = 16·10⁻⁶ m³.
    A,
    /// Good: 64·10⁻⁶ m³.
    B,
    /// Average: 256·10⁻⁶ m³.
    C,
    /// Poor: 1024·10⁻⁶ m³.
    D,
}

impl RoadClass {
    /// Geometric-mean `Gd(n0)` of the class, m³.
    pub fn gd_n0(self) -> f64 {
        match self {
            RoadClass::A => 16e-6,
            RoadClass::B => 64e-6,
            RoadClass::C => 256e-6,
            RoadClass::D => 1024e-6,
        }
    }

    /// The class letter.
    pub fn letter(self) -> &'static str {
        match self {
            RoadClass::A => "A",
            RoadClass::B => "B",
            RoadClass::C => "C",
            RoadClass::D => "D",
        }
    }
}

/// ISO 8608 reference spatial frequency, cycles/m.
pub const ISO8608_N0: f64 = 0.1;

/// Spatial-frequency band synthesised, cycles/m: the standard's classification
/// band starts at 0.011; the upper end, 5 cycles/m (20 cm wavelength, 42 Hz at
/// 30 km/h), is above everything the occupant responds to, and shorter waves
/// are swallowed by the tyre's contact patch.
pub const ISO8608_BAND: (f64, f64) = (0.011, 5.0);

/// One-sided displacement PSD of ISO 8608 with waviness 2:
/// `Gd(n) = Gd(n0)·(n/n0)⁻²`, m³.
pub fn iso8608_psd(class: RoadClass, n: f64) -> f64 {
    class.gd_n0() * (n / ISO8608_N0).powi(-2)
}

/// A random ISO 8608 profile of at least `len_m` metres from `x0_m` on a grid
/// of `dx_m`: harmonics at the FFT bins inside [`ISO8608_BAND`], amplitude
/// `√(2·Gd(n)·Δn)`, phases uniform (the standard's Annex method), summed by
/// one inverse real FFT.
pub fn iso8608_profile(
    class: RoadClass,
    x0_m: f64,
    len_m: f64,
    dx_m: f64,
    rng: &mut ChaCha8Rng,
) -> Profile {
    // An even length so the inverse FFT has a Nyquist bin (left at zero).
    let n = ((len_m / dx_m).ceil() as usize + 1).next_multiple_of(2);
    let dn = 1.0 / (n as f64 * dx_m);
    let mut planner = RealFftPlanner::<f64>::new();
    let inverse = planner.plan_fft_inverse(n);
    let mut spectrum = inverse.make_input_vec();
    for (k, c) in spectrum.iter_mut().enumerate() {
        let nk = k as f64 * dn;
        // Draw a phase for every bin, used or not, so the profile depends on
        // the seed and the grid only.
        let phase = rng.random::<f64>() * std::f64::consts::TAU;
        if k > 0 && k < n / 2 && (ISO8608_BAND.0..=ISO8608_BAND.1).contains(&nk) {
            // realfft's inverse sums c_k e^{+iωx} over both halves of the
            // spectrum, so a one-sided amplitude A needs c_k = A/2.
            let amp = (2.0 * iso8608_psd(class, nk) * dn).sqrt();
            *c = realfft::num_complex::Complex::from_polar(0.5 * amp, phase);
        }
    }
    let mut h = inverse.make_output_vec();
    // Cannot fail: the buffers come from the plan itself.
    inverse
        .process(&mut spectrum, &mut h)
        .expect("buffers made by the plan have its lengths");
    Profile { x0_m, dx_m, h_m: h }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn interpolation_is_linear_and_zero_outside() {
        let p = Profile {
            x0_m: 1.0,
            dx_m: 0.5,
            h_m: vec![0.0, 1.0, 3.0],
        };
        assert_eq!(p.height(0.9), 0.0);
        assert_eq!(p.height(1.25), 0.5);
        assert_eq!(p.height(1.75), 2.0);
        assert_eq!(p.height(2.0), 3.0);
        assert_eq!(p.height(2.6), 0.0);
    }

    #[test]
    fn rigid_wheel_lifts_sqrt_2rh_before_a_step() {
        // A wheel of radius R touches a block of height h a horizontal
        // distance √(2Rh − h²) before its edge.
        let (r, hgt) = (0.3, 0.015);
        let mut p = Profile::flat(0.0, 2.0, 0.001);
        p.add_block(1.0, 0.025, hgt);
        let e = p.rigid_wheel_envelope(r);
        let reach = (2.0 * r * hgt - hgt * hgt).sqrt();
        assert!(e.height(1.0 - reach - 0.003) <= 1e-12);
        assert!(e.height(1.0 - reach + 0.003) > 0.0);
        assert!((e.height(1.0125) - hgt).abs() < 1e-12);
    }

    #[test]
    fn iso8608_variance_matches_the_psd_integral() {
        // ∫ Gd(n0)(n/n0)⁻² dn over [n1, n2] = Gd(n0)·n0²·(1/n1 − 1/n2). The
        // amplitudes are deterministic and every harmonic spans whole periods
        // of the grid, so the variance is the Riemann sum of the PSD: it
        // differs from the integral only by the bin width at the band edges.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let p = iso8608_profile(RoadClass::C, 0.0, 4000.0, 0.02, &mut rng);
        let var = p.h_m.iter().map(|h| h * h).sum::<f64>() / p.h_m.len() as f64;
        let (n1, n2) = ISO8608_BAND;
        let want = RoadClass::C.gd_n0() * ISO8608_N0.powi(2) * (1.0 / n1 - 1.0 / n2);
        assert!((var / want - 1.0).abs() < 0.03, "var {var} want {want}");
    }
}
