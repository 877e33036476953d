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
//!    channels × two groups in registers (twelve independent chains; one
//!    channel alone, six chains of 4-cycle FMAs, keeps the two units only
//!    75 % busy) and one `Σs`, and the other three `Σs`, for which no
//!    register is left, in memory, advanced four samples at a time (so
//!    that the store–load round trip does not bound them). A lone channel keeps all its sums
//!    in registers. Each pass is a function of its own (not inlined), so
//!    that its registers are allocated for it alone.
//!
//! Measured on Zen 3 by `cargo bench --bench fit -- --cycles` (the README
//! has the figures): with the compiler's allocation the recurrence alone
//! ran at about 4.1 cycles per sample and set against the 3.75 of its FMAs
//! (it read 29 of its 30 coefficient vectors per group and sample from
//! memory, one 256-bit load per FMA, which is about all the load units
//! give); the 2-DOF model on two channels, the grid's case, now runs it in
//! assembly ([`recur_4x2`]: no register copies, three coefficients held,
//! 57 loads per sample instead of 59), 2 % faster over the whole call. The
//! scoring runs at about 0.85 against 0.75. Tried and slower: the sums in
//! the recurrence's loop (spills), a separate pass for `Σs` (latency-bound:
//! four chains of 3-cycle adds), blocks of 32 or 128 (and, with the
//! assembly recurrence, of 96 or 192: no faster), the memory `Σs` advanced
//! eight samples at a time instead of four (6 % slower).
//!
//! Every accumulator sees the same operations in the same sample order as
//! in [`Kernel::run`] and [`crate::metrics::SimSums::push`] (each a fused
//! multiply–add, a product, a sum or a difference, all exactly rounded), so
//! the bits are the same as the portable kernel's and the scalar path's
//! (a test checks it on random parameter sets).
//!
//! Hand-written with `std::arch` intrinsics, the two-channel scoring loop
//! and the 2-DOF two-channel recurrence in assembly: the compiler's vectoriser gives neither this register use
//! nor this schedule from portable code (a four-lane version of the
//! portable loop ran at 15 cycles).

