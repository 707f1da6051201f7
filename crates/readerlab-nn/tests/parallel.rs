//! Step-wise acting ([`Policy::step`]) against the whole-episode forward pass, and the batch
//! split across threads (replicas) against the unsplit passes.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_nn::split::BatchSplit;
use readerlab_nn::{Float, NetConfig, Policy, PolicyReplica, PolicyState, Srdn, SrdnReplica, Widths};

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn randv<F: Float>(r: &mut ChaCha8Rng, n: usize) -> Vec<F> {
    (0..n).map(|_| F::from_f64(r.random_range(-1.0..1.0))).collect()
}

/// Largest `|a − b| / max(1, |b|)`.
fn max_err<F: Float>(a: &[F], b: &[F]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(&x, &y)| (x.to_f64() - y.to_f64()).abs() / y.to_f64().abs().max(1.0)).fold(0.0, f64::max)
}

fn configs() -> [NetConfig; 3] {
    [NetConfig::new(3, 2).with_widths(Widths { fc: 5, lstm: 7, head: 6 }), NetConfig::new(1, 1), NetConfig::new(24, 6)]
}

// ------------------------------------------------------------------------------------------
// Acting step by step

/// Runs `n` environments for `ticks` steps, each through episodes of random lengths (so they
/// reset at different times), with [`Policy::step`]; then the whole-episode forward pass over
/// every episode (the last ones cut short) must give the same μ.
fn stepping_case<F: Float>(cfg: NetConfig, n: usize, ticks: usize, seed: u64) -> f64 {
    let mut r = rng(seed);
    let mut pi = Policy::<F>::new(cfg, &mut r);
    pi.params_mut().values_mut().iter_mut().for_each(|v| *v *= F::from_f64(1.5));
    let (od, ad) = (cfg.obs_dim, cfg.act_dim);
    let mut state: PolicyState<F> = pi.new_state(n);
    assert_eq!(state.envs(), n);
    // Per episode: its observations and the stepped μ.
    let mut episodes: Vec<(Vec<F>, Vec<F>)> = Vec::new();
    let mut current: Vec<usize> = vec![usize::MAX; n];
    let mut left = vec![0usize; n];
    let mut mu = vec![F::ZERO; n * ad];
    for _ in 0..ticks {
        for i in 0..n {
            if left[i] == 0 {
                state.reset(i);
                assert!(state.hidden(i).iter().all(|&v| v == F::ZERO));
                assert!(state.cell(i).iter().all(|&v| v == F::ZERO));
                left[i] = r.random_range(1..=17usize);
                current[i] = episodes.len();
                episodes.push((Vec::new(), Vec::new()));
            }
        }
        let obs: Vec<F> = randv(&mut r, n * od);
        pi.step(&mut state, &obs, &mut mu);
        for i in 0..n {
            let e = &mut episodes[current[i]];
            e.0.extend_from_slice(&obs[i * od..(i + 1) * od]);
            e.1.extend_from_slice(&mu[i * ad..(i + 1) * ad]);
            left[i] -= 1;
        }
    }
    // All episodes as one padded batch.
    let lengths: Vec<usize> = episodes.iter().map(|e| e.0.len() / od).collect();
    let (t, b) = (*lengths.iter().max().unwrap(), episodes.len());
    let mut obs = vec![F::from_f64(f64::NAN); t * b * od];
    for (j, e) in episodes.iter().enumerate() {
        for s in 0..lengths[j] {
            obs[(s * b + j) * od..(s * b + j + 1) * od].copy_from_slice(&e.0[s * od..(s + 1) * od]);
        }
    }
    let full = pi.forward(&obs, t, b, &lengths).to_vec();
    let mut err: f64 = 0.0;
    for (j, e) in episodes.iter().enumerate() {
        for s in 0..lengths[j] {
            err = err.max(max_err(&e.1[s * ad..(s + 1) * ad], &full[(s * b + j) * ad..(s * b + j + 1) * ad]));
        }
    }
    err
}

#[test]
fn stepping_matches_the_episode_forward_pass() {
    for (c, cfg) in configs().into_iter().enumerate() {
        for n in [1, 4] {
            let seed = 100 + 10 * c as u64 + n as u64;
            let e32 = stepping_case::<f32>(cfg, n, 60, seed);
            let e64 = stepping_case::<f64>(cfg, n, 60, seed);
            println!("step vs forward, config {c}, {n} envs: f32 {e32:.1e}, f64 {e64:.1e}");
            assert!(e32 <= 1e-6, "f32 config {c}, {n} envs: {e32:e}");
            assert!(e64 <= 1e-12, "f64 config {c}, {n} envs: {e64:e}");
        }
    }
}

