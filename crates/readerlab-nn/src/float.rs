//! The element type: one trait, [`Float`], implemented for `f32` (training) and `f64`
//! (finite-difference gradient checks), so the same layer code runs in both precisions.
//!
//! Besides arithmetic it carries the two pieces that differ by precision: the matrix product
//! (`matrixmultiply::sgemm` / `dgemm`) and the gate nonlinearities. For `f64`, `sigmoid` and
//! `tanh` are the standard library's (accurate to the last bit, what a gradient check needs).
//! For `f32` they are branch-free approximations that the compiler vectorises (absolute error
//! below 2e-7 over the whole real line, relative error below 1e-6 away from zero), because the
//! LSTM evaluates some 10⁶ of them per forward pass.

use std::fmt::{Debug, Display};
use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point element type: `f32` or `f64`.
pub trait Float:
    Copy
    + Default
    + PartialOrd
    + Debug
    + Display
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Sum
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Size of one element in bytes.
    const BYTES: usize;
    /// The safetensors dtype of this type.
    const DTYPE: safetensors::Dtype;

    /// Conversion from `f64` (rounding to nearest for `f32`).
    fn from_f64(x: f64) -> Self;
    /// Conversion to `f64` (exact).
    fn to_f64(self) -> f64;
    /// `e^x` (standard library).
    fn exp(self) -> Self;
    /// Natural logarithm (standard library).
    fn ln(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// Logistic sigmoid `1/(1+e^{-x})`, as used for the LSTM gates (fast for `f32`).
    fn sigmoid(self) -> Self;
    /// Hyperbolic tangent, as used for the LSTM cell (fast for `f32`).
    fn tanh(self) -> Self;
    /// `self·a + b` with a single rounding (an FMA instruction inside the crate's vector kernels;
    /// a library call on CPUs without FMA).
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `max(self, 0)`, written so that it vectorises.
    #[inline(always)]
    fn relu(self) -> Self {
        if self > Self::ZERO { self } else { Self::ZERO }
    }
    /// Appends the little-endian bytes of `self`.
    fn extend_le_bytes(self, out: &mut Vec<u8>);
    /// Reads one value from `Self::BYTES` little-endian bytes.
    fn from_le_slice(bytes: &[u8]) -> Self;

    /// `C ← α·A·B + β·C` on raw strided pointers (`matrixmultiply`'s convention).
    ///
    /// # Safety
    /// The pointers and strides must describe valid, non-overlapping (for C) matrices of the
    /// given sizes.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    );
}

