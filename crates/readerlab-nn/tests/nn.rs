//! Gradient checks (central finite differences in f64) for every layer and both networks, and
//! tests of Adam, clipping, safetensors and the soft update.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_nn::lstm::{Lstm, LstmState};
use readerlab_nn::{
    Adam, AdamConfig, Dense, FixedGaussian, NetConfig, NnError, ParamLayout, ParamStore, Policy, QNet, Srdn, Widths, clip_grad_norm, soft_update,
};
use readerlab_nn::{Network, PackPlan};

const EPS: f64 = 1e-5;
const TOL: f64 = 1e-6;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn randv(r: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| r.random_range(-1.0..1.0)).collect()
}

/// Max over elements of |a − n| / max(|a|, |n|, 1e-2): relative error for gradients of
/// non-negligible size, absolute/1e-2 for tiny ones.
fn max_rel_err(analytic: &[f64], numeric: &[f64]) -> f64 {
    assert_eq!(analytic.len(), numeric.len());
    analytic.iter().zip(numeric).map(|(&a, &n)| (a - n).abs() / a.abs().max(n.abs()).max(1e-2)).fold(0.0, f64::max)
}

/// Central differences of `loss` w.r.t. every element of `x`.
fn numeric_grad(x: &mut [f64], mut loss: impl FnMut(&[f64]) -> f64) -> Vec<f64> {
    let mut g = vec![0.0; x.len()];
    for i in 0..x.len() {
        let x0 = x[i];
        x[i] = x0 + EPS;
        let lp = loss(x);
        x[i] = x0 - EPS;
        let lm = loss(x);
        x[i] = x0;
        g[i] = (lp - lm) / (2.0 * EPS);
    }
    g
}

fn valid_sum(y: &[f64], w: &[f64], t: usize, b: usize, width: usize, lengths: &[usize]) -> f64 {
    let mut s = 0.0;
    for step in 0..t {
        for (r, &len) in lengths.iter().enumerate() {
            if step < len {
                let i = (step * b + r) * width;
                for j in 0..width {
                    s += w[i + j] * y[i + j];
                }
            }
        }
    }
    s
}

// ------------------------------------------------------------------------------------------
// Dense

#[test]
fn dense_gradients() {
    let mut r = rng(1);
    let mut layout = ParamLayout::new();
    let d = Dense::new(&mut layout, "fc", 4, 3, true);
    let mut store = ParamStore::<f64>::zeros(layout);
    d.init(store.values_mut(), &mut r);
    let n = 5;
    let mut x = randv(&mut r, n * 4);
    let w = randv(&mut r, n * 3);
    let mut y = vec![0.0; n * 3];
    d.forward(store.values(), &x, n, &mut y);
    let mut dx = vec![0.0; n * 4];
    let (p, g) = store.split_mut();
    d.backward(p, g, &x, &w, n, Some(&mut dx), false);
    let analytic_p = store.grads().to_vec();

    let xs = x.clone();
    let mut params = store.values().to_vec();
    let num_p = numeric_grad(&mut params, |p| {
        let mut y = vec![0.0; n * 3];
        d.forward(p, &xs, n, &mut y);
        y.iter().zip(&w).map(|(a, b)| a * b).sum()
    });
    let pv = store.values().to_vec();
    let num_x = numeric_grad(&mut x, |x| {
        let mut y = vec![0.0; n * 3];
        d.forward(&pv, x, n, &mut y);
        y.iter().zip(&w).map(|(a, b)| a * b).sum()
    });
    let (ep, ex) = (max_rel_err(&analytic_p, &num_p), max_rel_err(&dx, &num_x));
    println!("dense: params {ep:.2e}, input {ex:.2e}");
    assert!(ep < TOL && ex < TOL, "dense gradient check: params {ep:e}, input {ex:e}");
}

#[test]
fn dense_forward_is_x_wt_plus_b() {
    let mut layout = ParamLayout::new();
    let d = Dense::new(&mut layout, "fc", 2, 3, true);
    // W = [[1,2],[3,4],[5,6]], b = [0.5, -1, 2]
    let p = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.5, -1.0, 2.0];
    let x = [1.0, -1.0, 2.0, 0.5];
    let mut y = [0.0; 6];
    d.forward(&p, &x, 2, &mut y);
    assert_eq!(y, [-0.5, -2.0, 1.0, 3.5, 7.0, 15.0]);
    assert_eq!(layout.tensors()[0].name, "fc.weight");
    assert_eq!(layout.tensors()[0].shape, vec![3, 2]);
    assert_eq!(layout.tensors()[1].name, "fc.bias");
}

#[test]
fn relu_helpers() {
    let mut y = [-1.0f32, 0.0, 2.0];
    readerlab_nn::relu_inplace(&mut y);
    assert_eq!(y, [0.0, 0.0, 2.0]);
    let mut dy = [5.0f32, 5.0, 5.0];
    readerlab_nn::relu_backward_inplace(&mut dy, &y);
    assert_eq!(dy, [0.0, 0.0, 5.0]);
}

// ------------------------------------------------------------------------------------------
// LSTM

