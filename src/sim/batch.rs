//! Batch simulation and scoring of many parameter sets of one linear model.
//!
//! The grid search evaluates thousands of parameter sets against the same
//! input and targets. Here eight sets run side by side as SIMD lanes: each
//! state is an `[f64; 8]` of its own and the recurrence is written so that
//! the compiler vectorises across lanes (shared/notes/CRATES.md measured
//! this layout 3–5× faster than one set at a time). While simulating, the
//! kernel accumulates per channel the [`SimSums`] against the target `m`
//! (`Σs`, `Σs²`, `Σs·m`, `Σ(m−s)²`), which is all that PCC and normalised
//! RMSD need. It runs the shifted-state recurrence of [`Discrete`] (one
//! input term per state). `Σ(m−s)²` stays a sum of its own: expanding it
//! from the other three would cancel to rounding noise on good fits (see
//! `metrics`).
//!
//! Hand-written: no crate offers a lane-parallel linear recurrence. Eight
//! lanes fill one AVX-512 register; on CPUs with AVX2 and FMA but not
//! AVX-512 a kernel of its own (`avx2`, intrinsics, two four-lane groups in
//! flight) runs instead, and elsewhere the portable kernel, chosen at run
//! time. Every product is a fused multiply–add (`mul_add`: exactly rounded
//! on any CPU, in software without FMA), in the order of
//! [`Discrete::run_into`] and [`SimSums::push`], so all paths give the
//! same bits.

use super::Discrete;
use crate::metrics::SimSums;
use std::sync::atomic::{AtomicBool, Ordering};

#[cfg(target_arch = "x86_64")]
mod avx2;

/// Lanes per kernel call.
pub const LANES: usize = 8;

/// Simulates every system of `systems` (all with the same number of states)
/// on `input` and returns, per system, the sums of each output row in
/// `rows` against the matching target of `targets` (`targets[c]` has
/// `input.len()` samples and goes with `rows[c]`).
pub fn score_batch(
    systems: &[Discrete],
    input: &[f64],
    rows: &[usize],
    targets: &[&[f64]],
) -> Vec<Vec<SimSums>> {
    assert_eq!(rows.len(), targets.len(), "one target per output row");
    let mut out = Vec::with_capacity(systems.len());
    for chunk in systems.chunks(LANES) {
        // A lone system (a polish step) would pay for eight lanes; the
        // scalar path gives the same bits at an eighth of the work.
        if chunk.len() == 1 {
            out.push(scalar(&chunk[0], input, rows, targets));
            continue;
        }
        let sums = match chunk[0].states() {
            2 => dispatch::<2>(chunk, input, rows, targets),
            4 => dispatch::<4>(chunk, input, rows, targets),
            6 => dispatch::<6>(chunk, input, rows, targets),
            8 => dispatch::<8>(chunk, input, rows, targets),
            _ => chunk
                .iter()
                .map(|d| scalar(d, input, rows, targets))
                .collect(),
        };
        out.extend(sums);
    }
    out
}

/// One system at a time, through [`Discrete::sums`] (the bits of
/// [`Discrete::run_into`] scored with [`sums`]); the reference the lane
/// kernel is tested against, and the path for large models.
fn scalar(d: &Discrete, input: &[f64], rows: &[usize], targets: &[&[f64]]) -> Vec<SimSums> {
    d.sums(input, rows, targets)
}

/// The sums of a simulated series `s` against the target `m`, accumulated
/// in sample order like the lane kernel.
pub fn sums(s: &[f64], m: &[f64]) -> SimSums {
    SimSums::of(s, m)
}

/// Maximum output channels of the lane kernel.
const MAX_CHANNELS: usize = 4;

fn dispatch<const N: usize>(
    chunk: &[Discrete],
    input: &[f64],
    rows: &[usize],
    targets: &[&[f64]],
) -> Vec<Vec<SimSums>> {
    // The channel count is a type parameter so that the accumulators stay
    // in registers (a run-time count kept them on the stack, 1.5× slower).
    match rows.len() {
        1 => channels::<N, 1>(chunk, input, rows, targets),
        2 => channels::<N, 2>(chunk, input, rows, targets),
        3 => channels::<N, 3>(chunk, input, rows, targets),
        MAX_CHANNELS => channels::<N, MAX_CHANNELS>(chunk, input, rows, targets),
        _ => chunk
            .iter()
            .map(|d| scalar(d, input, rows, targets))
            .collect(),
    }
}

