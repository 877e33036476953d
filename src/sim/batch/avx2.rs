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
//! 2. the sums against the targets are accumulated from the buffer, two
//!    channels at a time: the twelve `Σs²`, `Σs·m`, `Σ(m−s)²` of two
//!    channels × two groups in registers (twelve independent chains: one
//!    channel alone, six chains of 4-cycle FMAs, could keep the two units
//!    only 75 % busy), and the four `Σs`, for which no register is left,
//!    in memory, advanced four samples at a time (so that the store–load
//!    round trip does not limit it). Each pass is a function of its own
//!    (not inlined), so that its registers are allocated for it alone.
//!
//! Measured (`cargo bench --bench fit -- --cycles`): the passes as a
//! whole run near 5 cycles per sample and set on Zen 3, 10 % above the
//! 4.5 of the FMA units: the recurrence reads each of its 30 coefficient
//! vectors per group and sample from memory (they do not fit in
//! registers beside the states), one 256-bit load per FMA, which is
//! about all that the two load units do in a cycle.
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

/// One sample's outputs: per channel, both groups.
type Outputs<const C: usize> = [[__m256d; GROUPS]; C];

/// Pass 1 over one block: advances the states `w` over the samples of
/// `block` and stores each sample's outputs into `ys`.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
// Index loops over groups, channels and states, as in `Kernel::run`.
#[allow(clippy::needless_range_loop)]
unsafe fn recur<const N: usize, const C: usize>(
    kernel: &Kernel<N, C>,
    w: &mut [[__m256d; N]; GROUPS],
    ys: &mut [Outputs<C>],
    block: &[f64],
) {
    let mut w_ = *w;
    for (y_k, &u) in ys.iter_mut().zip(block) {
        let k = opaque(kernel);
        let u = _mm256_set1_pd(u);
        for g in 0..GROUPS {
            for c in 0..C {
                let mut y = _mm256_mul_pd(group(&k.d[c], g), u);
                for j in 0..N {
                    y = _mm256_fmadd_pd(group(&k.cy[c][j], g), w_[g][j], y);
                }
                y_k[c][g] = y;
            }
            let next: [__m256d; N] = std::array::from_fn(|i| unsafe {
                let mut a = _mm256_mul_pd(group(&k.h[i], g), u);
                for j in 0..N {
                    a = _mm256_fmadd_pd(group(&k.phi[i][j], g), w_[g][j], a);
                }
                a
            });
            w_[g] = next;
        }
    }
    *w = w_;
}

/// The sums of one channel and group (the operations of
/// [`SimSums::push`]): `Σs` apart, in memory.
#[derive(Clone, Copy)]
struct Sums {
    /// `Σs`.
    sum: __m256d,
    /// `Σs²`, `Σs·m`, `Σ(m−s)²`.
    fma: [__m256d; 3],
}

/// The three fused sums of sample `y` against target `m`.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn push_fma(s: &mut [__m256d; 3], y: __m256d, m: __m256d) {
    s[0] = _mm256_fmadd_pd(y, y, s[0]);
    s[1] = _mm256_fmadd_pd(y, m, s[1]);
    let e = _mm256_sub_pd(m, y);
    s[2] = _mm256_fmadd_pd(e, e, s[2]);
}

/// Pass 2 over one block: the sums of the `K` channels from `c0` on (both
/// groups) against their targets `t` (the block's samples).
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
// Index loops over channels and groups.
#[allow(clippy::needless_range_loop)]
unsafe fn score<const K: usize, const C: usize>(
    sums: &mut [[Sums; GROUPS]; C],
    ys: &[Outputs<C>],
    c0: usize,
    t: [&[f64]; K],
) {
    assert!(
        t.iter().all(|t| t.len() == ys.len()),
        "one target per output"
    );
    let mut acc: [[[__m256d; 3]; GROUPS]; K] =
        std::array::from_fn(|i| std::array::from_fn(|g| sums[c0 + i][g].fma));
    // Σs stays in `sums` (memory): volatile accesses keep the compiler
    // from holding it in a register, of which none is left.
    let quads = ys.len() / 4;
    for q in 0..quads {
        let y4 = &ys[4 * q..4 * q + 4];
        for (y_k, k) in y4.iter().zip(4 * q..) {
            for i in 0..K {
                // SAFETY: `k < ys.len()`, the length of every target (checked
                // above); without bounds checks in the loop.
                let m = _mm256_set1_pd(unsafe { *t[i].get_unchecked(k) });
                for g in 0..GROUPS {
                    push_fma(&mut acc[i][g], y_k[c0 + i][g], m);
                }
            }
        }
        for i in 0..K {
            for g in 0..GROUPS {
                let p: *mut __m256d = &mut sums[c0 + i][g].sum;
                // SAFETY: `p` and the outputs are valid, aligned values.
                unsafe {
                    let mut s = std::ptr::read_volatile(p);
                    for y_k in y4 {
                        s = _mm256_add_pd(s, std::ptr::read_volatile(&y_k[c0 + i][g]));
                    }
                    std::ptr::write_volatile(p, s);
                }
            }
        }
    }
    for (y_k, k) in ys.iter().zip(0..).skip(4 * quads) {
        for i in 0..K {
            // SAFETY: `k < ys.len()`, the length of every target (checked
            // above); without bounds checks in the loop.
            let m = _mm256_set1_pd(unsafe { *t[i].get_unchecked(k) });
            for g in 0..GROUPS {
                let y = y_k[c0 + i][g];
                let s = &mut sums[c0 + i][g].sum;
                *s = _mm256_add_pd(*s, y);
                push_fma(&mut acc[i][g], y, m);
            }
        }
    }
    for i in 0..K {
        for g in 0..GROUPS {
            sums[c0 + i][g].fma = acc[i][g];
        }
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
        let mut sums = [[Sums {
            sum: z,
            fma: [z; 3],
        }; GROUPS]; C];
        let mut ys = [[[z; GROUPS]; C]; BLOCK];
        for (start, block) in (0..).step_by(BLOCK).zip(input.chunks(BLOCK)) {
            let ys = &mut ys[..block.len()];
            recur(self, &mut w, ys, block);
            let t = |c: usize| &targets[c][start..start + block.len()];
            let mut c0 = 0;
            while c0 < C {
                if C - c0 >= 2 {
                    score::<2, C>(&mut sums, ys, c0, [t(c0), t(c0 + 1)]);
                    c0 += 2;
                } else {
                    score::<1, C>(&mut sums, ys, c0, [t(c0)]);
                    c0 += 1;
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
            sums.map(|groups| groups.map(|s| [s.sum, s.fma[0], s.fma[1], s.fma[2]].map(values)));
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
