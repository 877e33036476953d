//! Several parameter sets of one linear model simulated side by side on one
//! input, their output series kept (the finite-difference Jacobian of a
//! trial-by-trial fit: the base point and one point per free parameter, all
//! driven by the same measured seat input).
//!
//! [`super::batch`] keeps only the sums that PCC and RMSD need; a Jacobian
//! needs the series themselves. Each state is an array of `L` lanes (one per
//! parameter set) and the recurrence is written with index loops only (no
//! closures: they are not inlined into the FMA build and every `mul_add`
//! would become a library call), so that the compiler vectorises across
//! lanes. Every product is a fused multiply–add in the order of
//! [`Discrete::run_into`], so each lane gives that path's bits whatever the
//! lane count or the instruction set. Hand-written: no crate offers a
//! lane-parallel linear recurrence.

use super::Discrete;

/// Most lanes of one kernel call; longer lists run in chunks of this.
pub const MAX_LANES: usize = 16;

/// Simulates every system of `systems` (each discretised from the same model,
/// so with the same number of states and outputs) on `input` and writes
/// output row `rows[c]` of system `s` into `out[s][c]` (resized to
/// `input.len()`; `out` grows to `systems.len()` and never shrinks, so a
/// buffer serves calls with fewer systems without reallocating).
pub fn run_lanes(
    systems: &[Discrete],
    input: &[f64],
    rows: &[usize],
    out: &mut Vec<Vec<Vec<f64>>>,
) {
    if out.len() < systems.len() {
        out.resize_with(systems.len(), Vec::new);
    }
    for o in out[..systems.len()].iter_mut() {
        o.resize_with(rows.len(), Vec::new);
        for c in o.iter_mut() {
            c.resize(input.len(), 0.0);
        }
    }
    for (chunk, o) in systems.chunks(MAX_LANES).zip(out.chunks_mut(MAX_LANES)) {
        match chunk[0].states() {
            2 => by_lanes::<2>(chunk, input, rows, o),
            4 => by_lanes::<4>(chunk, input, rows, o),
            6 => by_lanes::<6>(chunk, input, rows, o),
            8 => by_lanes::<8>(chunk, input, rows, o),
            _ => scalar(chunk, input, rows, o),
        }
    }
}

/// One system at a time through [`Discrete::run_into`] (models beyond 4 DOF).
fn scalar(chunk: &[Discrete], input: &[f64], rows: &[usize], out: &mut [Vec<Vec<f64>>]) {
    for (d, o) in chunk.iter().zip(out) {
        let mut all = vec![vec![0.0; input.len()]; d.cy.nrows()];
        d.run_into(input, &mut all);
        for (c, &r) in rows.iter().enumerate() {
            o[c] = std::mem::take(&mut all[r]);
        }
    }
}

/// The lane count for `n` systems: the smallest of 1, 4, 8, 12, 16 that holds
/// them (unused lanes repeat the last system and are dropped).
fn by_lanes<const N: usize>(
    chunk: &[Discrete],
    input: &[f64],
    rows: &[usize],
    out: &mut [Vec<Vec<f64>>],
) {
    match chunk.len() {
        1 => best::<N, 1>(chunk, input, rows, out),
        2..=4 => best::<N, 4>(chunk, input, rows, out),
        5..=8 => best::<N, 8>(chunk, input, rows, out),
        9..=12 => best::<N, 12>(chunk, input, rows, out),
        _ => best::<N, 16>(chunk, input, rows, out),
    }
}

/// The kernel built for the best instruction set the CPU has.
fn best<const N: usize, const L: usize>(
    chunk: &[Discrete],
    input: &[f64],
    rows: &[usize],
    out: &mut [Vec<Vec<f64>>],
) {
    let k = Kernel::<N, L>::new(chunk, rows);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            return unsafe { k.run_avx2(input, out) };
        }
    }
    k.run(input, out)
}

/// The coefficients of up to `L` systems, lane-major.
struct Kernel<const N: usize, const L: usize> {
    phi: [[[f64; L]; N]; N],
    h: [[f64; L]; N],
    g1: [[f64; L]; N],
    /// Per scored row: its output coefficients and feed-through.
    cy: Vec<[[f64; L]; N]>,
    d: Vec<[f64; L]>,
    /// Systems in use (the first `used` lanes).
    used: usize,
}

impl<const N: usize, const L: usize> Kernel<N, L> {
    #[allow(clippy::needless_range_loop)]
    fn new(chunk: &[Discrete], rows: &[usize]) -> Self {
        let mut k = Kernel {
            phi: [[[0.0; L]; N]; N],
            h: [[0.0; L]; N],
            g1: [[0.0; L]; N],
            cy: vec![[[0.0; L]; N]; rows.len()],
            d: vec![[0.0; L]; rows.len()],
            used: chunk.len(),
        };
        for lane in 0..L {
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
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&self, input: &[f64], out: &mut [Vec<Vec<f64>>]) {
        self.run(input, out)
    }

    // Index loops over lanes and states are the layout that vectorises.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn run(&self, input: &[f64], out: &mut [Vec<Vec<f64>>]) {
        let u0 = input.first().copied().unwrap_or(0.0);
        let mut w = [[0.0; L]; N];
        for i in 0..N {
            for l in 0..L {
                w[i][l] = -(self.g1[i][l] * u0);
            }
        }
        let mut y = vec![[0.0; L]; self.cy.len()];
        // Two state buffers whose roles swap each sample: a `next` made
        // per sample was zeroed by a `memset` call every time.
        let mut spare = [[0.0; L]; N];
        let (mut w, mut next) = (&mut w, &mut spare);
        for (k, &u) in input.iter().enumerate() {
            for c in 0..self.cy.len() {
                let (cy, d) = (&self.cy[c], &self.d[c]);
                let mut acc = [0.0; L];
                for l in 0..L {
                    acc[l] = d[l] * u;
                }
                for j in 0..N {
                    for l in 0..L {
                        acc[l] = cy[j][l].mul_add(w[j][l], acc[l]);
                    }
                }
                y[c] = acc;
            }
            for l in 0..self.used {
                for c in 0..y.len() {
                    out[l][c][k] = y[c][l];
                }
            }
            for i in 0..N {
                let mut acc = [0.0; L];
                for l in 0..L {
                    acc[l] = self.h[i][l] * u;
                }
                for j in 0..N {
                    for l in 0..L {
                        acc[l] = self.phi[i][j][l].mul_add(w[j][l], acc[l]);
                    }
                }
                next[i] = acc;
            }
            std::mem::swap(&mut w, &mut next);
        }
    }
}
