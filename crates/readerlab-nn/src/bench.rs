//! Timing of the network part of one READER learning step, at the sizes of
//! `shared/bench/torch_reference.py`: policy forward over T+1 steps, n sampled actions per
//! step, SRDN forward with K = 1 + n actions, target-SRDN forward (no grad), SRDN and policy
//! backward, one Adam step on each network and the soft target update. Episodes have the
//! reference's lengths `T − (7b mod (T/2+1))` (+1 observation). The loss gradients are
//! arbitrary constants: computing targets is the learner's job and costs little.
//!
//! With [`BenchConfig::threads`] > 1 the batch is split ([`BatchSplit::balanced`]) and each
//! thread runs everything per sequence on its share with replicas of the networks
//! ([`crate::split`]): policy forward, sampling (a generator per part), SRDN and target
//! forwards, SRDN and policy backward; then the calling thread adds the replicas' gradients in
//! part order and takes the Adam steps and the soft update. This is the pattern a learner would
//! use.

use crate::adam::{Adam, AdamConfig};
use crate::gaussian::FixedGaussian;
use crate::nets::{NetConfig, Network, Policy, PolicyReplica, Srdn, SrdnReplica, Widths};
use crate::split::{BatchSplit, SubBatch};
use rand::{RngExt, SeedableRng};
use std::fmt;
use std::time::Instant;

/// What to time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BenchConfig {
    /// Episode steps T (the networks see T + 1 observations).
    pub steps: usize,
    /// Episodes per batch.
    pub batch: usize,
    /// Observation size.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Sampled actions per step n (K = n + 1).
    pub samples: usize,
    /// Layer widths.
    pub widths: Widths,
    /// Timed iterations (after 2 warm-up ones).
    pub iters: usize,
    /// Order the batch by non-increasing length (the networks pack the batch themselves, so
    /// this should make no difference).
    pub sort_by_length: bool,
    /// Threads: 1, or more to split the batch across that many threads (see the module
    /// documentation).
    pub threads: usize,
}

impl BenchConfig {
    /// READER's sizes (batch 32, n = 16, widths 64) for the given T, observation and action
    /// sizes; batch in the reference's order; 10 iterations.
    pub fn reader(steps: usize, obs_dim: usize, act_dim: usize) -> Self {
        Self { steps, batch: 32, obs_dim, act_dim, samples: 16, widths: Widths::default(), iters: 10, sort_by_length: false, threads: 1 }
    }
}

/// Median milliseconds of each phase over the timed iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchReport {
    /// What was timed.
    pub config: BenchConfig,
    /// Policy forward.
    pub policy_forward_ms: f64,
    /// Sampling the n actions per step from π.
    pub sample_ms: f64,
    /// SRDN forward.
    pub srdn_forward_ms: f64,
    /// Target SRDN forward (no grad).
    pub target_forward_ms: f64,
    /// SRDN backward.
    pub srdn_backward_ms: f64,
    /// Policy backward.
    pub policy_backward_ms: f64,
    /// Both Adam steps and the soft update (with several threads, also adding the replicas'
    /// gradients; the phases before are those of part 0, on the calling thread, and the time
    /// spent waiting for the other parts counts here too).
    pub optimiser_ms: f64,
    /// Median of the whole sequence.
    pub total_ms: f64,
    /// Fastest whole sequence.
    pub min_total_ms: f64,
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.config;
        write!(
            f,
            "T={} obs={} act={} batch={} n={} threads={}: median {:.2} ms, min {:.2} ms (policy fwd {:.2}, sample {:.2}, srdn fwd {:.2}, target fwd {:.2}, srdn bwd {:.2}, policy bwd {:.2}, adam+soft {:.2})",
            c.steps,
            c.obs_dim,
            c.act_dim,
            c.batch,
            c.samples,
            c.threads,
            self.total_ms,
            self.min_total_ms,
            self.policy_forward_ms,
            self.sample_ms,
            self.srdn_forward_ms,
            self.target_forward_ms,
            self.srdn_backward_ms,
            self.policy_backward_ms,
            self.optimiser_ms
        )
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    v[v.len() / 2]
}