impl Float for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const BYTES: usize = 8;
    const DTYPE: safetensors::Dtype = safetensors::Dtype::F64;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn sigmoid(self) -> Self {
        1.0 / (1.0 + f64::exp(-self))
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    fn extend_le_bytes(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn from_le_slice(bytes: &[u8]) -> Self {
        f64::from_le_bytes(bytes.try_into().expect("8 bytes"))
    }
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded contract.
        unsafe { matrixmultiply::dgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
    }
}

impl Float for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const BYTES: usize = 4;
    const DTYPE: safetensors::Dtype = safetensors::Dtype::F32;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f32::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f32::ln(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f32::mul_add(self, a, b)
    }
    #[inline(always)]
    fn sigmoid(self) -> Self {
        1.0 / (1.0 + fast_exp_f32(-self))
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        fast_tanh_f32(self)
    }
    fn extend_le_bytes(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn from_le_slice(bytes: &[u8]) -> Self {
        f32::from_le_bytes(bytes.try_into().expect("4 bytes"))
    }
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded contract.
        unsafe { matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
    }
}

/// `e^x` for `f32`, branch-free (Cephes `expf` polynomial, range reduction by the
/// 1.5·2²³ rounding trick), so that loops over it vectorise. Inputs are clamped to
/// [-87.3, 88.3]: the result saturates near `f32::MIN_POSITIVE` and 2·10³⁸ instead of
/// reaching 0 or ∞. Relative error about 2 ulp. Uses fused multiply-adds: fast inside the
/// crate's kernels (compiled with FMA), slow elsewhere on CPUs without FMA.
#[inline(always)]
#[allow(clippy::manual_clamp, clippy::excessive_precision)]
pub fn fast_exp_f32(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23
    let x = x.max(-87.3).min(88.3);
    let t = x.mul_add(std::f32::consts::LOG2_E, MAGIC);
    let n = t - MAGIC; // round(x·log2 e)
    let r = n.mul_add(-0.693_359_4, x);
    let r = n.mul_add(2.121_944_4e-4, r);
    let mut p = 1.987_569_1e-4_f32;
    p = p.mul_add(r, 1.398_199_9e-3);
    p = p.mul_add(r, 8.333_452e-3);
    p = p.mul_add(r, 4.166_579_6e-2);
    p = p.mul_add(r, 1.666_666_5e-1);
    p = p.mul_add(r, 5.000_000_1e-1);
    let e = (p * r).mul_add(r, r) + 1.0;
    let ni = (t.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    let scale = f32::from_bits((ni.wrapping_add(127) << 23) as u32);
    e * scale
}

/// `tanh(x)` for `f32`, branch-free: an odd polynomial for |x| < 0.625 (Cephes `tanhf`), and
/// `1 - 2/(e^{2|x|}+1)` with the sign restored above.
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub fn fast_tanh_f32(x: f32) -> f32 {
    let ax = x.abs();
    let s = x * x;
    let mut p = -5.704_988_7e-3_f32;
    p = p.mul_add(s, 2.063_908_9e-2);
    p = p.mul_add(s, -5.373_971_6e-2);
    p = p.mul_add(s, 1.333_144_2e-1);
    p = p.mul_add(s, -3.333_328_2e-1);
    let small = (p * s).mul_add(x, x);
    let big = 1.0 - 2.0 / (fast_exp_f32(2.0 * ax) + 1.0);
    let big = f32::from_bits(big.to_bits() | (x.to_bits() & 0x8000_0000));
    if ax < 0.625 { small } else { big }
}

/// `C[m,n] ← α·op(A)·op(B) + β·C` on row-major contiguous matrices, where `op(A)` is `A`
/// (stored `[m, k]`) or, with `trans_a`, `Aᵀ` (stored `[k, m]`); likewise `B` (`[k, n]` or,
/// transposed, stored `[n, k]`). With β = 0, `C` need not be initialised.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn gemm<F: Float>(m: usize, k: usize, n: usize, alpha: F, a: &[F], trans_a: bool, b: &[F], trans_b: bool, beta: F, c: &mut [F]) {
    assert!(a.len() >= m * k, "gemm: A has {} elements, needs {}", a.len(), m * k);
    assert!(b.len() >= k * n, "gemm: B has {} elements, needs {}", b.len(), k * n);
    assert!(c.len() >= m * n, "gemm: C has {} elements, needs {}", c.len(), m * n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        let c = &mut c[..m * n];
        if beta == F::ZERO {
            c.fill(F::ZERO);
        } else {
            c.iter_mut().for_each(|x| *x *= beta);
        }
        return;
    }
    let (rsa, csa) = if trans_a { (1, m as isize) } else { (k as isize, 1) };
    let (rsb, csb) = if trans_b { (1, k as isize) } else { (n as isize, 1) };
    // SAFETY: the asserts above guarantee the strided extents lie inside the slices, and `c` is
    // a unique borrow.
    unsafe { F::gemm_raw(m, k, n, alpha, a.as_ptr(), rsa, csa, b.as_ptr(), rsb, csb, beta, c.as_mut_ptr(), n as isize, 1) }
}

/// Defines an elementwise kernel `fn name<F: Float>(args)` whose body is compiled three times:
/// for AVX-512, for AVX2 + FMA and for baseline x86-64, the best one being picked at run time
/// (detection is cached). The crate is compiled for baseline x86-64, so without this the loops
/// would use 128-bit vectors. The results are bit-identical on every path: Rust never contracts
/// `a*b + c` into a fused multiply-add and never reorders floating-point sums on its own.
macro_rules! simd_kernel {
    ($(#[$m:meta])* $vis:vis fn $name:ident<$F:ident: Float>($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name<$F: Float>($($arg: $ty),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn imp<$F: Float>($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx,avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn k512<$F: Float>($($arg: $ty),*) { imp($($arg),*) }
                #[target_feature(enable = "avx,avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn k256<$F: Float>($($arg: $ty),*) { imp($($arg),*) }
                if $crate::float::has_avx512() {
                    // SAFETY: the features were detected at run time.
                    return unsafe { k512($($arg),*) };
                }
                if $crate::float::has_avx2() {
                    // SAFETY: the features were detected at run time.
                    return unsafe { k256($($arg),*) };
                }
            }
            imp($($arg),*)
        }
    };
}
pub(crate) use simd_kernel;