#[test]
fn stepping_uses_the_current_parameters() {
    let cfg = configs()[0];
    let mut pi = Policy::<f64>::new(cfg, &mut rng(5));
    let mut r = rng(6);
    let mut state = pi.new_state(2);
    let obs = randv::<f64>(&mut r, 2 * cfg.obs_dim);
    let mut before = vec![0.0; 2 * cfg.act_dim];
    pi.step(&mut state, &obs, &mut before);
    // New weights (as after an optimiser step): the next step from a reset uses them.
    pi.params_mut().values_mut().iter_mut().for_each(|v| *v *= -0.7);
    state.reset_all();
    let mut after = vec![0.0; 2 * cfg.act_dim];
    pi.step(&mut state, &obs, &mut after);
    let want = pi.forward(&obs, 1, 2, &[1, 1]).to_vec();
    assert!(max_err(&after, &want) < 1e-12);
    assert!(max_err(&before, &want) > 1e-3);
    // A state belongs to sizes, not to one policy: another policy of the same sizes can step it.
    let other = Policy::<f64>::new(cfg, &mut rng(7));
    state.reset(1);
    other.step(&mut state, &obs, &mut after);
}

#[test]
#[should_panic(expected = "other sizes")]
fn stepping_checks_the_sizes() {
    let pi = Policy::<f32>::new(configs()[0], &mut rng(1));
    let mut state = PolicyState::<f32>::new(configs()[1], 1);
    let mut mu = vec![0.0; 2];
    pi.step(&mut state, &[0.0; 3], &mut mu);
}

// ------------------------------------------------------------------------------------------
// Batch split across threads

struct Case<F> {
    t: usize,
    b: usize,
    k: usize,
    lengths: Vec<usize>,
    obs: Vec<F>,
    acts: Vec<F>,
    d_mu: Vec<F>,
    d_v: Vec<F>,
    d_q: Vec<F>,
}

impl<F: Float> Case<F> {
    fn new(cfg: NetConfig, seed: u64) -> Self {
        let mut r = rng(seed);
        let (t, b, k) = (30, 9, 5);
        let mut lengths: Vec<usize> = (0..b).map(|_| r.random_range(1..=t)).collect();
        lengths[3] = 0; // an empty sequence too
        lengths[5] = t;
        let (od, ad) = (cfg.obs_dim, cfg.act_dim);
        Self {
            obs: randv(&mut r, t * b * od),
            acts: randv(&mut r, t * b * k * ad),
            d_mu: randv(&mut r, t * b * ad),
            d_v: randv(&mut r, t * b),
            d_q: randv(&mut r, t * b),
            t,
            b,
            k,
            lengths,
        }
    }
}

/// μ, V, Q̃, A (online), V, Q̃, A (target), the policy's and the SRDN's gradients.
type Results<F> = [Vec<F>; 9];

fn unsplit<F: Float>(pi: &Policy<F>, q: &Srdn<F>, tq: &Srdn<F>, c: &Case<F>) -> Results<F> {
    let (mut pi, mut q, mut tq) = (pi.clone(), q.clone(), tq.clone());
    let (t, b, k, l) = (c.t, c.b, c.k, &c.lengths[..]);
    let mu = pi.forward(&c.obs, t, b, l).to_vec();
    let o = q.forward(&c.obs, &c.acts, t, b, k, l);
    let (v, qq, adv) = (o.v.to_vec(), o.q.to_vec(), o.adv.to_vec());
    let o = tq.forward_no_grad(&c.obs, &c.acts, t, b, k, l);
    let (tv, tqq, tadv) = (o.v.to_vec(), o.q.to_vec(), o.adv.to_vec());
    pi.params_mut().zero_grad();
    pi.backward(&c.d_mu);
    q.params_mut().zero_grad();
    q.backward(&c.d_v, &c.d_q);
    [mu, v, qq, adv, tv, tqq, tadv, pi.params().grads().to_vec(), q.params().grads().to_vec()]
}

struct Part<F> {
    pi: PolicyReplica<F>,
    q: SrdnReplica<F>,
    tq: SrdnReplica<F>,
}

/// One part's forward and backward passes on its sub-batch.
fn run_part<F: Float>(pi: &Policy<F>, q: &Srdn<F>, tq: &Srdn<F>, p: &mut Part<F>, sub: &readerlab_nn::split::SubBatch, c: &Case<F>) {
    let (cfg, k) = (*pi.config(), c.k);
    let (t, b, l) = (sub.steps(), sub.batch(), sub.lengths());
    let g = |x: &[F], w: usize| {
        let mut v = Vec::new();
        sub.gather(x, w, &mut v);
        v
    };
    let obs = g(&c.obs, cfg.obs_dim);
    let acts = g(&c.acts, k * cfg.act_dim);
    p.pi.forward(pi, &obs, t, b, l);
    p.q.forward(q, &obs, &acts, t, b, k, l);
    p.tq.forward_no_grad(tq, &obs, &acts, t, b, k, l);
    p.pi.zero_grad();
    p.pi.backward(pi, &g(&c.d_mu, cfg.act_dim));
    p.q.zero_grad();
    p.q.backward(q, &g(&c.d_v, 1), &g(&c.d_q, 1));
}

