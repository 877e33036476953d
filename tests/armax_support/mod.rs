//! Simulated ARMAX campaigns for the ARMAX integration tests: trials from a known model, white
//! Gaussian input and innovations from a seeded ChaCha RNG.

use biodyn::armax::{ArmaxData, ArmaxModel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// `trials` independent experiments of `len` samples, innovation std `sigma`.
pub fn simulate_trials(
    model: &ArmaxModel,
    trials: usize,
    len: usize,
    sigma: f64,
    seed: u64,
) -> Vec<ArmaxData> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).unwrap();
    (0..trials)
        .map(|_| {
            let u: Vec<f64> = (0..len).map(|_| normal.sample(&mut rng)).collect();
            let e: Vec<f64> = (0..len).map(|_| sigma * normal.sample(&mut rng)).collect();
            let y = model.simulate_with_noise(&u, &e).unwrap();
            ArmaxData::from_channels(u, y).unwrap()
        })
        .collect()
}