use super::{Kernel, Lane, LANES};
use crate::metrics::SimSums;
use std::any::Any;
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
    // The 2-DOF model scored on two channels (the grid's case) in
    // assembly, three samples at a time; the last samples (fewer than
    // three) below.
    let done = match (kernel as &dyn Any).downcast_ref::<Kernel<4, 2>>() {
        Some(k) => {
            let w = (w as &mut dyn Any)
                .downcast_mut::<[[__m256d; 4]; GROUPS]>()
                .expect("N = 4 with the kernel's N");
            // SAFETY: C = 2 (the kernel is a `Kernel<4, 2>`), so `ys` holds
            // `Outputs<2>`; `block.len() <= ys.len()` (one output per sample).
            assert!(block.len() <= ys.len(), "one output per sample");
            unsafe { recur_4x2(k, w, ys.as_mut_ptr().cast(), block) }
        }
        None => 0,
    };
    let (ys, block) = (&mut ys[done..], &block[done..]);
    let mut w_ = *w;
    // One coefficient (the last group's first feed-through) in a register:
    // one load less per sample (the loads nearly bound this loop, module
    // docs). The compiler holds no second one without a spill.
    let d_last = group(&kernel.d[0], GROUPS - 1);
    for (y_k, &u) in ys.iter_mut().zip(block) {
        let k = opaque(kernel);
        let u = _mm256_set1_pd(u);
        for g in 0..GROUPS {
            for c in 0..C {
                let d = match (c, g) {
                    (0, g) if g == GROUPS - 1 => d_last,
                    _ => group(&k.d[c], g),
                };
                let mut y = _mm256_mul_pd(d, u);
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

// Long: one inline-assembly loop whose register allocation (states, coefficients in ymm12–14) spans the whole body; pieces would spill what it keeps in registers.
/// [`recur`] for four states and two channels (the 2-DOF model on its two
/// sites) over the first `3 * (block.len() / 3)` samples of `block`, in
/// assembly; returns that count. The compiler's allocation of the loop
/// above copies the old states to spare registers and holds one
/// coefficient; here the states of the two groups and the four new ones of
/// the group being advanced rotate through three sets of four registers
/// (ymm0–3, ymm4–7, ymm8–11: a group's new states go to the free set, its
/// old set is freed; after three samples each set is back), so that no
/// copy is made and three coefficients stay in registers (ymm12–14: the
/// second group's feed-throughs `d` and first input term `h[0]`): 57
/// coefficient loads per sample instead of 59. The operations and their
/// order per value are those of the loop above.
///
/// # Safety
/// The CPU must support AVX2 and FMA; `ys` must be valid for writes of
/// `block.len()` outputs, 32-byte aligned.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
unsafe fn recur_4x2(
    kernel: &Kernel<4, 2>,
    w: &mut [[__m256d; 4]; GROUPS],
    ys: *mut Outputs<2>,
    block: &[f64],
) -> usize {
    let triples = block.len() / 3;
    if triples == 0 {
        return 0;
    }
    let held = [
        group(&kernel.d[0], 1),
        group(&kernel.d[1], 1),
        group(&kernel.h[0], 1),
    ];
    let [[a0, a1, a2, a3], [b0, b1, b2, b3]] = w;
    // SAFETY: the loop reads `3 * triples` samples of `block` and the
    // coefficients of `kernel` (at its fields' offsets, each `Lane` 64-byte
    // aligned, group 1 at +32), writes `3 * triples` outputs to `ys` (128
    // bytes each: channel c, group g at 64 c + 32 g) and only the
    // registers named.
    unsafe {
        std::arch::asm!(
            // One group (`g`: byte offset 0 or 32) over one sample (outputs
            // at `ys` + `o`): old states in `w0`–`w3`, new ones into
            // `n0`–`n3` (first the two outputs, in `n0` and `n1`); `d0`,
            // `d1`, `h0`: those coefficients' operands.
            ".macro biodyn_group g, o, w0, w1, w2, w3, n0, n1, n2, n3, d0, d1, h0",
            "vmulpd \\n0, ymm15, \\d0",
            "vmulpd \\n1, ymm15, \\d1",
            "vfmadd231pd \\n0, \\w0, ymmword ptr [{k} + {cy} + \\g]",
            "vfmadd231pd \\n1, \\w0, ymmword ptr [{k} + {cy} + 256 + \\g]",
            "vfmadd231pd \\n0, \\w1, ymmword ptr [{k} + {cy} + 64 + \\g]",
            "vfmadd231pd \\n1, \\w1, ymmword ptr [{k} + {cy} + 320 + \\g]",
            "vfmadd231pd \\n0, \\w2, ymmword ptr [{k} + {cy} + 128 + \\g]",
            "vfmadd231pd \\n1, \\w2, ymmword ptr [{k} + {cy} + 384 + \\g]",
            "vfmadd231pd \\n0, \\w3, ymmword ptr [{k} + {cy} + 192 + \\g]",
            "vfmadd231pd \\n1, \\w3, ymmword ptr [{k} + {cy} + 448 + \\g]",
            "vmovapd ymmword ptr [{y} + \\o + \\g], \\n0",
            "vmovapd ymmword ptr [{y} + \\o + 64 + \\g], \\n1",
            "vmulpd \\n0, ymm15, \\h0",
            "vmulpd \\n1, ymm15, ymmword ptr [{k} + {h} + 64 + \\g]",
            "vmulpd \\n2, ymm15, ymmword ptr [{k} + {h} + 128 + \\g]",
            "vmulpd \\n3, ymm15, ymmword ptr [{k} + {h} + 192 + \\g]",
            "vfmadd231pd \\n0, \\w0, ymmword ptr [{k} + {phi} + 0 + \\g]",
            "vfmadd231pd \\n1, \\w0, ymmword ptr [{k} + {phi} + 256 + \\g]",
            "vfmadd231pd \\n2, \\w0, ymmword ptr [{k} + {phi} + 512 + \\g]",
            "vfmadd231pd \\n3, \\w0, ymmword ptr [{k} + {phi} + 768 + \\g]",
            "vfmadd231pd \\n0, \\w1, ymmword ptr [{k} + {phi} + 64 + \\g]",
            "vfmadd231pd \\n1, \\w1, ymmword ptr [{k} + {phi} + 320 + \\g]",
            "vfmadd231pd \\n2, \\w1, ymmword ptr [{k} + {phi} + 576 + \\g]",
            "vfmadd231pd \\n3, \\w1, ymmword ptr [{k} + {phi} + 832 + \\g]",
            "vfmadd231pd \\n0, \\w2, ymmword ptr [{k} + {phi} + 128 + \\g]",
            "vfmadd231pd \\n1, \\w2, ymmword ptr [{k} + {phi} + 384 + \\g]",
            "vfmadd231pd \\n2, \\w2, ymmword ptr [{k} + {phi} + 640 + \\g]",
            "vfmadd231pd \\n3, \\w2, ymmword ptr [{k} + {phi} + 896 + \\g]",
            "vfmadd231pd \\n0, \\w3, ymmword ptr [{k} + {phi} + 192 + \\g]",
            "vfmadd231pd \\n1, \\w3, ymmword ptr [{k} + {phi} + 448 + \\g]",
            "vfmadd231pd \\n2, \\w3, ymmword ptr [{k} + {phi} + 704 + \\g]",
            "vfmadd231pd \\n3, \\w3, ymmword ptr [{k} + {phi} + 960 + \\g]",
            ".endm",
            // One sample (`s`: 0, 1, 2 of the three): group 0 from `a` to
            // `c`, group 1 from `b` to `a`.
            ".macro biodyn_sample s, a0, a1, a2, a3, b0, b1, b2, b3, c0, c1, c2, c3",
            "vbroadcastsd ymm15, qword ptr [{u} + 8 * \\s]",
            "biodyn_group 0, 128*\\s, \\a0, \\a1, \\a2, \\a3, \\c0, \\c1, \\c2, \\c3, \"ymmword ptr [{k} + {d}]\", \"ymmword ptr [{k} + {d} + 64]\", \"ymmword ptr [{k} + {h}]\"",
            "biodyn_group 32, 128*\\s, \\b0, \\b1, \\b2, \\b3, \\a0, \\a1, \\a2, \\a3, ymm12, ymm13, ymm14",
            ".endm",
            "2:",
            "biodyn_sample 0, ymm0, ymm1, ymm2, ymm3, ymm4, ymm5, ymm6, ymm7, ymm8, ymm9, ymm10, ymm11",
            "biodyn_sample 1, ymm8, ymm9, ymm10, ymm11, ymm0, ymm1, ymm2, ymm3, ymm4, ymm5, ymm6, ymm7",
            "biodyn_sample 2, ymm4, ymm5, ymm6, ymm7, ymm8, ymm9, ymm10, ymm11, ymm0, ymm1, ymm2, ymm3",
            "add {y}, 384",
            "add {u}, 24",
            "dec {n}",
            "jnz 2b",
            ".purgem biodyn_sample",
            ".purgem biodyn_group",
            k = in(reg) kernel as *const Kernel<4, 2>,
            y = inout(reg) ys => _,
            u = inout(reg) block.as_ptr() => _,
            n = inout(reg) triples => _,
            phi = const std::mem::offset_of!(Kernel<4, 2>, phi),
            h = const std::mem::offset_of!(Kernel<4, 2>, h),
            cy = const std::mem::offset_of!(Kernel<4, 2>, cy),
            d = const std::mem::offset_of!(Kernel<4, 2>, d),
            inout("ymm0") *a0,
            inout("ymm1") *a1,
            inout("ymm2") *a2,
            inout("ymm3") *a3,
            inout("ymm4") *b0,
            inout("ymm5") *b1,
            inout("ymm6") *b2,
            inout("ymm7") *b3,
            out("ymm8") _,
            out("ymm9") _,
            out("ymm10") _,
            out("ymm11") _,
            in("ymm12") held[0],
            in("ymm13") held[1],
            in("ymm14") held[2],
            out("ymm15") _,
            options(nostack),
        );
    }
    3 * triples
}

/// The three fused sums of [`SimSums::push`] (`Σs²`, `Σs·m`, `Σ(m−s)²`) of
/// output `y` against target `m`.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn push_fma(s: &mut [__m256d; 3], y: __m256d, m: __m256d) {
    s[0] = _mm256_fmadd_pd(y, y, s[0]);
    s[1] = _mm256_fmadd_pd(y, m, s[1]);
    let e = _mm256_sub_pd(m, y);
    s[2] = _mm256_fmadd_pd(e, e, s[2]);
}

/// Pass 2 over one block for channel `c` alone (both groups) against its
/// target `t` (the block's samples): all sums in registers.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
fn score_one<const C: usize>(
    sum: &mut [[__m256d; GROUPS]; C],
    fma: &mut [[[__m256d; 3]; GROUPS]; C],
    ys: &[Outputs<C>],
    c: usize,
    t: &[f64],
) {
    let (mut s, mut f) = (sum[c], fma[c]);
    for (y_k, &m) in ys.iter().zip(t) {
        let m = _mm256_set1_pd(m);
        for g in 0..GROUPS {
            s[g] = _mm256_add_pd(s[g], y_k[c][g]);
            push_fma(&mut f[g], y_k[c][g], m);
        }
    }
    (sum[c], fma[c]) = (s, f);
}

// Long: one asm block over its fixed register allocation (twelve fused sums and one Σs held in ymm registers across the loop); split, the registers would not survive between the pieces.
/// Pass 2 over one block for channels `c` and `c + 1` (both groups)
/// against their targets `t`: the twelve fused sums and one `Σs` in
/// registers, the other three `Σs` in `sum` (memory, no register being
/// left), advanced four samples at a time so that the store–load round
/// trip does not bound them.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
fn score_two<const C: usize>(
    sum: &mut [[__m256d; GROUPS]; C],
    fma: &mut [[[__m256d; 3]; GROUPS]; C],
    ys: &[Outputs<C>],
    c: usize,
    t: [&[f64]; 2],
) {
    assert!(GROUPS == 2 && c + 1 < C, "two channels of two groups");
    assert!(
        t.iter().all(|t| t.len() == ys.len()),
        "one target per output"
    );
    let quads = ys.len() / 4;
    if quads > 0 {
        let (f0, f1) = fma[c..].split_at_mut(1);
        let (f0, f1) = (&mut f0[0], &mut f1[0]);
        // Written out in assembly: the compiler's allocation of these 16
        // registers spilled two of the sums (1 % slower overall). Per sample
        // and channel: the target broadcast (ymm12), then per group the
        // output (ymm13) into Σs² and Σs·m, m − s in its place, and that
        // into Σ(m−s)², as `push_fma` does; the first Σs in the last
        // register (ymm15), the other three in memory: every four samples
        // each (ymm14) from memory, plus the four outputs in sample order,
        // and back.
        // SAFETY: the loop reads `4 * quads` samples of `ys` (the outputs
        // of channels `c` and `c + 1`, 32-byte aligned, at byte offsets 0,
        // 32, 64 and 96 from channel `c`'s, since GROUPS = 2) and of each
        // target, all in bounds (checked above), and writes only the
        // registers named and `sum[c]`, `sum[c + 1]` (at the same offsets;
        // `sum[c][0]`, also in ymm15, is written back after the loop).
        unsafe {
            std::arch::asm!(
                "2:",
                ".irp k, 0, 1, 2, 3",
                "vbroadcastsd ymm12, qword ptr [{t0} + 8*\\k]",
                "vmovapd ymm13, ymmword ptr [{y} + {stride}*\\k]",
                "vaddpd ymm15, ymm15, ymm13",
                "vfmadd231pd ymm0, ymm13, ymm13",
                "vfmadd231pd ymm1, ymm13, ymm12",
                "vsubpd ymm13, ymm12, ymm13",
                "vfmadd231pd ymm2, ymm13, ymm13",
                "vmovapd ymm13, ymmword ptr [{y} + {stride}*\\k + 32]",
                "vfmadd231pd ymm3, ymm13, ymm13",
                "vfmadd231pd ymm4, ymm13, ymm12",
                "vsubpd ymm13, ymm12, ymm13",
                "vfmadd231pd ymm5, ymm13, ymm13",
                "vbroadcastsd ymm12, qword ptr [{t1} + 8*\\k]",
                "vmovapd ymm13, ymmword ptr [{y} + {stride}*\\k + 64]",
                "vfmadd231pd ymm6, ymm13, ymm13",
                "vfmadd231pd ymm7, ymm13, ymm12",
                "vsubpd ymm13, ymm12, ymm13",
                "vfmadd231pd ymm8, ymm13, ymm13",
                "vmovapd ymm13, ymmword ptr [{y} + {stride}*\\k + 96]",
                "vfmadd231pd ymm9, ymm13, ymm13",
                "vfmadd231pd ymm10, ymm13, ymm12",
                "vsubpd ymm13, ymm12, ymm13",
                "vfmadd231pd ymm11, ymm13, ymm13",
                ".endr",
                ".irp p, 32, 64, 96",
                "vmovapd ymm14, ymmword ptr [{s} + \\p]",
                "vaddpd ymm14, ymm14, ymmword ptr [{y} + \\p]",
                "vaddpd ymm14, ymm14, ymmword ptr [{y} + {stride} + \\p]",
                "vaddpd ymm14, ymm14, ymmword ptr [{y} + {stride}*2 + \\p]",
                "vaddpd ymm14, ymm14, ymmword ptr [{y} + {stride}*3 + \\p]",
                "vmovapd ymmword ptr [{s} + \\p], ymm14",
                ".endr",
                "add {y}, {stride4}",
                "add {t0}, 32",
                "add {t1}, 32",
                "dec {n}",
                "jnz 2b",
                y = inout(reg) ys.as_ptr().cast::<u8>().add(64 * c) => _,
                t0 = inout(reg) t[0].as_ptr() => _,
                t1 = inout(reg) t[1].as_ptr() => _,
                n = inout(reg) quads => _,
                s = in(reg) sum[c..].as_mut_ptr().cast::<__m256d>(),
                stride = const 64 * C,
                stride4 = const 256 * C,
                inout("ymm0") f0[0][0],
                inout("ymm1") f0[0][1],
                inout("ymm2") f0[0][2],
                inout("ymm3") f0[1][0],
                inout("ymm4") f0[1][1],
                inout("ymm5") f0[1][2],
                inout("ymm6") f1[0][0],
                inout("ymm7") f1[0][1],
                inout("ymm8") f1[0][2],
                inout("ymm9") f1[1][0],
                inout("ymm10") f1[1][1],
                inout("ymm11") f1[1][2],
                out("ymm12") _,
                out("ymm13") _,
                out("ymm14") _,
                inout("ymm15") sum[c][0],
                options(nostack),
            );
        }
    }
    // The last samples (fewer than four), one channel after the other: the
    // channels' sums are independent.
    let rest = 4 * quads;
    for (i, t) in t.iter().enumerate() {
        score_one(sum, fma, &ys[rest..], c + i, &t[rest..]);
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
        let mut sum = [[z; GROUPS]; C];
        let mut fma = [[[z; 3]; GROUPS]; C];
        let mut ys = [[[z; GROUPS]; C]; BLOCK];
        for (start, block) in (0..).step_by(BLOCK).zip(input.chunks(BLOCK)) {
            let ys = &mut ys[..block.len()];
            recur(self, &mut w, ys, block);
            let t = |c: usize| &targets[c][start..start + block.len()];
            let mut c = 0;
            while c < C {
                if c + 1 < C {
                    score_two(&mut sum, &mut fma, ys, c, [t(c), t(c + 1)]);
                    c += 2;
                } else {
                    score_one(&mut sum, &mut fma, ys, c, t(c));
                    c += 1;
                }
            }
        }
        let values = |v: __m256d| {
            let mut a = [0.0; WIDTH];
            // SAFETY: `a` holds four values.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), v) };
            a
        };
        let sums: [[[[f64; WIDTH]; 4]; GROUPS]; C] = std::array::from_fn(|c| {
            std::array::from_fn(|g| {
                let f = fma[c][g];
                [sum[c][g], f[0], f[1], f[2]].map(values)
            })
        });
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