fn channels<const N: usize, const C: usize>(
    chunk: &[Discrete],
    input: &[f64],
    rows: &[usize],
    targets: &[&[f64]],
) -> Vec<Vec<SimSums>> {
    let k = Kernel::<N, C>::new(chunk, rows);
    let targets: [&[f64]; C] = std::array::from_fn(|c| &targets[c][..input.len()]);
    let sums = run_best(&k, input, &targets);
    sums[..chunk.len()].iter().map(|s| s.to_vec()).collect()
}

/// Set by [`force_portable_kernel`].
static PORTABLE: AtomicBool = AtomicBool::new(false);

/// Runs the portable lane kernel (compiled for the target's baseline)
/// instead of the best build the CPU has (`true`), or the best again
/// (`false`), for the whole process: so that a bench times both builds on
/// one machine, on the same work. The bits are the same either way.
#[doc(hidden)]
pub fn force_portable_kernel(on: bool) {
    PORTABLE.store(on, Ordering::Relaxed);
}

/// The kernel built for the best instruction set the CPU has (unless
/// [`force_portable_kernel`]).
fn run_best<const N: usize, const C: usize>(
    k: &Kernel<N, C>,
    input: &[f64],
    targets: &[&[f64]; C],
) -> [[SimSums; C]; LANES] {
    #[cfg(target_arch = "x86_64")]
    if !PORTABLE.load(Ordering::Relaxed) {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports AVX-512F and FMA, checked just above.
            return unsafe { k.run_avx512(input, targets) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            return unsafe { k.run_avx2(input, targets) };
        }
    }
    k.run(input, targets)
}

/// One value per lane, aligned to 64 bytes so that each is one cache line
/// (see [`Kernel::run`] for why that matters).
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Lane([f64; LANES]);

impl Lane {
    const ZERO: Lane = Lane([0.0; LANES]);
}

impl std::ops::Index<usize> for Lane {
    type Output = f64;
    #[inline(always)]
    fn index(&self, l: usize) -> &f64 {
        &self.0[l]
    }
}

impl std::ops::IndexMut<usize> for Lane {
    #[inline(always)]
    fn index_mut(&mut self, l: usize) -> &mut f64 {
        &mut self.0[l]
    }
}

/// The coefficients of up to eight systems, lane-major, for `C` channels.
struct Kernel<const N: usize, const C: usize> {
    phi: [[Lane; N]; N],
    h: [Lane; N],
    g1: [Lane; N],
    cy: [[Lane; N]; C],
    d: [Lane; C],
}