/// Runs `f` compiled for the best instruction set available (see [`simd_kernel`]); `f` must be
/// a closure marked `#[inline(always)]` so that its body is compiled in the wrapper's context.
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx,avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
        unsafe fn k512<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        #[target_feature(enable = "avx,avx2,fma")]
        unsafe fn k256<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        if has_avx512() {
            // SAFETY: the features were detected at run time.
            return unsafe { k512(f) };
        }
        if has_avx2() {
            // SAFETY: the features were detected at run time.
            return unsafe { k256(f) };
        }
    }
    f()
}

/// Whether the CPU has the AVX-512 subsets the kernels use (and the environment does not set
/// `READERLAB_NN_NO_AVX512`).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx512() -> bool {
    use std::sync::OnceLock;
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| {
        std::env::var_os("READERLAB_NN_NO_AVX512").is_none()
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && has_avx2()
    })
}

/// Whether the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_matches_std() {
        let mut worst = 0.0f64;
        let mut x = -80.0f32;
        while x < 80.0 {
            let e = fast_exp_f32(x) as f64;
            let r = (x as f64).exp();
            worst = worst.max(((e - r) / r).abs());
            x += 0.0137;
        }
        assert!(worst < 5e-7, "worst relative error {worst}");
        assert!(fast_exp_f32(-1000.0) >= 0.0 && fast_exp_f32(-1000.0) < 1e-37);
        assert!(fast_exp_f32(1000.0).is_finite());
    }

    #[test]
    fn fast_tanh_and_sigmoid_match_std() {
        let (mut worst_abs, mut worst_rel) = (0.0f64, 0.0f64);
        let mut x = -20.0f32;
        while x < 20.0 {
            let t = fast_tanh_f32(x) as f64;
            let r = (x as f64).tanh();
            worst_abs = worst_abs.max((t - r).abs());
            if r.abs() > 1e-3 {
                worst_rel = worst_rel.max(((t - r) / r).abs());
            }
            let s = <f32 as Float>::sigmoid(x) as f64;
            let rs = 1.0 / (1.0 + (-(x as f64)).exp());
            worst_abs = worst_abs.max((s - rs).abs());
            x += 0.00731;
        }
        assert!(worst_abs < 2e-7, "worst absolute error {worst_abs}");
        assert!(worst_rel < 1e-6, "worst relative error {worst_rel}");
        for x in [-1e30f32, -100.0, 100.0, 1e30] {
            assert_eq!(fast_tanh_f32(x), x.signum());
            let s = <f32 as Float>::sigmoid(x);
            assert!((0.0..=1.0).contains(&s));
        }
        assert_eq!(fast_tanh_f32(0.0), 0.0);
    }

    #[test]
    fn gemm_transposes() {
        // A = [[1,2,3],[4,5,6]] (2x3), B = [[1,0],[0,1],[1,1]] (3x2)
        let a = [1.0f64, 2., 3., 4., 5., 6.];
        let at = [1.0f64, 4., 2., 5., 3., 6.];
        let b = [1.0f64, 0., 0., 1., 1., 1.];
        let bt = [1.0f64, 0., 1., 0., 1., 1.];
        let want = [4.0, 5.0, 10.0, 11.0];
        for (aa, ta) in [(&a, false), (&at, true)] {
            for (bb, tb) in [(&b, false), (&bt, true)] {
                let mut c = [1.0f64; 4];
                gemm(2, 3, 2, 1.0, aa, ta, bb, tb, 0.0, &mut c);
                assert_eq!(c, want);
            }
        }
        let mut c = [1.0f64; 4];
        gemm(2, 3, 2, 2.0, &a, false, &b, false, 1.0, &mut c);
        assert_eq!(c, [9.0, 11.0, 21.0, 23.0]);
    }
}