/// Straightforward per-element LSTM (PyTorch's equations), for comparison.
fn naive_lstm(p: &[f64], l: &Lstm, x: &[f64], t: usize, b: usize) -> Vec<f64> {
    let (i_n, h_n) = (l.inp, l.hidden);
    let g4 = 4 * h_n;
    let w_ih = &p[0..g4 * i_n];
    let w_hh = &p[g4 * i_n..g4 * i_n + g4 * h_n];
    let b_ih = &p[g4 * (i_n + h_n)..g4 * (i_n + h_n) + g4];
    let b_hh = &p[g4 * (i_n + h_n) + g4..g4 * (i_n + h_n) + 2 * g4];
    let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
    let mut out = vec![0.0; t * b * h_n];
    for r in 0..b {
        let (mut h, mut c) = (vec![0.0; h_n], vec![0.0; h_n]);
        for s in 0..t {
            let xv = &x[(s * b + r) * i_n..(s * b + r + 1) * i_n];
            let mut z = vec![0.0; g4];
            for gi in 0..g4 {
                z[gi] = b_ih[gi] + b_hh[gi];
                for k in 0..i_n {
                    z[gi] += w_ih[gi * i_n + k] * xv[k];
                }
                for k in 0..h_n {
                    z[gi] += w_hh[gi * h_n + k] * h[k];
                }
            }
            for j in 0..h_n {
                let (ig, fg, gg, og) = (sig(z[j]), sig(z[h_n + j]), z[2 * h_n + j].tanh(), sig(z[3 * h_n + j]));
                c[j] = fg * c[j] + ig * gg;
                h[j] = og * c[j].tanh();
            }
            out[(s * b + r) * h_n..(s * b + r + 1) * h_n].copy_from_slice(&h);
        }
    }
    out
}

fn lstm_case(lengths: &[usize], seed: u64) {
    let mut r = rng(seed);
    let (t, b, i_n, h_n) = (5, lengths.len(), 3, 4);
    let mut layout = ParamLayout::new();
    let l = Lstm::new(&mut layout, "lstm", i_n, h_n);
    let names: Vec<_> = layout.tensors().iter().map(|t| (t.name.clone(), t.shape.clone())).collect();
    assert_eq!(
        names,
        vec![
            ("lstm.weight_ih_l0".to_string(), vec![16, 3]),
            ("lstm.weight_hh_l0".to_string(), vec![16, 4]),
            ("lstm.bias_ih_l0".to_string(), vec![16]),
            ("lstm.bias_hh_l0".to_string(), vec![16]),
        ]
    );
    let mut store = ParamStore::<f64>::zeros(layout);
    l.init(store.values_mut(), &mut r);
    // Larger weights than the init so that the gates leave their linear range.
    store.values_mut().iter_mut().for_each(|v| *v *= 2.0);
    let plan = PackPlan::from_lengths(lengths, t);
    let n = plan.rows();
    assert_eq!(n, lengths.iter().sum::<usize>());
    let x_pad = randv(&mut r, t * b * i_n);
    let mut x = vec![0.0; n * i_n];
    plan.gather(&x_pad, i_n, &mut x);
    let w = randv(&mut r, n * h_n);
    let mut st = LstmState::default();
    l.forward(store.values(), &x, &plan, &mut st);

    // Forward matches the naive implementation on the padded batch at every valid step.
    let naive = naive_lstm(store.values(), &l, &x_pad, t, b);
    let mut ours = vec![f64::NAN; t * b * h_n];
    plan.scatter(st.output(), h_n, &mut ours);
    for s in 0..t {
        for (rr, &len) in lengths.iter().enumerate() {
            for j in 0..h_n {
                let i = (s * b + rr) * h_n + j;
                if s < len {
                    assert!((ours[i] - naive[i]).abs() < 1e-14, "lstm forward differs at step {s} row {rr}");
                } else {
                    assert_eq!(ours[i], 0.0);
                }
            }
        }
    }

    let mut dx = vec![0.0; n * i_n];
    let (p, g) = store.split_mut();
    l.backward(p, g, &x, &w, &plan, &mut st, Some(&mut dx), false);
    let analytic = store.grads().to_vec();

    let loss = |p: &[f64], x: &[f64]| {
        let mut st = LstmState::default();
        l.forward(p, x, &plan, &mut st);
        st.output().iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()
    };
    let xs = x.clone();
    let mut params = store.values().to_vec();
    let num_p = numeric_grad(&mut params, |p| loss(p, &xs));
    let pv = store.values().to_vec();
    let num_x = numeric_grad(&mut x, |x| loss(&pv, x));
    let (ep, ex) = (max_rel_err(&analytic, &num_p), max_rel_err(&dx, &num_x));
    println!("lstm lengths {lengths:?}: params {ep:.2e}, input {ex:.2e}");
    assert!(ep < TOL && ex < TOL, "lstm gradient check {lengths:?}: params {ep:e}, input {ex:e}");
}

#[test]
fn lstm_gradients_unsorted_lengths() {
    lstm_case(&[5, 2, 4, 0], 2);
}

#[test]
fn lstm_gradients_sorted_lengths() {
    lstm_case(&[5, 4, 4, 1], 3);
}

#[test]
fn lstm_gradients_full_batch() {
    lstm_case(&[5, 5], 4);
}

// ------------------------------------------------------------------------------------------
// Gaussian

#[test]
fn normal_distribution_function_in_both_tails() {
    use readerlab_nn::gaussian::{d_log_normal_cdf, log_normal_cdf};
    // log Φ(x) from mpmath at 30 digits, on both sides of the switch to the series at −20.
    for (x, want) in [
        (0.0, 0.5f64.ln()),
        (5.0, -2.866_516_129_637_636e-7),
        (-1.0, -1.841_021_645_009_263_5),
        (-10.0, -53.231_285_150_512_47),
        (-19.99, -203.716_707_717_208_4),
        (-20.01, -204.117_702_778_659_93),
        (-40.0, -804.608_442_013_753_8),
    ] {
        let got = log_normal_cdf(x);
        assert!((got - want).abs() <= 1e-12 * want.abs().max(1e-6), "log Φ({x}) = {got}, want {want}");
    }
    // Its derivative φ/Φ against a central difference, including across the switch.
    for x in [-45.0, -20.0, -5.0, 0.0, 3.0] {
        let h = 1e-5;
        let numeric = (log_normal_cdf(x + h) - log_normal_cdf(x - h)) / (2.0 * h);
        assert!((d_log_normal_cdf(x) - numeric).abs() < 1e-6 * numeric.abs().max(1e-3), "x = {x}: {} vs {numeric}", d_log_normal_cdf(x));
    }
}