impl<const N: usize, const C: usize> Kernel<N, C> {
    #[allow(clippy::needless_range_loop)]
    fn new(chunk: &[Discrete], rows: &[usize]) -> Self {
        let mut k = Kernel {
            phi: [[Lane::ZERO; N]; N],
            h: [Lane::ZERO; N],
            g1: [Lane::ZERO; N],
            cy: [[Lane::ZERO; N]; C],
            d: [Lane::ZERO; C],
        };
        for lane in 0..LANES {
            // Unused lanes repeat the last system; their sums are dropped.
            let d = &chunk[lane.min(chunk.len() - 1)];
            for i in 0..N {
                for j in 0..N {
                    k.phi[i][j][lane] = d.phi[(i, j)];
                }
                k.h[i][lane] = d.h[i];
                k.g1[i][lane] = d.g1[i];
            }
            for (c, &r) in rows.iter().enumerate() {
                for j in 0..N {
                    k.cy[c][j][lane] = d.cy[(r, j)];
                }
                k.d[c][lane] = d.d[r];
            }
        }
        k
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,fma")]
    unsafe fn run_avx512(&self, input: &[f64], targets: &[&[f64]; C]) -> [[SimSums; C]; LANES] {
        self.run(input, targets)
    }

    // Index loops over lanes and states are the layout that vectorises.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn run(&self, input: &[f64], targets: &[&[f64]; C]) -> [[SimSums; C]; LANES] {
        let u0 = input.first().copied().unwrap_or(0.0);
        let mut w = [Lane::ZERO; N];
        for i in 0..N {
            for l in 0..LANES {
                w[i][l] = -(self.g1[i][l] * u0);
            }
        }
        let mut s1 = [Lane::ZERO; C];
        let mut s2 = [Lane::ZERO; C];
        let mut sm = [Lane::ZERO; C];
        let mut se = [Lane::ZERO; C];
        let len = input.len();
        for (k, &u) in input.iter().enumerate() {
            // The 30-odd coefficient vectors do not fit in registers. Left
            // alone, the compiler hoists their loads out of the loop and
            // spills them to stack slots that are not 64-byte aligned, so
            // that, depending on where the thread's stack falls, every
            // operand is a split load (measured 25 % slower on rayon's
            // threads than on the main thread). Hiding the pointer makes it
            // read them from `self`, which is aligned.
            let this = std::hint::black_box(self);
            for c in 0..C {
                let m = targets[c][k];
                let mut y = Lane::ZERO;
                for l in 0..LANES {
                    y[l] = this.d[c][l] * u;
                }
                for j in 0..N {
                    for l in 0..LANES {
                        y[l] = this.cy[c][j][l].mul_add(w[j][l], y[l]);
                    }
                }
                // The same operations in the same order as SimSums::push.
                for l in 0..LANES {
                    let e = m - y[l];
                    s1[c][l] += y[l];
                    s2[c][l] = y[l].mul_add(y[l], s2[c][l]);
                    sm[c][l] = y[l].mul_add(m, sm[c][l]);
                    se[c][l] = e.mul_add(e, se[c][l]);
                }
            }
            let mut next = [Lane::ZERO; N];
            for i in 0..N {
                let mut acc = Lane::ZERO;
                for l in 0..LANES {
                    acc[l] = this.h[i][l] * u;
                }
                for j in 0..N {
                    for l in 0..LANES {
                        acc[l] = this.phi[i][j][l].mul_add(w[j][l], acc[l]);
                    }
                }
                next[i] = acc;
            }
            w = next;
        }
        std::array::from_fn(|l| {
            std::array::from_fn(|c| SimSums {
                n: len,
                sum: s1[c][l],
                sum_sq: s2[c][l],
                sum_cross: sm[c][l],
                sum_sq_err: se[c][l],
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::library::{
        bump_2dof_for_mass, coermann_1dof, suggs_3dof, wan_schimmels_4dof,
    };
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn systems(model: &crate::model::Model, n: usize) -> Vec<Discrete> {
        let k1 = model.param_index("k1").unwrap();
        (0..n)
            .map(|i| {
                let mut v = model.values();
                v[k1] *= 1.0 + 0.05 * i as f64;
                Discrete::new(model, &v, 1e-3).unwrap()
            })
            .collect()
    }

    /// The lane kernel must give exactly the scalar path's sums, since
    /// reports are bit-identical whatever the batch composition.
    #[test]
    fn lanes_equal_the_scalar_path_bit_for_bit() {
        let input: Vec<f64> = (0..1500)
            .map(|k| ((k as f64) * 0.013).sin() * (k as f64 * 0.002).cos())
            .collect();
        let target: Vec<f64> = input.iter().map(|v| v * 0.7 + 0.1).collect();
        for model in [bump_2dof_for_mass(80.0), wan_schimmels_4dof()] {
            let sys = systems(&model, 11);
            let rows: Vec<usize> = (0..model.sites.len().min(2)).collect();
            let targets: Vec<&[f64]> = rows.iter().map(|_| target.as_slice()).collect();
            let got = score_batch(&sys, &input, &rows, &targets);
            assert_eq!(got.len(), 11);
            for (g, d) in got.iter().zip(&sys) {
                assert_eq!(g, &scalar(d, &input, &rows, &targets), "{}", model.name);
            }
        }
    }

    /// The portable kernel, forced as the benches force it, gives the
    /// default path's bits (on this CPU's best build).
    #[test]
    fn forced_portable_kernel_gives_the_same_bits() {
        let input: Vec<f64> = (0..300).map(|k| ((k as f64) * 0.05).sin()).collect();
        let target: Vec<f64> = input.iter().map(|v| v * 0.5 - 0.2).collect();
        let model = bump_2dof_for_mass(80.0);
        let sys = systems(&model, LANES);
        let t = [target.as_slice(), target.as_slice()];
        let best = score_batch(&sys, &input, &[0, 1], &t);
        force_portable_kernel(true);
        let portable = score_batch(&sys, &input, &[0, 1], &t);
        force_portable_kernel(false);
        assert_eq!(portable, best);
    }

    /// Every kernel build this CPU can run, on one chunk.
    fn every_path<const N: usize>(
        chunk: &[Discrete],
        input: &[f64],
        rows: &[usize],
        targets: &[&[f64]],
    ) -> Vec<(&'static str, Vec<Vec<SimSums>>)> {
        match rows.len() {
            1 => every_path_for::<N, 1>(chunk, input, rows, targets),
            2 => every_path_for::<N, 2>(chunk, input, rows, targets),
            3 => every_path_for::<N, 3>(chunk, input, rows, targets),
            4 => every_path_for::<N, 4>(chunk, input, rows, targets),
            c => panic!("{c} channels"),
        }
    }

    fn every_path_for<const N: usize, const C: usize>(
        chunk: &[Discrete],
        input: &[f64],
        rows: &[usize],
        targets: &[&[f64]],
    ) -> Vec<(&'static str, Vec<Vec<SimSums>>)> {
        let k = Kernel::<N, C>::new(chunk, rows);
        let targets: [&[f64]; C] = std::array::from_fn(|c| &targets[c][..input.len()]);
        let mut runs = vec![("portable", k.run(input, &targets))];
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                runs.push(("avx2", unsafe { k.run_avx2(input, &targets) }));
            }
            if has!("avx512f") && has!("fma") {
                // SAFETY: the CPU supports AVX-512F and FMA, checked just above.
                runs.push(("avx512", unsafe { k.run_avx512(input, &targets) }));
            }
        }
        runs.into_iter()
            .map(|(name, sums)| {
                let sums = sums[..chunk.len()].iter().map(|s| s.to_vec()).collect();
                (name, sums)
            })
            .collect()
    }

    /// Each build of the lane kernel (portable, AVX2, AVX-512: those this
    /// CPU has) gives exactly the scalar path's sums on random parameter
    /// sets (free parameters scaled by 1/4..4), random inputs and targets,
    /// 1 to 4 DOF, 1 to 4 channels, partial chunks and lengths around the
    /// AVX2 kernel's block of 64 samples: reports must not depend on the CPU.
    #[test]
    fn every_kernel_build_equals_the_scalar_path_on_random_sets() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let mut seen = std::collections::BTreeSet::new();
        for model in [
            coermann_1dof(),
            bump_2dof_for_mass(80.0),
            suggs_3dof(),
            wan_schimmels_4dof(),
        ] {
            for len in [0, 1, 63, 64, 65, 777] {
                let input: Vec<f64> = (0..len).map(|_| rng.random_range(-1.0..1.0)).collect();
                let targets: Vec<Vec<f64>> = (0..MAX_CHANNELS)
                    .map(|_| (0..len).map(|_| rng.random_range(-2.0..2.0)).collect())
                    .collect();
                let sets = rng.random_range(2..=LANES);
                let systems: Vec<Discrete> = (0..sets)
                    .map(|_| {
                        let v: Vec<f64> = model
                            .params
                            .iter()
                            .map(|p| match p.free {
                                true => p.value * 4f64.powf(rng.random_range(-1.0..1.0)),
                                false => p.value,
                            })
                            .collect();
                        Discrete::new(&model, &v, 1e-3).unwrap()
                    })
                    .collect();
                for channels in 1..=model.sites.len().min(MAX_CHANNELS) {
                    let rows: Vec<usize> = (0..channels).collect();
                    let t: Vec<&[f64]> = targets[..channels].iter().map(|t| t.as_slice()).collect();
                    let runs = match systems[0].states() {
                        2 => every_path::<2>(&systems, &input, &rows, &t),
                        4 => every_path::<4>(&systems, &input, &rows, &t),
                        6 => every_path::<6>(&systems, &input, &rows, &t),
                        8 => every_path::<8>(&systems, &input, &rows, &t),
                        n => panic!("{}: {n} states", model.name),
                    };
                    for (d, lane) in systems.iter().zip(0..) {
                        let want = scalar(d, &input, &rows, &t);
                        for (name, got) in &runs {
                            seen.insert(*name);
                            assert_eq!(
                                got[lane], want,
                                "{name}, {}, {len} samples, {channels} channels, lane {lane}",
                                model.name
                            );
                        }
                    }
                }
            }
        }
        // The builds this CPU has all ran.
        assert!(seen.contains("portable"), "{seen:?}");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            assert!(seen.contains("avx2"), "{seen:?}");
        }
    }
}