/// The same passes split into `threads` parts, on that many threads (or, with `threads_off`,
/// one part after the other on this one).
fn split<F: Float>(pi: &Policy<F>, q: &Srdn<F>, tq: &Srdn<F>, c: &Case<F>, threads: usize, threads_off: bool) -> Results<F> {
    let s = BatchSplit::balanced(&c.lengths, c.t, threads);
    let mut parts: Vec<Part<F>> = (0..threads).map(|_| Part { pi: pi.replica(), q: q.replica(), tq: tq.replica() }).collect();
    if threads_off {
        for (p, sub) in parts.iter_mut().zip(s.parts()) {
            run_part(pi, q, tq, p, sub, c);
        }
    } else {
        std::thread::scope(|sc| {
            let hs: Vec<_> = parts.iter_mut().zip(s.parts()).map(|(p, sub)| sc.spawn(move || run_part(pi, q, tq, p, sub, c))).collect();
            hs.into_iter().for_each(|h| h.join().unwrap());
        });
    }
    let cfg = *pi.config();
    let (t, b, k) = (c.t, c.b, c.k);
    let mut out: Results<F> = [
        vec![F::ZERO; t * b * cfg.act_dim],
        vec![F::ZERO; t * b],
        vec![F::ZERO; t * b],
        vec![F::ZERO; t * b * k],
        vec![F::ZERO; t * b],
        vec![F::ZERO; t * b],
        vec![F::ZERO; t * b * k],
        Vec::new(),
        Vec::new(),
    ];
    for (p, sub) in parts.iter().zip(s.parts()) {
        let (o, to) = (p.q.output(), p.tq.output());
        let srcs = [p.pi.mu(), o.v, o.q, o.adv, to.v, to.q, to.adv];
        let widths = [cfg.act_dim, 1, 1, k, 1, 1, k];
        for ((dst, src), w) in out.iter_mut().zip(srcs).zip(widths) {
            sub.scatter(src, w, dst);
        }
    }
    let (mut pi, mut q) = (pi.clone(), q.clone());
    pi.params_mut().zero_grad();
    q.params_mut().zero_grad();
    for p in &parts {
        pi.add_grads_from(&p.pi);
        q.add_grads_from(&p.q);
    }
    out[7] = pi.params().grads().to_vec();
    out[8] = q.params().grads().to_vec();
    out
}

fn split_case<F: Float>(cfg: NetConfig, seed: u64, tol_out: f64, tol_grad: f64) {
    let mut r = rng(seed);
    let pi = Policy::<F>::new(cfg, &mut r);
    let q = Srdn::<F>::new(cfg, &mut r);
    let mut tq = q.clone();
    tq.params_mut().values_mut().iter_mut().for_each(|v| *v *= F::from_f64(0.9));
    let c = Case::<F>::new(cfg, seed + 1);
    let want = unsplit(&pi, &q, &tq, &c);
    let names = ["mu", "v", "q", "adv", "target v", "target q", "target adv"];
    for threads in [2, 3] {
        let got = split(&pi, &q, &tq, &c, threads, false);
        let mut out_err: f64 = 0.0;
        for (i, name) in names.iter().enumerate() {
            let e = max_err(&got[i], &want[i]);
            assert!(e <= tol_out, "{name}, {threads} parts: {e:e}");
            out_err = out_err.max(e);
        }
        for (i, name) in [(7, "policy"), (8, "srdn")] {
            // Relative to the largest gradient: the sums are only reordered.
            let scale = want[i].iter().map(|g| g.to_f64().abs()).fold(0.0, f64::max);
            let e = got[i].iter().zip(&want[i]).map(|(a, b)| (a.to_f64() - b.to_f64()).abs()).fold(0.0, f64::max) / scale;
            println!("{} {cfg:?}, {threads} parts: outputs {out_err:.1e}, {name} gradient {e:.1e}", std::any::type_name::<F>());
            assert!(e <= tol_grad, "{name} gradient, {threads} parts: {e:e}");
        }
        // Deterministic: again, and one part after the other on one thread, bit for bit.
        let again = split(&pi, &q, &tq, &c, threads, false);
        let serial = split(&pi, &q, &tq, &c, threads, true);
        for i in 0..9 {
            assert!(got[i] == again[i], "result {i} changed between runs");
            assert!(got[i] == serial[i], "result {i} depends on the threads");
        }
    }
}

#[test]
fn split_batch_matches_the_whole_batch() {
    for (i, cfg) in configs().into_iter().enumerate() {
        split_case::<f32>(cfg, 40 + i as u64, 1e-6, 1e-5);
        split_case::<f64>(cfg, 40 + i as u64, 1e-13, 1e-12);
    }
}

#[test]
fn replicas_and_states_can_move_to_threads() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<PolicyReplica<f32>>();
    send_sync::<SrdnReplica<f32>>();
    send_sync::<PolicyState<f32>>();
}

#[test]
#[should_panic(expected = "other sizes")]
fn replicas_check_the_sizes() {
    let a = Policy::<f32>::new(configs()[0], &mut rng(1));
    let b = Policy::<f32>::new(configs()[1], &mut rng(1));
    let mut r = a.replica();
    r.forward(&b, &[0.0], 1, 1, &[1]);
}