#[test]
fn clipped_tails_are_the_mass_beyond_the_bound() {
    use readerlab_nn::gaussian::clipped_tail;
    let (sigma, low, high) = (0.5, -1.0, 1.0);
    assert_eq!(clipped_tail(0.3, 0.9, sigma, low, high), None, "inside the bounds: the density");
    // Beyond the upper bound: P(a ≥ 1) for μ = 0.9, σ = 0.5, by the midpoint rule.
    let (mu, n, top) = (0.9f64, 200_000, 6.0);
    let step = (top - high) / n as f64;
    let mass: f64 = (0..n)
        .map(|k| {
            let a = high + (k as f64 + 0.5) * step;
            (-(a - mu).powi(2) / (2.0 * sigma * sigma)).exp() / (sigma * std::f64::consts::TAU.sqrt()) * step
        })
        .sum();
    let (log_p, _) = clipped_tail(1.7, mu, sigma, low, high).unwrap();
    assert!((log_p.exp() - mass).abs() < 1e-9, "{} vs {mass}", log_p.exp());
    assert_eq!(clipped_tail(1.0, mu, sigma, low, high), clipped_tail(1.7, mu, sigma, low, high), "at the bound is beyond it");
    // The lower bound mirrors the upper one, and the derivatives in μ are the central differences.
    let (upper, lower) = (clipped_tail(1.2, 0.4, sigma, low, high).unwrap(), clipped_tail(-1.2, -0.4, sigma, low, high).unwrap());
    assert!((upper.0 - lower.0).abs() < 1e-15 && (upper.1 + lower.1).abs() < 1e-12);
    for (a, mu) in [(1.2, 0.4), (-1.3, 0.2), (1.0, 3.0), (-1.0, -4.0), (2.0, -6.0)] {
        let h = 1e-6;
        let at = |m: f64| clipped_tail(a, m, sigma, low, high).unwrap().0;
        let numeric = (at(mu + h) - at(mu - h)) / (2.0 * h);
        let analytic = clipped_tail(a, mu, sigma, low, high).unwrap().1;
        assert!((analytic - numeric).abs() < 1e-6 * numeric.abs().max(1e-3), "a = {a}, μ = {mu}: {analytic} vs {numeric}");
    }
    // Far beyond the bound the element is clipped for certain: no pull on μ.
    let (log_p, d) = clipped_tail(1.5, 4.0, sigma, low, high).unwrap();
    assert!(log_p.abs() < 1e-8 && d.abs() < 1e-7, "6σ beyond: {log_p} {d}");
}

#[test]
fn gaussian_log_density_and_gradient() {
    let g = FixedGaussian::new(0.1, 3);
    let a = [0.3, -0.2, 1.0];
    let mut mu = vec![0.1, 0.4, -0.5];
    let sq: f64 = a.iter().zip(&mu).map(|(x, m)| (x - m) * (x - m)).sum();
    let want = -sq / 0.2 - 1.5 * (2.0 * std::f64::consts::PI * 0.1).ln();
    assert!((g.log_prob(&a, &mu) - want).abs() < 1e-14);
    assert!((g.max_density() - (2.0 * std::f64::consts::PI * 0.1f64).powf(-1.5)).abs() < 1e-12);
    let mut dmu = vec![0.0; 3];
    g.grad_mu(&a, &mu, &mut dmu);
    let num = numeric_grad(&mut mu, |m| g.log_prob(&a, m));
    let e = max_rel_err(&dmu, &num);
    println!("gaussian: {e:.2e}");
    assert!(e < TOL);

    // Rows, with upstream weights, accumulating.
    let a2 = [0.3, -0.2, 1.0, 0.0, 0.5, 0.5];
    let mu2 = [0.1, 0.4, -0.5, 0.2, 0.2, 0.2];
    let mut lp = [0.0; 2];
    g.log_prob_rows(&a2, &mu2, &mut lp);
    assert!((lp[0] - want).abs() < 1e-14);
    let mut d2 = [1.0; 6];
    g.backward_rows(&a2, &mu2, &[2.0, -1.0], &mut d2);
    for j in 0..3 {
        assert!((d2[j] - (1.0 + 2.0 * (a2[j] - mu2[j]) / 0.1)).abs() < 1e-12);
        assert!((d2[3 + j] - (1.0 - (a2[3 + j] - mu2[3 + j]) / 0.1)).abs() < 1e-12);
    }
}

#[test]
fn gaussian_sampling_moments() {
    let g = FixedGaussian::new(0.1, 1);
    let mu = vec![0.5f64; 20001];
    let mut out = vec![0.0; mu.len()];
    g.sample(&mu, &mut rng(9), &mut out);
    let mean = out.iter().sum::<f64>() / out.len() as f64;
    let var = out.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / out.len() as f64;
    assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    assert!((var - 0.1).abs() < 0.005, "variance {var}");
}

// ------------------------------------------------------------------------------------------
// Networks

fn tiny() -> NetConfig {
    NetConfig::new(3, 2).with_widths(Widths { fc: 5, lstm: 4, head: 6 })
}

