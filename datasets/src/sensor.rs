//! The measurement chain of the bump study (seed 000, section III): analog
//! ADXL325 accelerometers (±5 g) read by a 16-bit DAQ (NI USB-6221), recorded
//! raw (the study filtered only afterwards, in MATLAB; the generator does not).
//!
//! Order, at the simulation rate then at the recording rate: true
//! acceleration + sensor noise → the sensor's output RC low-pass (its
//! bandwidth, set by the output capacitor) → anti-alias decimation to the
//! recording rate (the sampling of a band-limited signal) → constant bias →
//! clipping at the sensor range → 16-bit quantisation over that range. The
//! sensor measures specific force, so range and quantisation apply to the
//! reading with gravity; the file holds it with the nominal 1 g removed.
//!
//! ADXL325 datasheet (Analog Devices, Rev. 0, 2009): Z-axis noise density
//! 350 µg/√Hz, output filter resistor 32 kΩ, 0.1 µF for a 50 Hz bandwidth,
//! full-scale range ±5 g minimum.

use crate::vehicle::G;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Accelerometer and DAQ parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Sensor {
    /// Noise density of the vertical (Z) axis, g/√Hz.
    pub noise_density_g_rthz: f64,
    /// -3 dB bandwidth of the output RC filter, Hz.
    pub bandwidth_hz: f64,
    /// Full-scale range, ± g.
    pub range_g: f64,
    /// DAQ resolution over the full range, bits.
    pub bits: u32,
    /// Standard deviation of the constant per-channel, per-trial bias, m/s².
    pub bias_sd_m_s2: f64,
}

impl Sensor {
    /// The ADXL325 with a 0.1 µF output capacitor (bandwidth
    /// `1 / (2π · 32 kΩ · 0.1 µF)` ≈ 50 Hz), read with 16 bits over ±5 g. The
    /// bias is the residual offset after zeroing at rest plus drift within a
    /// session: 0.05 m/s² (≈ 5 mg, a few °C of the datasheet's 0 g drift).
    pub fn adxl325() -> Self {
        Self {
            noise_density_g_rthz: 350e-6,
            bandwidth_hz: 1.0 / (std::f64::consts::TAU * 32e3 * 0.1e-6),
            range_g: 5.0,
            bits: 16,
            bias_sd_m_s2: 0.05,
        }
    }

    /// Quantisation step, m/s².
    pub fn step_m_s2(&self) -> f64 {
        2.0 * self.range_g * G / f64::from(1u32 << self.bits)
    }

    /// Expected rms noise after the output filter, m/s²: the datasheet's
    /// `density · √(1.6 · bandwidth)` (π/2 ≈ 1.6 is the noise bandwidth of a
    /// single pole).
    pub fn rms_noise_m_s2(&self) -> f64 {
        self.noise_density_g_rthz * G * (std::f64::consts::FRAC_PI_2 * self.bandwidth_hz).sqrt()
    }

    /// Records one channel: `accel` (true acceleration, m/s², at `fs_sim_hz`)
    /// to the recording rate `fs_sim_hz / factor`. `rng` draws the noise and
    /// bias; `None` is the noise-free mode (no noise, bias or quantisation;
    /// filter, sampling and clipping stay). Returns the samples and the bias.
    pub fn record(
        &self,
        accel: &[f64],
        fs_sim_hz: f64,
        factor: usize,
        rng: Option<&mut ChaCha8Rng>,
    ) -> (Vec<f64>, f64) {
        let mut x = accel.to_vec();
        let mut bias = 0.0;
        let noisy = rng.is_some();
        if let Some(rng) = rng {
            // White noise of the datasheet density, one-sided: σ² = density²·fs/2.
            let sd = self.noise_density_g_rthz * G * (0.5 * fs_sim_hz).sqrt();
            for v in x.iter_mut() {
                *v += sd * rng.sample::<f64, _>(StandardNormal);
            }
            bias = self.bias_sd_m_s2 * rng.sample::<f64, _>(StandardNormal);
        }
        // The output RC, discretised exactly for a piecewise-constant input.
        let alpha = 1.0 - (-std::f64::consts::TAU * self.bandwidth_hz / fs_sim_hz).exp();
        let mut y = 0.0;
        for v in x.iter_mut() {
            y += alpha * (*v - y);
            *v = y;
        }
        let full = self.range_g * G;
        let step = self.step_m_s2();
        let out = decimate(&x, factor)
            .into_iter()
            .map(|v| {
                let reading = (v + bias + G).clamp(-full, full);
                let reading = if noisy {
                    (reading / step).round() * step
                } else {
                    reading
                };
                reading - G
            })
            .collect();
        (out, bias)
    }
}