/// A batch (or one part of it) and the buffers its step fills.
struct Work {
    t: usize,
    b: usize,
    lengths: Vec<usize>,
    obs: Vec<f32>,
    taken: Vec<f32>,
    d_v: Vec<f32>,
    d_q: Vec<f32>,
    acts: Vec<f32>,
    noise: Vec<f32>,
    zero_mu: Vec<f32>,
    d_mu: Vec<f32>,
    rng: rand_chacha::ChaCha8Rng,
}

impl Work {
    #[allow(clippy::too_many_arguments)]
    fn new(c: &BenchConfig, t: usize, lengths: Vec<usize>, obs: Vec<f32>, taken: Vec<f32>, d_v: Vec<f32>, d_q: Vec<f32>, seed: u64) -> Self {
        let (b, k, ad) = (lengths.len(), c.samples + 1, c.act_dim);
        Self {
            t,
            b,
            lengths,
            obs,
            taken,
            d_v,
            d_q,
            acts: vec![0.0; t * b * k * ad],
            noise: vec![0.0; t * b * c.samples * ad],
            zero_mu: vec![0.0; t * b * c.samples * ad],
            d_mu: vec![0.0; t * b * ad],
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn part(&self, c: &BenchConfig, sub: &SubBatch, seed: u64) -> Self {
        let g = |x: &[f32], w: usize| {
            let mut v = Vec::new();
            sub.gather(x, w, &mut v);
            v
        };
        Self::new(c, sub.steps(), sub.lengths().to_vec(), g(&self.obs, c.obs_dim), g(&self.taken, c.act_dim), g(&self.d_v, 1), g(&self.d_q, 1), seed)
    }

    /// Samples n actions per step around `mu`, fills `acts` (taken first) and an arbitrary
    /// ∂L/∂μ.
    fn sample(&mut self, c: &BenchConfig, gauss: &FixedGaussian, mu: &[f32]) {
        let (k, ad) = (c.samples + 1, c.act_dim);
        gauss.sample(&self.zero_mu, &mut self.rng, &mut self.noise);
        for r in 0..self.t * self.b {
            let m = &mu[r * ad..(r + 1) * ad];
            self.acts[r * k * ad..(r * k + 1) * ad].copy_from_slice(&self.taken[r * ad..(r + 1) * ad]);
            for s in 0..c.samples {
                let dst = &mut self.acts[(r * k + 1 + s) * ad..(r * k + 2 + s) * ad];
                let src = &self.noise[(r * c.samples + s) * ad..(r * c.samples + s + 1) * ad];
                for ((d, &z), &mm) in dst.iter_mut().zip(src).zip(m) {
                    *d = mm + z;
                }
            }
        }
        for (d, (&a, &m)) in self.d_mu.iter_mut().zip(self.taken.iter().zip(mu)) {
            *d = 0.01 * (m - a);
        }
    }
}

/// One thread's share: replicas, its sub-batch, the time marks of its phases.
struct Part {
    work: Work,
    pi: PolicyReplica<f32>,
    q: SrdnReplica<f32>,
    tq: SrdnReplica<f32>,
    marks: [Instant; 7],
}

impl Part {
    fn step(&mut self, c: &BenchConfig, gauss: &FixedGaussian, nets: (&Policy<f32>, &Srdn<f32>, &Srdn<f32>)) {
        let (pi, q, tq) = nets;
        let w = &mut self.work;
        let (t, b, k) = (w.t, w.b, c.samples + 1);
        let m = &mut self.marks;
        m[0] = Instant::now();
        let mu = self.pi.forward(pi, &w.obs, t, b, &w.lengths);
        m[1] = Instant::now();
        w.sample(c, gauss, mu);
        m[2] = Instant::now();
        self.q.forward(q, &w.obs, &w.acts, t, b, k, &w.lengths);
        m[3] = Instant::now();
        self.tq.forward_no_grad(tq, &w.obs, &w.acts, t, b, k, &w.lengths);
        m[4] = Instant::now();
        self.q.zero_grad();
        self.q.backward(q, &w.d_v, &w.d_q);
        m[5] = Instant::now();
        self.pi.zero_grad();
        self.pi.backward(pi, &w.d_mu);
        m[6] = Instant::now();
    }
}

/// Runs the timing (`f32`, on `c.threads` threads).
///
/// # Panics
/// If `c.threads` is 0.
pub fn run(c: BenchConfig) -> BenchReport {
    assert!(c.threads > 0, "bench: 0 threads");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let cfg = NetConfig::new(c.obs_dim, c.act_dim).with_widths(c.widths);
    let mut pi = Policy::<f32>::new(cfg, &mut rng);
    let mut q = Srdn::<f32>::new(cfg, &mut rng);
    let mut tq = q.clone();
    let mut opt_p = Adam::for_store(AdamConfig::new(1e-4), pi.params());
    let mut opt_q = Adam::for_store(AdamConfig::new(1e-3), q.params());
    let gauss = FixedGaussian::new(0.1, c.act_dim);

    let (t, b, k, ad) = (c.steps + 1, c.batch, c.samples + 1, c.act_dim);
    let mut lengths: Vec<usize> = (0..b).map(|i| c.steps - (i * 7) % (c.steps / 2 + 1) + 1).collect();
    if c.sort_by_length {
        lengths.sort_unstable_by(|x, y| y.cmp(x));
    }
    let mut randv = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let obs = randv(t * b * c.obs_dim);
    let taken = randv(t * b * ad);
    let d_v = randv(t * b);
    let d_q = randv(t * b);
    let mut whole = Work::new(&c, t, lengths, obs, taken, d_v, d_q, 8);
    let split = BatchSplit::balanced(&whole.lengths, t, c.threads);
    let mut parts: Vec<Part> = split
        .parts()
        .iter()
        .enumerate()
        .map(|(i, sub)| Part { work: whole.part(&c, sub, 8 + i as u64), pi: pi.replica(), q: q.replica(), tq: tq.replica(), marks: [Instant::now(); 7] })
        .collect();

    let mut ph: [Vec<f64>; 8] = Default::default();
    for it in 0..c.iters + 2 {
        let mut marks = [Instant::now(); 8];
        if c.threads == 1 {
            let w = &mut whole;
            let mu = pi.forward(&w.obs, t, b, &w.lengths);
            marks[1] = Instant::now();
            w.sample(&c, &gauss, mu);
            marks[2] = Instant::now();
            q.forward(&w.obs, &w.acts, t, b, k, &w.lengths);
            marks[3] = Instant::now();
            tq.forward_no_grad(&w.obs, &w.acts, t, b, k, &w.lengths);
            marks[4] = Instant::now();
            q.params_mut().zero_grad();
            q.backward(&w.d_v, &w.d_q);
            marks[5] = Instant::now();
            pi.params_mut().zero_grad();
            pi.backward(&w.d_mu);
            marks[6] = Instant::now();
        } else {
            let nets = (&pi, &q, &tq);
            let gauss = &gauss;
            let c = &c;
            std::thread::scope(|sc| {
                let (first, rest) = parts.split_first_mut().expect("threads > 0");
                let others: Vec<_> = rest.iter_mut().map(|p| sc.spawn(move || p.step(c, gauss, nets))).collect();
                first.step(c, gauss, nets);
                for h in others {
                    h.join().expect("bench part panicked");
                }
            });
            marks[1..7].copy_from_slice(&parts[0].marks[1..7]);
            pi.params_mut().zero_grad();
            q.params_mut().zero_grad();
            for p in &parts {
                pi.add_grads_from(&p.pi);
                q.add_grads_from(&p.q);
            }
        }
        opt_q.step(q.params_mut());
        opt_p.step(pi.params_mut());
        tq.soft_update_from(&q, 0.99).expect("same layout");
        marks[7] = Instant::now();
        if it >= 2 {
            for i in 1..8 {
                ph[i - 1].push((marks[i] - marks[i - 1]).as_secs_f64() * 1e3);
            }
            ph[7].push((marks[7] - marks[0]).as_secs_f64() * 1e3);
        }
    }
    BenchReport {
        config: c,
        policy_forward_ms: median(&mut ph[0]),
        sample_ms: median(&mut ph[1]),
        srdn_forward_ms: median(&mut ph[2]),
        target_forward_ms: median(&mut ph[3]),
        srdn_backward_ms: median(&mut ph[4]),
        policy_backward_ms: median(&mut ph[5]),
        optimiser_ms: median(&mut ph[6]),
        min_total_ms: ph[7].iter().copied().fold(f64::INFINITY, f64::min),
        total_ms: median(&mut ph[7]),
    }
}