fn policy_case(lengths: &[usize], seed: u64) -> f64 {
    let mut r = rng(seed);
    let cfg = tiny();
    let (t, b) = (5, lengths.len());
    let mut pi = Policy::<f64>::new(cfg, &mut r);
    pi.params_mut().values_mut().iter_mut().for_each(|v| *v *= 1.5);
    let obs = randv(&mut r, t * b * 3);
    let w = randv(&mut r, t * b * 2);
    pi.forward(&obs, t, b, lengths);
    pi.params_mut().zero_grad();
    pi.backward(&w);
    let analytic = pi.params().grads().to_vec();
    let mut probe = pi.clone();
    let mut params = pi.params().values().to_vec();
    let num = numeric_grad(&mut params, |p| {
        probe.params_mut().values_mut().copy_from_slice(p);
        let mu = probe.forward(&obs, t, b, lengths);
        valid_sum(mu, &w, t, b, 2, lengths)
    });
    max_rel_err(&analytic, &num)
}

#[test]
fn policy_gradients() {
    for (lengths, seed) in [(vec![5, 3, 4, 1], 11), (vec![5, 5, 2], 12)] {
        let e = policy_case(&lengths, seed);
        println!("policy {lengths:?}: {e:.2e}");
        assert!(e < TOL, "policy gradient check {lengths:?}: {e:e}");
    }
}

fn srdn_case(lengths: &[usize], k: usize, seed: u64) -> f64 {
    srdn_case_with(tiny(), lengths, k, seed)
}

fn srdn_case_with(cfg: NetConfig, lengths: &[usize], k: usize, seed: u64) -> f64 {
    let mut r = rng(seed);
    let ad = cfg.act_dim;
    let (t, b) = (5, lengths.len());
    let mut q = Srdn::<f64>::new(cfg, &mut r);
    q.params_mut().values_mut().iter_mut().for_each(|v| *v *= 1.5);
    let obs = randv(&mut r, t * b * cfg.obs_dim);
    let acts = randv(&mut r, t * b * k * ad);
    let wv = randv(&mut r, t * b);
    let wq = randv(&mut r, t * b);
    q.forward(&obs, &acts, t, b, k, lengths);
    q.params_mut().zero_grad();
    q.backward(&wv, &wq);
    let analytic = q.params().grads().to_vec();
    let mut probe = q.clone();
    let mut params = q.params().values().to_vec();
    let num = numeric_grad(&mut params, |p| {
        probe.params_mut().values_mut().copy_from_slice(p);
        let out = probe.forward(&obs, &acts, t, b, k, lengths);
        valid_sum(out.v, &wv, t, b, 1, lengths) + valid_sum(out.q, &wq, t, b, 1, lengths)
    });
    max_rel_err(&analytic, &num)
}

#[test]
fn srdn_gradients() {
    for (lengths, k, seed) in [(vec![5, 3, 4, 1], 4, 21), (vec![5, 5, 2], 2, 22)] {
        let e = srdn_case(&lengths, k, seed);
        println!("srdn {lengths:?} k={k}: {e:.2e}");
        assert!(e < TOL, "srdn gradient check {lengths:?}: {e:e}");
    }
}

/// Head widths that are a multiple of 16 take the specialised advantage kernels (one for
/// action sizes ≤ 4, another above).
#[test]
fn srdn_gradients_specialised_kernels() {
    for (ad, k, seed) in [(1, 17, 23), (3, 5, 24), (6, 4, 25)] {
        let cfg = NetConfig::new(2, ad).with_widths(Widths { fc: 4, lstm: 5, head: 16 });
        let e = srdn_case_with(cfg, &[5, 2, 4], k, seed);
        println!("srdn head 16, act {ad}, k={k}: {e:.2e}");
        assert!(e < TOL, "srdn gradient check (act {ad}): {e:e}");
    }
}

#[test]
fn srdn_f32_matches_f64() {
    for ad in [1, 6] {
        let cfg = NetConfig::new(3, ad).with_widths(Widths::uniform(32));
        let mut q64 = Srdn::<f64>::new(cfg, &mut rng(7));
        let mut q32 = Srdn::<f32>::new(cfg, &mut rng(7));
        let (t, b, k) = (20, 3, 9);
        let lengths = [20, 9, 14];
        let mut r = rng(8);
        let obs = randv(&mut r, t * b * 3);
        let acts = randv(&mut r, t * b * k * ad);
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let o64 = q64.forward(&obs, &acts, t, b, k, &lengths);
        let (v64, a64) = (o64.v.to_vec(), o64.adv.to_vec());
        let o32 = q32.forward(&f(&obs), &f(&acts), t, b, k, &lengths);
        let worst = v64.iter().chain(&a64).zip(o32.v.iter().chain(o32.adv)).map(|(a, &b)| (a - b as f64).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-5, "act {ad}: f32 and f64 outputs differ by {worst}");
        let d = randv(&mut r, t * b);
        q64.backward(&d, &d);
        q32.backward(&f(&d), &f(&d));
        let scale = q64.params().grads().iter().fold(0.0f64, |m, g| m.max(g.abs()));
        let gworst = q64.params().grads().iter().zip(q32.params().grads()).map(|(a, &b)| (a - b as f64).abs()).fold(0.0, f64::max);
        assert!(gworst < 1e-4 * scale, "act {ad}: f32 and f64 gradients differ by {gworst} (scale {scale})");
    }
}

