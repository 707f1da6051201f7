//! Diagonal Gaussian with a fixed variance σ² on every dimension (READER's policy):
//!
//! ```text
//! log π(a|μ) = −|a − μ|² / (2σ²) − (d/2)·log(2πσ²)
//! ∂ log π / ∂μ = (a − μ) / σ²
//! ```
//!
//! Functions work row by row on `[rows, d]` arrays (any leading layout, e.g. `[T, B, d]`).

use crate::float::Float;

/// A Gaussian of fixed variance `sigma2` on each of `d` independent dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedGaussian {
    /// The variance σ² (READER: 0.1).
    pub sigma2: f64,
    /// The action dimension d.
    pub dim: usize,
}

impl FixedGaussian {
    /// # Panics
    /// If `sigma2 <= 0` or `dim == 0`.
    pub fn new(sigma2: f64, dim: usize) -> Self {
        assert!(sigma2 > 0.0, "variance must be positive, got {sigma2}");
        assert!(dim > 0, "dimension must be positive");
        Self { sigma2, dim }
    }

    /// The constant `−(d/2)·log(2πσ²)`.
    pub fn log_norm(&self) -> f64 {
        -0.5 * self.dim as f64 * (2.0 * std::f64::consts::PI * self.sigma2).ln()
    }

    /// The largest density `(2πσ²)^(−d/2)` (at a = μ).
    pub fn max_density(&self) -> f64 {
        self.log_norm().exp()
    }

    /// `log π(a|μ)` for one `d`-vector.
    pub fn log_prob<F: Float>(&self, a: &[F], mu: &[F]) -> F {
        assert_eq!(a.len(), self.dim);
        assert_eq!(mu.len(), self.dim);
        let sq: F = a.iter().zip(mu).map(|(&x, &m)| (x - m) * (x - m)).sum();
        F::from_f64(log_density_of_squared(sq.to_f64(), self.dim, self.sigma2))
    }

    /// `out[r] = log π(a[r]|μ[r])` for every row.
    pub fn log_prob_rows<F: Float>(&self, a: &[F], mu: &[F], out: &mut [F]) {
        let d = self.dim;
        assert_eq!(a.len(), mu.len());
        assert_eq!(a.len(), out.len() * d);
        for ((o, ar), mr) in out.iter_mut().zip(a.chunks_exact(d)).zip(mu.chunks_exact(d)) {
            *o = self.log_prob(ar, mr);
        }
    }

    /// `∂ log π(a|μ)/∂μ = (a − μ)/σ²` for one vector, written into `dmu`.
    pub fn grad_mu<F: Float>(&self, a: &[F], mu: &[F], dmu: &mut [F]) {
        let inv = F::from_f64(1.0 / self.sigma2);
        for ((d, &x), &m) in dmu.iter_mut().zip(a).zip(mu) {
            *d = (x - m) * inv;
        }
    }

    /// Chain rule through the log-density for every row: `dmu[r] += g[r]·(a[r] − μ[r])/σ²`,
    /// where `g[r] = ∂L/∂ log π(a[r]|μ[r])`. Accumulates, so several loss terms can share `dmu`.
    pub fn backward_rows<F: Float>(&self, a: &[F], mu: &[F], g: &[F], dmu: &mut [F]) {
        let d = self.dim;
        assert_eq!(a.len(), mu.len());
        assert_eq!(a.len(), g.len() * d);
        assert_eq!(dmu.len(), a.len());
        let inv = F::from_f64(1.0 / self.sigma2);
        for (((dr, ar), mr), &gr) in dmu.chunks_exact_mut(d).zip(a.chunks_exact(d)).zip(mu.chunks_exact(d)).zip(g) {
            let s = gr * inv;
            for ((dv, &x), &m) in dr.iter_mut().zip(ar).zip(mr) {
                *dv += s * (x - m);
            }
        }
    }

    /// Draws `out = μ + σ·ε`, ε standard normal ([`NormalStream`]), for every element of `mu`.
    pub fn sample<F: Float, R: rand::Rng + ?Sized>(&self, mu: &[F], rng: &mut R, out: &mut [F]) {
        assert_eq!(mu.len(), out.len());
        let sigma = self.sigma2.sqrt();
        let mut normals = NormalStream::default();
        for (o, &m) in out.iter_mut().zip(mu) {
            *o = m + F::from_f64(sigma * normals.next(rng));
        }
    }
}

