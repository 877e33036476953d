//! The lane kernel for CPUs with AVX2 and FMA but not AVX-512.
//!
//! An AVX2 register holds four lanes, so the eight systems of a chunk are
//! two groups. Written as the portable kernel is, the two groups' states
//! and the sixteen accumulators of two channels need more than AVX2's
//! sixteen registers: the compiler spilled them, and the loop ran at
//! 5.3–5.9 cycles per sample and set against the 4.5 of the FMA units
//! (36 multiply–adds per sample and set of the 2-DOF model, two 4-wide
//! units). Here the work is split in blocks of [`BLOCK`] samples, and
//! each block takes two passes:
//!
//! 1. both groups run the recurrence side by side — two independent
//!    16-cycle FMA chains in flight, which hides the recurrence's latency
//!    — and store their outputs `y` into a small buffer (L1-resident);
//! 2. the sums against the targets are accumulated from the buffer, one
//!    channel at a time, all in registers.
//!
//! Every accumulator sees the same operations in the same sample order as
//! in [`Kernel::run`] and [`crate::metrics::SimSums::push`] (each a fused
//! multiply–add, a product, a sum or a difference, all exactly rounded), so
//! the bits are the same as the portable kernel's and the scalar path's
//! (a test checks it on random parameter sets).
//!
//! Hand-written with `std::arch` intrinsics: the compiler's vectoriser gives
//! neither this register use nor this schedule from portable code (a
//! four-lane version of the portable loop ran at 15 cycles).

use super::{Kernel, Lane, LANES};
use crate::metrics::SimSums;
use std::arch::x86_64::{
    __m256d, _mm256_add_pd, _mm256_fmadd_pd, _mm256_load_pd, _mm256_mul_pd, _mm256_set1_pd,
    _mm256_setzero_pd, _mm256_storeu_pd, _mm256_sub_pd, _mm256_xor_pd,
};

/// Lanes of one AVX2 register.
const WIDTH: usize = 4;
/// Register groups of a chunk.
const GROUPS: usize = LANES / WIDTH;
/// Samples per block: the output buffer (at most 4 channels × 2 groups ×
/// 32 bytes per sample, 16 KiB) stays in the L1 cache.
const BLOCK: usize = 64;

/// Group `g`'s four lanes of `v` (32-byte aligned, since a [`Lane`] is
/// 64-byte aligned).
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn group(v: &Lane, g: usize) -> __m256d {
    // SAFETY: `g < GROUPS`, so the four values lie inside `v`, at an
    // offset of 0 or 32 bytes from its 64-byte alignment.
    unsafe { _mm256_load_pd(v.0.as_ptr().add(WIDTH * g)) }
}

/// `k` with its address hidden from the optimiser, so that the
/// coefficients are read from `k` (aligned) in every sample instead of
/// being hoisted into registers and spilled to unaligned stack slots (see
/// [`Kernel::run`]). An empty `asm!` costs nothing; `black_box` stored and
/// reloaded the pointer in every sample (3 % slower).
#[inline(always)]
// The assembly reads and writes no memory: the pointer only passes through.
#[allow(clippy::pointers_in_nomem_asm_block)]
fn opaque<T>(k: &T) -> &T {
    let mut p: *const T = k;
    // SAFETY: the empty assembly leaves the pointer unchanged.
    unsafe {
        std::arch::asm!("/* {0} */", inout(reg) p, options(nomem, nostack, preserves_flags));
        &*p
    }
}

impl<const N: usize, const C: usize> Kernel<N, C> {
    /// The kernel of [`Kernel::run`] (same results, bit for bit) in AVX2
    /// registers, in blocks of two passes (module docs).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    // Index loops over groups, channels and states, as in `Kernel::run`.
    #[allow(clippy::needless_range_loop)]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn run_avx2(
        &self,
        input: &[f64],
        targets: &[&[f64]; C],
    ) -> [[SimSums; C]; LANES] {
        let u0 = _mm256_set1_pd(input.first().copied().unwrap_or(0.0));
        // −x by flipping the sign bit, as `-(x)` does.
        let sign = _mm256_set1_pd(-0.0);
        let mut w: [[__m256d; N]; GROUPS] = std::array::from_fn(|g| {
            std::array::from_fn(|i| unsafe {
                _mm256_xor_pd(_mm256_mul_pd(group(&self.g1[i], g), u0), sign)
            })
        });
        let z = _mm256_setzero_pd();
        // Per channel and group: Σs, Σs², Σs·m, Σ(m−s)².
        let mut acc = [[[z; 4]; GROUPS]; C];
        let mut ys = [[[z; GROUPS]; C]; BLOCK];
        for (start, block) in (0..).step_by(BLOCK).zip(input.chunks(BLOCK)) {
            for (y_k, &u) in ys.iter_mut().zip(block) {
                let k = opaque(self);
                let u = _mm256_set1_pd(u);
                for g in 0..GROUPS {
                    for c in 0..C {
                        let mut y = _mm256_mul_pd(group(&k.d[c], g), u);
                        for j in 0..N {
                            y = _mm256_fmadd_pd(group(&k.cy[c][j], g), w[g][j], y);
                        }
                        y_k[c][g] = y;
                    }
                    let next: [__m256d; N] = std::array::from_fn(|i| unsafe {
                        let mut a = _mm256_mul_pd(group(&k.h[i], g), u);
                        for j in 0..N {
                            a = _mm256_fmadd_pd(group(&k.phi[i][j], g), w[g][j], a);
                        }
                        a
                    });
                    w[g] = next;
                }
            }
            for (c, s) in acc.iter_mut().enumerate() {
                let t = &targets[c][start..start + block.len()];
                for (y_k, &m) in ys.iter().zip(t) {
                    let m = _mm256_set1_pd(m);
                    for (s, &y) in s.iter_mut().zip(&y_k[c]) {
                        // The operations of SimSums::push.
                        let e = _mm256_sub_pd(m, y);
                        s[0] = _mm256_add_pd(s[0], y);
                        s[1] = _mm256_fmadd_pd(y, y, s[1]);
                        s[2] = _mm256_fmadd_pd(y, m, s[2]);
                        s[3] = _mm256_fmadd_pd(e, e, s[3]);
                    }
                }
            }
        }
        let values = |v: __m256d| {
            let mut a = [0.0; WIDTH];
            // SAFETY: `a` holds four values.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), v) };
            a
        };
        let sums: [[[[f64; WIDTH]; 4]; GROUPS]; C] =
            acc.map(|groups| groups.map(|stats| stats.map(values)));
        std::array::from_fn(|lane| {
            let (g, l) = (lane / WIDTH, lane % WIDTH);
            std::array::from_fn(|c| SimSums {
                n: input.len(),
                sum: sums[c][g][0][l],
                sum_sq: sums[c][g][1][l],
                sum_cross: sums[c][g][2][l],
                sum_sq_err: sums[c][g][3][l],
            })
        })
    }
}