#[test]
fn srdn_outputs_follow_the_dueling_formula() {
    let mut r = rng(31);
    let cfg = tiny();
    let (t, b, k) = (3, 2, 4);
    let mut q = Srdn::<f64>::new(cfg, &mut r);
    let obs = randv(&mut r, t * b * 3);
    let acts = randv(&mut r, t * b * k * 2);
    let out = q.forward(&obs, &acts, t, b, k, &[3, 2]);
    // A by hand from the parameters and the LSTM output is covered by the gradient check;
    // here: Q̃ = V + A_0 − mean(A_1..), and A depends on the action.
    for i in 0..t * b {
        let a = &out.adv[i * k..(i + 1) * k];
        let mean: f64 = a[1..].iter().sum::<f64>() / (k - 1) as f64;
        assert!((out.q[i] - (out.v[i] + a[0] - mean)).abs() < 1e-12);
        if i == 2 * b + 1 {
            // step 2 of the second sequence (length 2) is padding
            assert!(a.iter().all(|&x| x == 0.0) && out.v[i] == 0.0);
        } else {
            assert!(a[0] != a[1]);
        }
    }
    let v = out.v.to_vec();
    // V does not depend on the actions.
    let acts2 = randv(&mut r, t * b * k * 2);
    let out2 = q.forward(&obs, &acts2, t, b, k, &[3, 2]);
    assert_eq!(out2.v, &v[..]);
}

#[test]
fn padding_is_never_read() {
    let mut r = rng(41);
    let cfg = tiny();
    let (t, b, k) = (4, 3, 3);
    let lengths = [4, 2, 3];
    let mut pi = Policy::<f32>::new(cfg, &mut r);
    let mut q = Srdn::<f32>::new(cfg, &mut r);
    let obs: Vec<f32> = (0..t * b * 3).map(|_| r.random_range(-1.0..1.0)).collect();
    let acts: Vec<f32> = (0..t * b * k * 2).map(|_| r.random_range(-1.0..1.0)).collect();
    let mut obs_pad = obs.clone();
    for s in 0..t {
        for (rr, &len) in lengths.iter().enumerate() {
            if s >= len {
                obs_pad[(s * b + rr) * 3..(s * b + rr + 1) * 3].fill(f32::NAN);
            }
        }
    }
    let up: Vec<f32> = vec![f32::NAN; t * b * 2]; // NaN everywhere...
    let mut up_mu = up.clone();
    let up_v = vec![f32::NAN; t * b];
    let mut up_valid_v = up_v.clone();
    for s in 0..t {
        for (rr, &len) in lengths.iter().enumerate() {
            if s < len {
                // ... except at valid steps.
                up_mu[(s * b + rr) * 2] = 0.5;
                up_mu[(s * b + rr) * 2 + 1] = -0.25;
                up_valid_v[s * b + rr] = 1.0;
            }
        }
    }
    let mut acts_pad = acts.clone();
    for s in 0..t {
        for (rr, &len) in lengths.iter().enumerate() {
            if s >= len {
                acts_pad[(s * b + rr) * k * 2..(s * b + rr + 1) * k * 2].fill(f32::INFINITY);
            }
        }
    }
    let mut grads = Vec::new();
    for (o, acts) in [(&obs, &acts), (&obs_pad, &acts_pad)] {
        let mu = pi.forward(o, t, b, &lengths).to_vec();
        pi.params_mut().zero_grad();
        pi.backward(&up_mu);
        let out = q.forward(o, acts, t, b, k, &lengths);
        let qv: Vec<f32> = out.q.to_vec();
        q.params_mut().zero_grad();
        q.backward(&up_valid_v, &up_valid_v);
        assert!(pi.params().grads().iter().chain(q.params().grads()).all(|g| g.is_finite()));
        grads.push((mu, qv, pi.params().grads().to_vec(), q.params().grads().to_vec()));
    }
    let (a, bb) = (&grads[0], &grads[1]);
    for s in 0..t {
        for (rr, &len) in lengths.iter().enumerate() {
            let i = s * b + rr;
            if s < len {
                assert_eq!(a.0[i * 2..i * 2 + 2], bb.0[i * 2..i * 2 + 2]);
                assert_eq!(a.1[i], bb.1[i]);
            } else {
                // Outputs are zero at padded steps.
                assert_eq!(bb.0[i * 2..i * 2 + 2], [0.0, 0.0]);
                assert_eq!(bb.1[i], 0.0);
            }
        }
    }
    assert_eq!(a.2, bb.2, "policy gradients depend on padded inputs");
    assert_eq!(a.3, bb.3, "srdn gradients depend on padded inputs");
}

#[test]
fn f32_matches_f64() {
    let cfg = NetConfig::new(4, 2).with_widths(Widths::uniform(16));
    let p64 = Policy::<f64>::new(cfg, &mut rng(5));
    let p32 = Policy::<f32>::new(cfg, &mut rng(5));
    let (mut p64, mut p32) = (p64, p32);
    let (t, b) = (30, 3);
    let lengths = [30, 17, 25];
    let mut r = rng(6);
    let obs = randv(&mut r, t * b * 4);
    let obs32: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
    let m64 = p64.forward(&obs, t, b, &lengths).to_vec();
    let m32 = p32.forward(&obs32, t, b, &lengths).to_vec();
    let worst = m64.iter().zip(&m32).map(|(a, &b)| (a - b as f64).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-5, "f32 and f64 policies differ by {worst}");
    let d = vec![1.0; t * b * 2];
    p64.backward(&d);
    p32.backward(&d.iter().map(|&v| v as f32).collect::<Vec<_>>());
    let scale = p64.params().grads().iter().fold(0.0f64, |m, g| m.max(g.abs()));
    let gworst = p64.params().grads().iter().zip(p32.params().grads()).map(|(a, &b)| (a - b as f64).abs()).fold(0.0, f64::max);
    assert!(gworst < 1e-4 * scale, "f32 and f64 gradients differ by {gworst} (scale {scale})");
}