/// Two independent standard normal draws (Marsaglia's polar method: two uniforms in the unit
/// disc, no trigonometry; on average 1.27 pairs of uniforms per call).
pub fn standard_normal_pair<R: rand::Rng + ?Sized>(rng: &mut R) -> (f64, f64) {
    use rand::RngExt;
    loop {
        let u: f64 = rng.random::<f64>() * 2.0 - 1.0;
        let v: f64 = rng.random::<f64>() * 2.0 - 1.0;
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            let f = (-2.0 * s.ln() / s).sqrt();
            return (u * f, v * f);
        }
    }
}

/// `log π(a|μ) = −|a − μ|²/(2σ²) − (d/2)·log(2πσ²)` of an f32 action about an f64 mean
/// (docs/algorithm.md, Networks: fixed-variance Gaussian policy), in f64: the one log-density the
/// actor (behaviour `log μ`) and the learner (`log π`) both use, so that `ρ = π/μ` is exactly 1
/// for an unchanged policy.
pub fn log_density(action: &[f32], mu: &[f64], variance: f64) -> f64 {
    let squared: f64 = action.iter().zip(mu).map(|(&a, &m)| (a as f64 - m).powi(2)).sum();
    log_density_of_squared(squared, action.len(), variance)
}

/// The same log-density from `|a − μ|²` already summed over the `dim` elements (for a loss
/// that needs the differences themselves too).
pub fn log_density_of_squared(squared: f64, dim: usize, variance: f64) -> f64 {
    -squared / (2.0 * variance) - 0.5 * dim as f64 * (std::f64::consts::TAU * variance).ln()
}

/// `log Φ(x)`, the standard normal distribution function's logarithm, accurate in both tails:
/// from `erfc` (of the upper tail above 0) down to x = −20 (Φ ≈ 3e−89), below that from the asymptotic series
/// `Φ(x) = φ(x)/(−x)·(1 − 1/x² + 3/x⁴ − 15/x⁶ + 105/x⁸ − …)` (relative error under 1e−10 there).
pub fn log_normal_cdf(x: f64) -> f64 {
    if x > 0.0 {
        // Φ near 1: from the small upper tail, without the rounding of 1 − tail.
        (-0.5 * libm::erfc(x / std::f64::consts::SQRT_2)).ln_1p()
    } else if x > -20.0 {
        (0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)).ln()
    } else {
        let r = 1.0 / (x * x);
        let series = 1.0 - r * (1.0 - r * (3.0 - r * (15.0 - r * 105.0)));
        -0.5 * x * x - (-x).ln() - 0.5 * std::f64::consts::TAU.ln() + series.ln()
    }
}

/// `d log Φ(x)/dx = φ(x)/Φ(x)`, from the logarithms (no 0/0 far in the lower tail, where it
/// approaches −x).
pub fn d_log_normal_cdf(x: f64) -> f64 {
    (-0.5 * x * x - 0.5 * std::f64::consts::TAU.ln() - log_normal_cdf(x)).exp()
}

/// The log-probability of one action element that the task clips to `[low, high]`, and its
/// derivative in μ, when the element is at or beyond a bound (docs/algorithm.md, Networks,
/// option `log_density = "clipped"`): every sample beyond a bound becomes the bound, so the
/// element's probability is the Gaussian's mass beyond it, `Φ((μ − high)/σ)` or
/// `Φ((low − μ)/σ)`. `None` inside the bounds, where the density is the Gaussian's.
pub fn clipped_tail(a: f64, mu: f64, sigma: f64, low: f64, high: f64) -> Option<(f64, f64)> {
    if a >= high {
        let x = (mu - high) / sigma;
        Some((log_normal_cdf(x), d_log_normal_cdf(x) / sigma))
    } else if a <= low {
        let x = (low - mu) / sigma;
        Some((log_normal_cdf(x), -d_log_normal_cdf(x) / sigma))
    } else {
        None
    }
}

/// Standard normal draws, one at a time, from pairs of [`standard_normal_pair`]: the second of
/// a pair is kept for the next draw. A stream made fresh for each action vector draws exactly
/// what a loop over the vector's elements would.
#[derive(Clone, Debug, Default)]
pub struct NormalStream {
    spare: Option<f64>,
}

impl NormalStream {
    /// The next draw.
    pub fn next<R: rand::Rng + ?Sized>(&mut self, rng: &mut R) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (z0, z1) = standard_normal_pair(rng);
        self.spare = Some(z1);
        z0
    }
}