/// Keeps every `factor`-th sample after a linear-phase low-pass, so nothing
/// above the new Nyquist frequency folds back: a Blackman-windowed sinc with
/// its cut-off at 0.4 of the new rate and `55·factor + 1` taps (transition
/// about 0.1 of the new rate, stop band below -70 dB). Centred, so it adds no
/// delay; the ends are padded with the end values. Hand-written: it is ten
/// lines, and the core library's filters are IIR designs.
pub fn decimate(x: &[f64], factor: usize) -> Vec<f64> {
    if factor <= 1 {
        return x.to_vec();
    }
    let half = 55 * factor / 2;
    let fc = 0.4 / factor as f64; // cycles per input sample
    let taps: Vec<f64> = (0..=2 * half)
        .map(|i| {
            let k = i as f64 - half as f64;
            let sinc = if k == 0.0 {
                2.0 * fc
            } else {
                (std::f64::consts::TAU * fc * k).sin() / (std::f64::consts::PI * k)
            };
            let w = std::f64::consts::TAU * i as f64 / (2 * half) as f64;
            sinc * (0.42 - 0.5 * w.cos() + 0.08 * (2.0 * w).cos())
        })
        .collect();
    let gain: f64 = taps.iter().sum();
    let n = x.len() as isize;
    (0..x.len())
        .step_by(factor)
        .map(|m| {
            let mut acc = 0.0;
            for (i, t) in taps.iter().enumerate() {
                let j = (m as isize + i as isize - half as isize).clamp(0, n - 1);
                acc += t * x[j as usize];
            }
            acc / gain
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn quantisation_step_is_ten_g_over_two_to_the_sixteen() {
        let s = Sensor::adxl325();
        assert!((s.step_m_s2() - 10.0 * G / 65536.0).abs() < 1e-15);
        // With noise on, every reading (gravity included) lies on the grid.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (out, _) = s.record(&vec![0.3; 4000], 4000.0, 4, Some(&mut rng));
        for v in out {
            let k = (v + G) / s.step_m_s2();
            assert!((k - k.round()).abs() < 1e-6, "{v} is off the grid");
        }
    }

    #[test]
    fn clipping_is_at_the_sensor_range_with_gravity() {
        // +7 g and −7 g of true acceleration: the reading a + 1 g saturates
        // at +5 g and −5 g, i.e. +4 g and −6 g with gravity removed.
        let s = Sensor::adxl325();
        let mut a = vec![7.0 * G; 8000];
        a[4000..].iter_mut().for_each(|v| *v = -7.0 * G);
        let (out, _) = s.record(&a, 4000.0, 4, None);
        assert!((out[700] - 4.0 * G).abs() < 1e-9);
        assert!((out[1900] + 6.0 * G).abs() < 1e-9);
    }

    #[test]
    fn noise_rms_follows_the_datasheet_formula() {
        let s = Sensor::adxl325();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (out, _) = s.record(&vec![0.0; 400_000], 4000.0, 4, Some(&mut rng));
        let mean = out.iter().sum::<f64>() / out.len() as f64;
        let rms = (out.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / out.len() as f64).sqrt();
        // The datasheet figure integrates the single pole to infinity; the
        // anti-alias low-pass stops it at 400 Hz: ∫₀^400 df/(1+(f/fc)²) =
        // fc·atan(400/fc) instead of fc·π/2. Quantisation adds step²/12.
        let fc = s.bandwidth_hz;
        let cut = (400.0 / fc).atan() / std::f64::consts::FRAC_PI_2;
        let want = (s.rms_noise_m_s2().powi(2) * cut + s.step_m_s2().powi(2) / 12.0).sqrt();
        assert!((rms / want - 1.0).abs() < 0.03, "rms {rms} want {want}");
    }

    #[test]
    fn decimation_passes_low_and_stops_high_frequencies() {
        // At 64× (4 kHz → 62.5 Hz): 10 Hz passes within 0.1 %, 40 Hz (would
        // alias to 22.5 Hz) is below -60 dB.
        let fs = 4000.0;
        let sine = |f: f64| {
            (0..64_000)
                .map(|i| (std::f64::consts::TAU * f * i as f64 / fs).sin())
                .collect::<Vec<_>>()
        };
        // rms over 600 samples = 96 whole periods of 10 Hz; a unit sine has 1/√2.
        let rms = |y: &[f64]| (y[200..800].iter().map(|v| v * v).sum::<f64>() / 600.0).sqrt();
        assert!((rms(&decimate(&sine(10.0), 64)) * 2f64.sqrt() - 1.0).abs() < 1e-3);
        assert!(rms(&decimate(&sine(40.0), 64)) * 2f64.sqrt() < 1e-3);
    }
}