#[test]
fn init_is_pytorch_uniform_and_deterministic() {
    let cfg = NetConfig::new(3, 1);
    let a = Policy::<f32>::new(cfg, &mut rng(1));
    let b = Policy::<f32>::new(cfg, &mut rng(1));
    assert_eq!(a.params().values(), b.params().values());
    let fc1 = a.params().tensor("fc1.weight").unwrap();
    let bound = 1.0 / 3f32.sqrt();
    assert!(fc1.iter().all(|v| v.abs() <= bound));
    assert!(fc1.iter().any(|v| v.abs() > 0.8 * bound));
    let whh = a.params().tensor("lstm.weight_hh_l0").unwrap();
    assert!(whh.iter().all(|v| v.abs() <= 0.125));
    let names: Vec<_> = a.params().layout().tensors().iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "fc1.weight",
            "fc1.bias",
            "lstm.weight_ih_l0",
            "lstm.weight_hh_l0",
            "lstm.bias_ih_l0",
            "lstm.bias_hh_l0",
            "fc2.weight",
            "fc2.bias",
            "out.weight",
            "out.bias"
        ]
    );
    let s = Srdn::<f32>::new(cfg, &mut rng(1));
    let names: Vec<_> = s.params().layout().tensors().iter().map(|t| (t.name.as_str(), t.shape.clone())).collect();
    assert!(names.contains(&("adv_a.weight", vec![64, 1])));
    assert!(names.contains(&("v.weight", vec![1, 64])));
    assert!(!names.iter().any(|(n, _)| *n == "adv_a.bias"));
}

// ------------------------------------------------------------------------------------------
// Adam, clipping, soft update

#[test]
fn adam_two_steps_by_hand() {
    let mut opt = Adam::<f64>::new(AdamConfig::new(0.1), 2);
    let mut p = [1.0, -2.0];
    opt.step_slices(&mut p, &mut [0.5, -1.0]);
    // t = 1: m = 0.1 g, v = 0.001 g², lr/(1−0.9) = 1, √v/√0.001 = |g|: p −= g/(|g| + ε)
    assert!((p[0] - (1.0 - 0.05 / (0.5 + 1e-8))).abs() < 1e-15);
    assert!((p[1] - (-2.0 + 0.1 / (1.0 + 1e-8))).abs() < 1e-15);
    opt.step_slices(&mut p, &mut [0.1, 0.2]);
    // t = 2: m = (0.055, −0.07), v = (0.00025975, 0.001039), step 0.1/0.19, √(1−0.999²)
    let want0 = 0.900000002 - 0.1 / 0.19 * 0.055 / (0.00025975f64.sqrt() / 0.001999f64.sqrt() + 1e-8);
    let want1 = -1.900000001 - 0.1 / 0.19 * -0.07 / (0.001039f64.sqrt() / 0.001999f64.sqrt() + 1e-8);
    assert!((p[0] - want0).abs() < 1e-9, "{} vs {want0}", p[0]);
    assert!((p[1] - want1).abs() < 1e-9, "{} vs {want1}", p[1]);
    assert!((p[0] - 0.8196959063846517).abs() < 1e-12);
    assert!((p[1] - -1.8488973939904945).abs() < 1e-12);
    assert_eq!(opt.steps(), 2);
}

#[test]
fn clipping() {
    let mut g = [3.0f64, 4.0];
    let n = clip_grad_norm(&mut g, 1.0);
    assert_eq!(n, 5.0);
    assert!((g[0] - 3.0 / (5.0 + 1e-6)).abs() < 1e-15 && (g[1] - 4.0 / (5.0 + 1e-6)).abs() < 1e-15);
    let mut g = [0.3f64, 0.4];
    assert!((clip_grad_norm(&mut g, 1.0) - 0.5).abs() < 1e-15);
    assert_eq!(g, [0.3, 0.4]);
    // Through Adam: the clipped gradient is what the moments see.
    let mut opt = Adam::<f64>::new(AdamConfig::new(0.1).with_clip_norm(1.0), 2);
    let mut p = [0.0, 0.0];
    let mut g = [30.0, 40.0];
    let s = opt.step_slices(&mut p, &mut g);
    assert_eq!(s.grad_norm, 50.0);
    assert!(s.clipped);
    assert!((g[0] - 30.0 / (50.0 + 1e-6)).abs() < 1e-12);
    assert!((opt.exp_avg()[1] - 0.1 * 40.0 / (50.0 + 1e-6)).abs() < 1e-12);
}

#[test]
fn soft_update_mixes() {
    let cfg = tiny();
    let online = Srdn::<f64>::new(cfg, &mut rng(1));
    let mut target = Srdn::<f64>::new(cfg, &mut rng(2));
    let before = target.params().values().to_vec();
    target.soft_update_from(&online, 0.99).unwrap();
    for ((t, b), o) in target.params().values().iter().zip(&before).zip(online.params().values()) {
        assert!((t - (0.99 * b + 0.01 * o)).abs() < 1e-15);
    }
    let mut x = [1.0f32, 2.0];
    soft_update(&mut x, &[3.0, 4.0], 0.5);
    assert_eq!(x, [2.0, 3.0]);
    let other = Srdn::<f64>::new(NetConfig::new(2, 2).with_widths(cfg.widths), &mut rng(3));
    assert!(matches!(target.soft_update_from(&other, 0.9), Err(NnError::LayoutMismatch(_))));
    // A clone is an independent copy.
    let mut c = online.clone();
    c.params_mut().values_mut()[0] += 1.0;
    assert_ne!(c.params().values()[0], online.params().values()[0]);
}

// ------------------------------------------------------------------------------------------
// safetensors

