//! The per-step recurrent product of the LSTM, `C[m, n] (+)= A[m, k]·B`, with `B` (W_hhᵀ
//! forward, W_hh backward) packed once per pass into column panels instead of once per step
//! (which is what a general gemm does, and what dominated the small per-step products).
//!
//! Register-blocked micro-kernel over `MR` rows × `NR` columns with fused multiply-adds,
//! written in plain Rust and compiled per instruction set (AVX-512: 8 × 32 for `f32`; AVX2 and
//! others: 4 × 16).

use crate::float::Float;
#[cfg(target_arch = "x86_64")]
use crate::float::{has_avx2, has_avx512};

/// A right-hand side `B` `[k, n]` packed in panels of `nr` columns: panel `j` holds, for each
/// `kk`, `B[kk, j·nr .. j·nr + nr]` (zero past `n`).
#[derive(Clone, Debug, Default)]
pub struct PackedB<F> {
    k: usize,
    n: usize,
    nr: usize,
    data: Vec<F>,
}

/// Register blocking (rows, columns) used on this CPU for `F`.
fn blocking<F: Float>() -> (usize, usize) {
    #[cfg(target_arch = "x86_64")]
    if F::BYTES == 4 && has_avx512() {
        return (8, 32);
    }
    (4, 16)
}

impl<F: Float> PackedB<F> {
    /// Makes room for packing a `[k, n]` right-hand side without allocating.
    pub fn reserve(&mut self, k: usize, n: usize) {
        let (_, nr) = blocking::<F>();
        let want = n.div_ceil(nr) * k * nr;
        self.data.reserve(want.saturating_sub(self.data.len()));
    }

    /// Packs `B` `[k, n]`, given as `b` row-major `[k, n]`, or with `trans` as `b` row-major
    /// `[n, k]` (i.e. `B = bᵀ`).
    pub fn pack(&mut self, k: usize, n: usize, b: &[F], trans: bool) {
        let (_, nr) = blocking::<F>();
        let panels = n.div_ceil(nr);
        self.k = k;
        self.n = n;
        self.nr = nr;
        self.data.clear();
        self.data.resize(panels * k * nr, F::ZERO);
        for j in 0..panels {
            for kk in 0..k {
                let dst = &mut self.data[(j * k + kk) * nr..(j * k + kk + 1) * nr];
                for (c, d) in dst.iter_mut().enumerate() {
                    let col = j * nr + c;
                    if col < n {
                        *d = if trans { b[col * k + kk] } else { b[kk * n + col] };
                    }
                }
            }
        }
    }
}

