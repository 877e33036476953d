//! A seat-to-head dataset simulated from a known ARMAX system: per manifest trial, a seat input
//! then the system's response plus white Gaussian innovations, both from one seeded ChaCha RNG.
//! Shared by the ARMAX data sets of tests/armax_cli.rs and tests/armax_support/vibration_set.rs.

use biodyn::armax::ArmaxModel;
use biodyn::dataset::{Dataset, Manifest, Trial};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The dataset of `manifest` (two channels: seat input, head): for each of its trials in order, the seat
/// input `input(rng)`, then innovations of std `sigma` (as many samples), the head
/// `model`'s response to both; the RNG is seeded with `seed`.
pub fn simulated_set(
    manifest: Manifest,
    model: &ArmaxModel,
    seed: u64,
    sigma: f64,
    mut input: impl FnMut(&mut ChaCha8Rng) -> Vec<f64>,
) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let trials = manifest
        .trials
        .iter()
        .map(|e| {
            let u = input(&mut rng);
            let noise: Vec<f64> = (0..u.len())
                .map(|_| sigma * normal.sample(&mut rng))
                .collect();
            let y = model.simulate_with_noise(&u, &noise).unwrap();
            Trial {
                subject: e.subject.clone(),
                trial: e.trial,
                t0_s: 0.0,
                channels: vec![u, y],
            }
        })
        .collect();
    Dataset { manifest, trials }
}