#[test]
fn safetensors_round_trip_and_errors() {
    let cfg = NetConfig::new(3, 2);
    let pi = Policy::<f32>::new(cfg, &mut rng(1));
    let bytes = pi.to_safetensors().unwrap();
    let mut back = Policy::<f32>::zeroed(cfg);
    back.load_safetensors(&bytes).unwrap();
    assert_eq!(pi.params().values().iter().map(|v| v.to_bits()).collect::<Vec<_>>(), back.params().values().iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    // The header has PyTorch names and shapes.
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let w = st.tensor("lstm.weight_ih_l0").unwrap();
    assert_eq!(w.shape(), &[256, 64]);
    assert_eq!(w.dtype(), safetensors::Dtype::F32);
    assert_eq!(st.tensor("fc1.weight").unwrap().shape(), &[64, 3]);

    // Another observation size: the error names the tensor and both shapes.
    let mut wrong = Policy::<f32>::zeroed(NetConfig::new(4, 2));
    let before = wrong.params().values().to_vec();
    let err = wrong.load_safetensors(&bytes).unwrap_err();
    match &err {
        NnError::ShapeMismatch { name, expected, found } => {
            assert_eq!(name, "fc1.weight");
            assert_eq!(expected, &vec![64, 4]);
            assert_eq!(found, &vec![64, 3]);
        }
        e => panic!("unexpected error {e}"),
    }
    assert!(err.to_string().contains("fc1.weight"), "{err}");
    assert_eq!(wrong.params().values(), &before[..], "a failed load must change nothing");

    // A policy file is not an SRDN file.
    let mut q = Srdn::<f32>::zeroed(cfg);
    let err = q.load_safetensors(&bytes).unwrap_err();
    assert!(matches!(&err, NnError::MissingTensor { name } if name == "v.weight"), "{err}");
    let q_bytes = Srdn::<f32>::new(cfg, &mut rng(2)).to_safetensors().unwrap();
    let err = back.load_safetensors(&q_bytes).unwrap_err();
    assert!(matches!(&err, NnError::MissingTensor { name } if name == "fc2.weight"), "{err}");

    // Precision is checked.
    let mut p64 = Policy::<f64>::zeroed(cfg);
    let err = p64.load_safetensors(&bytes).unwrap_err();
    assert!(matches!(&err, NnError::DtypeMismatch { name, .. } if name == "fc1.weight"), "{err}");

    // Garbage.
    assert!(matches!(back.load_safetensors(b"not a file"), Err(NnError::SafeTensors(_))));

    // Files.
    let dir = std::env::temp_dir().join(format!("readerlab-nn-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("policy.safetensors");
    pi.save_file(&path).unwrap();
    let mut from_file = Policy::<f32>::zeroed(cfg);
    from_file.load_file(&path).unwrap();
    assert_eq!(from_file.params().values(), pi.params().values());
    let err = from_file.load_file(dir.join("missing.safetensors")).unwrap_err();
    assert!(matches!(err, NnError::Io { .. }));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unexpected_tensor_is_reported() {
    let mut layout = ParamLayout::new();
    layout.push("a", &[2]);
    layout.push("b", &[3]);
    let store = ParamStore::<f32>::zeros(layout);
    let bytes = store.to_safetensors(Default::default()).unwrap();
    let mut small_layout = ParamLayout::new();
    small_layout.push("a", &[2]);
    let mut small = ParamStore::<f32>::zeros(small_layout);
    let err = small.load_safetensors(&bytes).unwrap_err();
    assert!(matches!(&err, NnError::UnexpectedTensor { name } if name == "b"), "{err}");
}

#[test]
fn adam_state_resumes_bit_exactly() {
    let cfg = tiny();
    let (t, b) = (4, 2);
    let lengths = [4, 3];
    let mut r = rng(8);
    let obs: Vec<f32> = (0..t * b * 3).map(|_| r.random_range(-1.0..1.0)).collect();
    let d: Vec<f32> = (0..t * b * 2).map(|_| r.random_range(-1.0..1.0)).collect();
    let step = |pi: &mut Policy<f32>, opt: &mut Adam<f32>| {
        pi.forward(&obs, t, b, &lengths);
        pi.params_mut().zero_grad();
        pi.backward(&d);
        opt.step(pi.params_mut());
    };
    let mut pi = Policy::<f32>::new(cfg, &mut rng(1));
    let mut opt = Adam::for_store(AdamConfig::new(1e-2).with_clip_norm(0.5), pi.params());
    for _ in 0..3 {
        step(&mut pi, &mut opt);
    }
    let params = pi.to_safetensors().unwrap();
    let state = opt.to_safetensors(pi.params().layout()).unwrap();
    for _ in 0..2 {
        step(&mut pi, &mut opt);
    }
    let mut pi2 = Policy::<f32>::zeroed(cfg);
    pi2.load_safetensors(&params).unwrap();
    let mut opt2 = Adam::for_store(AdamConfig::new(1e-2).with_clip_norm(0.5), pi2.params());
    opt2.load_safetensors(pi2.params().layout(), &state).unwrap();
    assert_eq!(opt2.steps(), 3);
    for _ in 0..2 {
        step(&mut pi2, &mut opt2);
    }
    let bits = |p: &Policy<f32>| p.params().values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&pi), bits(&pi2));
    assert_eq!(opt, opt2);
    // State of another network is refused, naming the tensor.
    let q = Srdn::<f32>::new(cfg, &mut rng(1));
    let mut opt3 = Adam::for_store(AdamConfig::new(1e-2), q.params());
    let err = opt3.load_safetensors(q.params().layout(), &state).unwrap_err();
    assert!(err.to_string().contains("exp_avg."), "{err}");
}

#[test]
fn networks_can_move_to_threads() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Policy<f32>>();
    send_sync::<Srdn<f32>>();
    send_sync::<Adam<f32>>();
    let cfg = tiny();
    let mut pi = Policy::<f32>::new(cfg, &mut rng(1));
    let mut q = Srdn::<f32>::new(cfg, &mut rng(2));
    let (t, b, k) = (3, 2, 3);
    let obs = vec![0.5f32; t * b * 3];
    let acts = vec![0.1f32; t * b * k * 2];
    let lengths = [3, 2];
    let mu_alone = pi.forward(&obs, t, b, &lengths).to_vec();
    let (mu, v) = std::thread::scope(|s| {
        let h = s.spawn(|| q.forward(&obs, &acts, t, b, k, &lengths).v.to_vec());
        (pi.forward(&obs, t, b, &lengths).to_vec(), h.join().unwrap())
    });
    assert_eq!(mu, mu_alone);
    assert_eq!(v.len(), t * b);
}

#[test]
fn empty_sequences_are_fine() {
    let cfg = tiny();
    let mut pi = Policy::<f32>::new(cfg, &mut rng(1));
    let mut q = Srdn::<f32>::new(cfg, &mut rng(2));
    let (t, b, k) = (4, 2, 2);
    let obs = vec![0.5f32; t * b * 3];
    let acts = vec![0.1f32; t * b * k * 2];
    for lengths in [[0, 0], [1, 0], [0, 4]] {
        let mu = pi.forward(&obs, t, b, &lengths).to_vec();
        pi.params_mut().zero_grad();
        pi.backward(&vec![1.0; t * b * 2]);
        q.forward(&obs, &acts, t, b, k, &lengths);
        q.params_mut().zero_grad();
        q.backward(&vec![1.0; t * b], &vec![1.0; t * b]);
        if lengths == [0, 0] {
            assert!(mu.iter().all(|&v| v == 0.0));
            assert!(pi.params().grads().iter().chain(q.params().grads()).all(|&g| g == 0.0));
        }
        assert!(pi.params().grads().iter().chain(q.params().grads()).all(|g| g.is_finite()));
    }
    // No steps at all.
    assert!(pi.forward(&[], 0, 2, &[0, 0]).is_empty());
    pi.backward(&[]);
}

// ------------------------------------------------------------------------------------------
// RDPGfD's critic Q(X, a): gradients with respect to the parameters and to the actions.

fn qnet_case(lengths: &[usize], seed: u64) -> (f64, f64) {
    let mut r = rng(seed);
    let cfg = tiny();
    let ad = cfg.act_dim;
    let (t, b) = (5, lengths.len());
    let mut q = QNet::<f64>::new(cfg, &mut r);
    q.params_mut().values_mut().iter_mut().for_each(|v| *v *= 1.5);
    let obs = randv(&mut r, t * b * cfg.obs_dim);
    let mut acts = randv(&mut r, t * b * ad);
    let wq = randv(&mut r, t * b);
    q.forward(&obs, &acts, t, b, lengths);
    q.params_mut().zero_grad();
    let analytic_actions = q.backward(&wq).to_vec();
    let analytic = q.params().grads().to_vec();
    let mut probe = q.clone();
    let mut params = q.params().values().to_vec();
    let num = numeric_grad(&mut params, |p| {
        probe.params_mut().values_mut().copy_from_slice(p);
        valid_sum(probe.forward(&obs, &acts, t, b, lengths), &wq, t, b, 1, lengths)
    });
    let mut probe = q.clone();
    let num_actions = numeric_grad(&mut acts, |a| valid_sum(probe.forward(&obs, a, t, b, lengths), &wq, t, b, 1, lengths));
    // Padded steps carry no gradient: both sides are zero there.
    (max_rel_err(&analytic, &num), max_rel_err(&analytic_actions, &num_actions))
}

#[test]
fn qnet_gradients() {
    for (lengths, seed) in [(vec![5, 3, 4, 1], 31), (vec![5, 5, 2], 32)] {
        let (params, actions) = qnet_case(&lengths, seed);
        println!("qnet {lengths:?}: params {params:.2e}, actions {actions:.2e}");
        assert!(params < TOL, "qnet parameter gradient check {lengths:?}: {params:e}");
        assert!(actions < TOL, "qnet action gradient check {lengths:?}: {actions:e}");
    }
}

#[test]
fn qnet_safetensors_round_trip() {
    let cfg = tiny();
    let q = QNet::<f32>::new(cfg, &mut rng(5));
    let bytes = q.to_safetensors().unwrap();
    let mut loaded = QNet::<f32>::zeroed(cfg);
    loaded.load_safetensors(&bytes).unwrap();
    assert_eq!(loaded.params().values(), q.params().values());
    let names: Vec<&str> = q.params().layout().tensors().iter().map(|t| t.name.as_str()).collect();
    assert!(names.contains(&"q_a.weight") && names.contains(&"lstm.weight_ih_l0"), "{names:?}");
}

#[test]
fn qnet_head_pass_equals_the_full_pass() {
    let mut r = rng(33);
    let cfg = tiny();
    let lengths = [5, 2, 4];
    let (t, b) = (5, lengths.len());
    let mut q = QNet::<f64>::new(cfg, &mut r);
    let obs = randv(&mut r, t * b * cfg.obs_dim);
    let first = randv(&mut r, t * b * cfg.act_dim);
    let other = randv(&mut r, t * b * cfg.act_dim);
    let wq = randv(&mut r, t * b);
    let mut full = q.clone();
    let expected_q = full.forward(&obs, &other, t, b, &lengths).to_vec();
    let expected_da = full.backward(&wq).to_vec();
    q.forward(&obs, &first, t, b, &lengths);
    q.params_mut().zero_grad();
    assert_eq!(q.forward_head(&other), &expected_q[..]);
    let da = q.action_gradient(&wq).to_vec();
    assert!(max_rel_err(&da, &expected_da) < 1e-12);
    assert!(q.params().grads().iter().all(|&g| g == 0.0), "the head pass leaves parameter gradients alone");
}
