//! The advantage head's kernels: `A(h, a) = linear_out(relu(W_h·h + b_h + W_a·a))` for the K
//! actions of every step, forward and backward, with fixed lanes of partial sums so that the
//! results do not depend on the instruction set.

use crate::float::{Float, simd_kernel};

/// Lanes of the partial sums in the advantage dot products (fixed, so results do not depend
/// on the instruction set).
const L: usize = 16;

/// `y += a·x`.
#[inline(always)]
fn axpy<F: Float>(y: &mut [F], a: F, x: &[F]) {
    for (y, &x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// `Σ_j relu(x[j])·w[j]`, summed in `L` interleaved lanes then pairwise.
#[inline(always)]
fn relu_dot<F: Float>(x: &[F], w: &[F]) -> F {
    let mut acc = [F::ZERO; L];
    let (xc, wc) = (x.chunks_exact(L), w.chunks_exact(L));
    let (xr, wr) = (xc.remainder(), wc.remainder());
    for (xs, ws) in xc.zip(wc) {
        let (xs, ws): (&[F; L], &[F; L]) = (xs.try_into().expect("L"), ws.try_into().expect("L"));
        for l in 0..L {
            acc[l] += xs[l].relu() * ws[l];
        }
    }
    for (l, (&x, &w)) in xr.iter().zip(wr).enumerate() {
        acc[l] += x.relu() * w;
    }
    tree_sum(acc)
}

/// `pre[k, :] = ah_r + Σ_a u[k, a]·W_aᵀ[a, :]` for the `k` actions of one row.
#[inline(always)]
fn adv_pre<F: Float>(hd: usize, ad: usize, ahr: &[F], u: &[F], wa_t: &[F], pre: &mut [F]) {
    for (pk, uk) in pre.chunks_exact_mut(hd).zip(u.chunks_exact(ad)) {
        pk.copy_from_slice(ahr);
        for (a, &ua) in uk.iter().enumerate() {
            axpy(pk, ua, &wa_t[a * hd..(a + 1) * hd]);
        }
    }
}

simd_kernel! {
/// `adv[r, k] = b_o + Σ_j w_o[j]·relu(ah[r, j] + Σ_a u[r, k, a]·W_a[j, a])`; `pre` is `[k, hd]`
/// scratch. Any sizes.
fn adv_forward_any<F: Float>(hd: usize, ad: usize, k: usize, ah: &[F], acts: &[F], wa_t: &[F], wo: &[F], bo: F, pre: &mut [F], adv: &mut [F]) {
    let wo = &wo[..hd];
    for ((ahr, u), out) in ah.chunks_exact(hd).zip(acts.chunks_exact(k * ad)).zip(adv.chunks_exact_mut(k)) {
        adv_pre(hd, ad, ahr, u, wa_t, pre);
        for (o, pk) in out.iter_mut().zip(pre.chunks_exact(hd)) {
            *o = bo + relu_dot(pk, wo);
        }
    }
}
}

/// ∂/∂pre for one action: `gw += g·relu(pre)`, `pre ← g·w_o·[pre > 0]`, `dah += pre`.
#[inline(always)]
fn adv_row_backward<F: Float>(g: F, wo: &[F], pre: &mut [F], gw: &mut [F], dah: &mut [F]) {
    let n = pre.len();
    let (wo, gw, dah) = (&wo[..n], &mut gw[..n], &mut dah[..n]);
    for j in 0..n {
        let x = pre[j];
        gw[j] += g * x.relu();
        let d = if x > F::ZERO { g * wo[j] } else { F::ZERO };
        pre[j] = d;
        dah[j] += d;
    }
}

simd_kernel! {
/// Backward of [`adv_forward`] with ∂L/∂A = (dq, −dq/(k−1), ...): writes `dah`, adds into
/// `dwa_t` (`[ad, hd]`), `gwo` and `dbo[0]`. Rows with dq = 0 are skipped. Any sizes.
fn adv_backward_any<F: Float>(
    hd: usize,
    ad: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    dq: &[F],
    pre: &mut [F],
    dah: &mut [F],
    dwa_t: &mut [F],
    gwo: &mut [F],
    dbo: &mut [F],
) {
    let neg_inv = -F::ONE / F::from_f64((k - 1) as f64);
    for (((ahr, u), dahr), &dqr) in ah.chunks_exact(hd).zip(acts.chunks_exact(k * ad)).zip(dah.chunks_exact_mut(hd)).zip(dq) {
        dahr.fill(F::ZERO);
        if dqr == F::ZERO {
            continue;
        }
        adv_pre(hd, ad, ahr, u, wa_t, pre);
        for (kk, pk) in pre.chunks_exact_mut(hd).enumerate() {
            let g = if kk == 0 { dqr } else { dqr * neg_inv };
            dbo[0] += g;
            adv_row_backward(g, wo, pk, gwo, dahr);
        }
        for (a, dw) in dwa_t.chunks_exact_mut(hd).enumerate() {
            for (pk, uk) in pre.chunks_exact(hd).zip(u.chunks_exact(ad)) {
                axpy(dw, uk[a], pk);
            }
        }
    }
}
}

/// [`adv_forward_any`], or for `hd` a multiple of [`L`] and `ad ≤ 8` a kernel specialised for
/// the action size: [`adv_forward_fast`] (one action at a time, partial sums in registers) or
/// [`adv_forward_part`] (one column block at a time for all actions).
#[allow(clippy::too_many_arguments)]
pub(super) fn adv_forward<F: Float>(hd: usize, ad: usize, k: usize, ah: &[F], acts: &[F], wa_t: &[F], wo: &[F], bo: F, pre: &mut [F], adv: &mut [F]) {
    macro_rules! go {
        ($($n:literal)*) => {
            match ad {
                // Measured (f32, AVX-512): one action at a time is faster for small action
                // sizes, all actions per column block for larger ones.
                $($n if hd % L == 0 && $n <= 4 => adv_forward_fast::<F, $n>(hd, k, ah, acts, wa_t, wo, bo, pre, adv),)*
                $($n if hd % L == 0 => adv_forward_part::<F, $n>(hd, k, ah, acts, wa_t, wo, bo, pre, adv),)*
                _ => adv_forward_any(hd, ad, k, ah, acts, wa_t, wo, bo, pre, adv),
            }
        };
    }
    go!(1 2 3 4 5 6 7 8)
}

/// [`adv_backward_any`], or its fast version (see [`adv_forward`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn adv_backward<F: Float>(
    hd: usize,
    ad: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    dq: &[F],
    pre: &mut [F],
    dah: &mut [F],
    dwa_t: &mut [F],
    gwo: &mut [F],
    dbo: &mut [F],
) {
    macro_rules! go {
        ($($n:literal)*) => {
            match ad {
                $($n if hd % L == 0 => adv_backward_fast::<F, $n>(hd, k, ah, acts, wa_t, wo, dq, dah, dwa_t, gwo, dbo),)*
                _ => adv_backward_any(hd, ad, k, ah, acts, wa_t, wo, dq, pre, dah, dwa_t, gwo, dbo),
            }
        };
    }
    go!(1 2 3 4 5 6 7 8)
}

#[inline(always)]
fn lanes<F: Float>(x: &[F], at: usize) -> [F; L] {
    let s = &x[at..at + L];
    std::array::from_fn(|l| s[l])
}

#[inline(always)]
fn tree_sum<F: Float>(mut acc: [F; L]) -> F {
    let mut width = L / 2;
    while width > 0 {
        for l in 0..width {
            acc[l] += acc[l + width];
        }
        width /= 2;
    }
    acc[0]
}

/// See [`adv_forward`]: the actions outside, the column blocks inside.
#[allow(clippy::too_many_arguments)]
fn adv_forward_fast<F: Float, const AD: usize>(hd: usize, k: usize, ah: &[F], acts: &[F], wa_t: &[F], wo: &[F], bo: F, _scratch: &mut [F], adv: &mut [F]) {
    crate::float::dispatch(
        #[inline(always)]
        || {
            for ((ahr, u), out) in ah.chunks_exact(hd).zip(acts.chunks_exact(k * AD)).zip(adv.chunks_exact_mut(k)) {
                for (o, uk) in out.iter_mut().zip(u.chunks_exact(AD)) {
                    let uk: [F; AD] = std::array::from_fn(|a| uk[a]);
                    // The chunk loop carries `acc`, so the compiler vectorises along the lanes.
                    let mut acc = [F::ZERO; L];
                    for base in (0..hd).step_by(L) {
                        let mut x = lanes(ahr, base);
                        for (a, &ua) in uk.iter().enumerate() {
                            let w = lanes(wa_t, a * hd + base);
                            for l in 0..L {
                                x[l] = ua.mul_add(w[l], x[l]);
                            }
                        }
                        let wo_c = lanes(wo, base);
                        for l in 0..L {
                            acc[l] = x[l].relu().mul_add(wo_c[l], acc[l]);
                        }
                    }
                    *o = bo + tree_sum(acc);
                }
            }
        },
    )
}

#[allow(clippy::too_many_arguments)]
fn adv_backward_fast<F: Float, const AD: usize>(
    hd: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    dq: &[F],
    dah: &mut [F],
    dwa_t: &mut [F],
    gwo: &mut [F],
    dbo: &mut [F],
) {
    let neg_inv = -F::ONE / F::from_f64((k - 1) as f64);
    crate::float::dispatch(
        #[inline(always)]
        || {
            for (((ahr, u), dahr), &dqr) in ah.chunks_exact(hd).zip(acts.chunks_exact(k * AD)).zip(dah.chunks_exact_mut(hd)).zip(dq) {
                if dqr == F::ZERO {
                    dahr.fill(F::ZERO);
                    continue;
                }
                dbo[0] += dqr + F::from_f64((k - 1) as f64) * (dqr * neg_inv);
                for base in (0..hd).step_by(L) {
                    let a0 = lanes(ahr, base);
                    let w: [[F; L]; AD] = std::array::from_fn(|a| lanes(wa_t, a * hd + base));
                    let wo_c = lanes(wo, base);
                    let mut gw = [F::ZERO; L];
                    let mut da = [F::ZERO; L];
                    let mut dw = [[F::ZERO; L]; AD];
                    for (kk, uk) in u.chunks_exact(AD).enumerate() {
                        let g = if kk == 0 { dqr } else { dqr * neg_inv };
                        let uk: [F; AD] = std::array::from_fn(|a| uk[a]);
                        for l in 0..L {
                            let mut x = a0[l];
                            for a in 0..AD {
                                x = uk[a].mul_add(w[a][l], x);
                            }
                            gw[l] = g.mul_add(x.relu(), gw[l]);
                            let d = if x > F::ZERO { g * wo_c[l] } else { F::ZERO };
                            da[l] += d;
                            for a in 0..AD {
                                dw[a][l] = d.mul_add(uk[a], dw[a][l]);
                            }
                        }
                    }
                    let dst = &mut dahr[base..base + L];
                    dst.copy_from_slice(&da);
                    for (d, v) in gwo[base..base + L].iter_mut().zip(gw) {
                        *d += v;
                    }
                    for (a, dwa) in dw.iter().enumerate() {
                        for (d, &v) in dwa_t[a * hd + base..a * hd + base + L].iter_mut().zip(dwa) {
                            *d += v;
                        }
                    }
                }
            }
        },
    )
}

/// See [`adv_forward`]: column blocks outside, the actions inside, partial sums in `part`
/// (`[k, L]` scratch).
#[allow(clippy::too_many_arguments)]
fn adv_forward_part<F: Float, const AD: usize>(hd: usize, k: usize, ah: &[F], acts: &[F], wa_t: &[F], wo: &[F], bo: F, part: &mut [F], adv: &mut [F]) {
    crate::float::dispatch(
        #[inline(always)]
        || {
            let part = &mut part[..k * L];
            for ((ahr, u), out) in ah.chunks_exact(hd).zip(acts.chunks_exact(k * AD)).zip(adv.chunks_exact_mut(k)) {
                part.fill(F::ZERO);
                for base in (0..hd).step_by(L) {
                    let a0 = lanes(ahr, base);
                    let w: [[F; L]; AD] = std::array::from_fn(|a| lanes(wa_t, a * hd + base));
                    let wo_c = lanes(wo, base);
                    for (uk, pk) in u.chunks_exact(AD).zip(part.chunks_exact_mut(L)) {
                        let uk: [F; AD] = std::array::from_fn(|a| uk[a]);
                        let pk: &mut [F; L] = pk.try_into().expect("L");
                        for l in 0..L {
                            let mut x = a0[l];
                            for a in 0..AD {
                                x = uk[a].mul_add(w[a][l], x);
                            }
                            pk[l] = x.relu().mul_add(wo_c[l], pk[l]);
                        }
                    }
                }
                for (o, pk) in out.iter_mut().zip(part.chunks_exact(L)) {
                    *o = bo + tree_sum(lanes(pk, 0));
                }
            }
        },
    )
}