/// `C[m, n] = A[m, k]·B` (or `C += A·B` with `accumulate`); `A` and `C` row-major contiguous.
pub fn gemm_packed<F: Float>(m: usize, a: &[F], bp: &PackedB<F>, c: &mut [F], accumulate: bool) {
    let (k, n) = (bp.k, bp.n);
    assert!(a.len() >= m * k && c.len() >= m * n, "gemm_packed: operands too short");
    if m == 0 || n == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if F::BYTES == 4 && has_avx512() && bp.nr == 32 {
            // SAFETY: features detected at run time.
            return unsafe { run_avx512::<F>(m, a, bp, c, accumulate) };
        }
        if has_avx2() && bp.nr == 16 {
            // SAFETY: features detected at run time.
            return unsafe { run_avx2::<F>(m, a, bp, c, accumulate) };
        }
    }
    match bp.nr {
        32 => run::<F, 8, 32>(m, a, bp, c, accumulate),
        _ => run::<F, 4, 16>(m, a, bp, c, accumulate),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
unsafe fn run_avx512<F: Float>(m: usize, a: &[F], bp: &PackedB<F>, c: &mut [F], accumulate: bool) {
    run::<F, 8, 32>(m, a, bp, c, accumulate)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,fma")]
unsafe fn run_avx2<F: Float>(m: usize, a: &[F], bp: &PackedB<F>, c: &mut [F], accumulate: bool) {
    run::<F, 4, 16>(m, a, bp, c, accumulate)
}

#[inline(always)]
fn run<F: Float, const MR: usize, const NR: usize>(m: usize, a: &[F], bp: &PackedB<F>, c: &mut [F], accumulate: bool) {
    let (k, n) = (bp.k, bp.n);
    debug_assert_eq!(bp.nr, NR);
    // Row blocks outside, panels inside: a block of A stays in L1 while B (a few panels) streams
    // from L2.
    let panels = n.div_ceil(NR);
    let mut r = 0;
    while r < m {
        let rows = if r + MR <= m { MR } else { 1 };
        for j in 0..panels {
            let panel = &bp.data[j * k * NR..(j + 1) * k * NR];
            let (c0, cols) = (j * NR, NR.min(n - j * NR));
            if rows == MR {
                micro::<F, MR, NR>(k, &a[r * k..(r + MR) * k], panel, &mut c[r * n..], n, c0, cols, accumulate);
            } else {
                micro::<F, 1, NR>(k, &a[r * k..(r + 1) * k], panel, &mut c[r * n..], n, c0, cols, accumulate);
            }
        }
        r += rows;
    }
}

/// One `MR × NR` tile of `A·B` (the accumulators stay in registers through the `k` loop).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn micro_tile<F: Float, const MR: usize, const NR: usize>(k: usize, a: &[F], panel: &[F]) -> [[F; NR]; MR] {
    assert!(a.len() >= MR * k && panel.len() >= k * NR);
    let mut acc = [[F::ZERO; NR]; MR];
    for kk in 0..k {
        // SAFETY: kk < k, r < MR, cc < NR and the lengths were checked above.
        let b: [F; NR] = std::array::from_fn(|cc| unsafe { *panel.get_unchecked(kk * NR + cc) });
        for r in 0..MR {
            let av = unsafe { *a.get_unchecked(r * k + kk) };
            for cc in 0..NR {
                acc[r][cc] = av.mul_add(b[cc], acc[r][cc]);
            }
        }
    }
    acc
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn micro<F: Float, const MR: usize, const NR: usize>(k: usize, a: &[F], panel: &[F], c: &mut [F], ldc: usize, c0: usize, cols: usize, accumulate: bool) {
    let acc = micro_tile::<F, MR, NR>(k, a, panel);
    for (r, acc_r) in acc.iter().enumerate() {
        let dst = &mut c[r * ldc + c0..r * ldc + c0 + cols];
        if accumulate {
            for (d, &v) in dst.iter_mut().zip(acc_r) {
                *d += v;
            }
        } else {
            dst.copy_from_slice(&acc_r[..cols]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_gemm() {
        for (m, k, n) in [(1, 3, 5), (9, 7, 33), (32, 64, 256), (13, 256, 64), (8, 4, 16)] {
            let a: Vec<f64> = (0..m * k).map(|i| ((i * 7919) % 97) as f64 / 97.0 - 0.5).collect();
            let b: Vec<f64> = (0..k * n).map(|i| ((i * 104729) % 89) as f64 / 89.0 - 0.5).collect();
            let bt: Vec<f64> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
            let mut want = vec![0.25; m * n];
            crate::float::gemm(m, k, n, 1.0, &a, false, &b, false, 1.0, &mut want);
            for (src, trans) in [(&b, false), (&bt, true)] {
                let mut bp = PackedB::default();
                bp.pack(k, n, src, trans);
                let mut got = vec![0.25; m * n];
                gemm_packed(m, &a, &bp, &mut got, true);
                for (g, w) in got.iter().zip(&want) {
                    assert!((g - w).abs() < 1e-12, "{m}x{k}x{n}: {g} vs {w}");
                }
                let mut got = vec![f64::NAN; m * n];
                gemm_packed(m, &a, &bp, &mut got, false);
                for (g, w) in got.iter().zip(&want) {
                    assert!((g + 0.25 - w).abs() < 1e-12);
                }
            }
        }
    }
}
