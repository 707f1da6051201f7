//! ACER's trust region on the policy's mean (docs/algorithm.md, Losses, *option* `trust_region`;
//! beyond the paper, a remedy for the stability issue). Pure functions of one step's arrays.
//!
//! Notation: `μ` the policy's mean at a step (after the mean map), `μ̄` the **average policy**'s
//! (an exponential moving average of the policy's parameters, `θ̄ ← α·θ̄ + (1 − α)·θ` after every
//! update), `σ²` the fixed variance of both Gaussians, `δ` the trust region's size. With equal
//! covariances `KL(π̄ ‖ π) = |μ − μ̄|² / (2σ²)`, whose gradient in `μ` is `k = (μ − μ̄)/σ²`.
//!
//! The policy's objective gradient at the step, `g = −∂L/∂μ`, is replaced by the closest vector
//! `z` (in `‖·‖₂`) with `kᵀz ≤ δ`, which is
//! `z = g − max(0, (kᵀg − δ) / ‖k‖²)·k`:
//! a step along `z` raises the KL to the average policy by at most `δ` to first order, so the
//! policy cannot run away from where it has recently been in one update — ACER's answer to the
//! collapse the stability diagnosis measured (the ratios falling as the policy leaves its replay).

/// `k = (μ − μ̄)/σ²`, the gradient in `μ` of `KL(π̄ ‖ π)` for Gaussians of variance `σ²`.
pub fn kl_gradient(mu: &[f64], mu_average: &[f64], variance: f64, k: &mut [f64]) {
    for ((k, &m), &a) in k.iter_mut().zip(mu).zip(mu_average) {
        *k = (m - a) / variance;
    }
}

/// Project the loss gradient `d_mu = ∂L/∂μ = −g` of one step onto the trust region in place:
/// `d_mu ← −z = d_mu + max(0, (−kᵀd_mu − δ) / ‖k‖²)·k`. Unchanged when `k = 0` (the policy
/// is at the average: no direction leaves it faster than another) or when the step already
/// keeps `kᵀg ≤ δ`. Returns the correction's scale `max(0, …)` (0 where nothing changed).
pub fn project_onto_trust_region(d_mu: &mut [f64], k: &[f64], delta: f64) -> f64 {
    let k_squared: f64 = k.iter().map(|x| x * x).sum();
    if k_squared == 0.0 {
        return 0.0;
    }
    let k_dot_g: f64 = -k.iter().zip(d_mu.iter()).map(|(k, d)| k * d).sum::<f64>();
    let scale = ((k_dot_g - delta) / k_squared).max(0.0);
    if scale > 0.0 {
        for (d, &k) in d_mu.iter_mut().zip(k) {
            *d += scale * k;
        }
    }
    scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn the_kl_gradient_is_the_derivative_of_the_gaussian_kl() {
        // KL(π̄ ‖ π) = |μ − μ̄|²/(2σ²), differentiated by central differences.
        let (mu, average, variance) = ([0.3, -1.2, 2.0], [0.1, 0.4, 2.5], 0.1);
        let kl = |m: &[f64]| m.iter().zip(&average).map(|(m, a)| (m - a) * (m - a)).sum::<f64>() / (2.0 * variance);
        let mut k = [0.0; 3];
        kl_gradient(&mu, &average, variance, &mut k);
        for i in 0..3 {
            let h = 1e-6;
            let (mut up, mut down) = (mu, mu);
            up[i] += h;
            down[i] -= h;
            let numeric = (kl(&up) - kl(&down)) / (2.0 * h);
            assert!((numeric - k[i]).abs() < 1e-5, "dimension {i}: {numeric} vs {}", k[i]);
        }
    }

    #[test]
    fn the_projection_is_the_closest_gradient_inside_the_region() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..1000 {
            let d = rng.random_range(1..7usize);
            let k: Vec<f64> = (0..d).map(|_| rng.random_range(-3.0..3.0)).collect();
            let d_mu: Vec<f64> = (0..d).map(|_| rng.random_range(-3.0..3.0)).collect();
            let delta = rng.random_range(0.0..2.0);
            let g: Vec<f64> = d_mu.iter().map(|x| -x).collect();
            let mut projected = d_mu.clone();
            let scale = project_onto_trust_region(&mut projected, &k, delta);
            let z: Vec<f64> = projected.iter().map(|x| -x).collect();
            if dot(&k, &g) <= delta {
                assert_eq!(scale, 0.0);
                assert_eq!(projected, d_mu, "inside the region the gradient is kept");
            } else {
                // On the boundary kᵀz = δ, and z − g is along k (the closest point of a half-space).
                assert!((dot(&k, &z) - delta).abs() < 1e-9, "kᵀz = {} vs δ = {delta}", dot(&k, &z));
                let diff: Vec<f64> = z.iter().zip(&g).map(|(z, g)| z - g).collect();
                let along = dot(&diff, &k) / dot(&k, &k);
                for (x, kk) in diff.iter().zip(&k) {
                    assert!((x - along * kk).abs() < 1e-9, "z − g is not parallel to k");
                }
                assert!(along < 0.0, "the correction pulls back towards the average");
            }
        }
    }

    #[test]
    fn at_the_average_policy_nothing_changes() {
        let mut d_mu = [1.0, -2.0];
        assert_eq!(project_onto_trust_region(&mut d_mu, &[0.0, 0.0], 0.0), 0.0);
        assert_eq!(d_mu, [1.0, -2.0]);
    }
}
