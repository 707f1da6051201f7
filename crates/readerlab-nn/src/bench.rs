//! Timing of the network part of one READER learning step, at the sizes of
//! `shared/bench/torch_reference.py`: policy forward over T+1 steps, n sampled actions per
//! step, SRDN forward with K = 1 + n actions, target-SRDN forward (no grad), SRDN and policy
//! backward, one Adam step on each network and the soft target update. Episodes have the
//! reference's lengths `T − (7b mod (T/2+1))` (+1 observation). The loss gradients are
//! arbitrary constants: computing targets is the learner's job and costs little.

use crate::adam::{Adam, AdamConfig};
use crate::gaussian::FixedGaussian;
use crate::nets::{NetConfig, Policy, Srdn, Widths};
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
    /// 1, or 2 to run the SRDN and target forwards, then the SRDN and policy backward passes
    /// (each with its Adam step), on two threads: the pattern a learner would use.
    pub threads: usize,
}

impl BenchConfig {
    /// READER's sizes (batch 32, n = 16, widths 64) for the given T, observation and action
    /// sizes; batch in the reference's order; 10 iterations.
    pub fn reader(steps: usize, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            steps,
            batch: 32,
            obs_dim,
            act_dim,
            samples: 16,
            widths: Widths::default(),
            iters: 10,
            sort_by_length: false,
            threads: 1,
        }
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
    /// Both Adam steps and the soft update (with two threads: the soft update only; the Adam
    /// steps are counted with the backward passes, and the two forwards and the two backwards
    /// are reported under the SRDN's names).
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

/// Runs the timing (single thread, `f32`).
pub fn run(c: BenchConfig) -> BenchReport {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let cfg = NetConfig::new(c.obs_dim, c.act_dim).with_widths(c.widths);
    let mut pi = Policy::<f32>::new(cfg, &mut rng);
    let mut q = Srdn::<f32>::new(cfg, &mut rng);
    let mut tq = q.clone();
    let mut opt_p = Adam::for_store(AdamConfig::new(1e-4), pi.params());
    let mut opt_q = Adam::for_store(AdamConfig::new(1e-3), q.params());
    let gauss = FixedGaussian::new(0.1, c.act_dim);

    let (t, b, k, ad) = (c.steps + 1, c.batch, c.samples + 1, c.act_dim);
    let mut lengths: Vec<usize> = (0..b)
        .map(|i| c.steps - (i * 7) % (c.steps / 2 + 1) + 1)
        .collect();
    if c.sort_by_length {
        lengths.sort_unstable_by(|x, y| y.cmp(x));
    }
    let obs: Vec<f32> = (0..t * b * c.obs_dim)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let taken: Vec<f32> = (0..t * b * ad)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let d_v: Vec<f32> = (0..t * b).map(|_| rng.random_range(-1.0..1.0)).collect();
    let d_q: Vec<f32> = (0..t * b).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut acts = vec![0.0f32; t * b * k * ad];
    let mut noise = vec![0.0f32; t * b * c.samples * ad];
    let zero_mu = vec![0.0f32; noise.len()];
    let mut d_mu = vec![0.0f32; t * b * ad];

    let mut ph: [Vec<f64>; 8] = Default::default();
    for it in 0..c.iters + 2 {
        let mut marks = [Instant::now(); 8];
        let mu = pi.forward(&obs, t, b, &lengths);
        marks[1] = Instant::now();
        gauss.sample(&zero_mu, &mut rng, &mut noise);
        for r in 0..t * b {
            let m = &mu[r * ad..(r + 1) * ad];
            acts[r * k * ad..(r * k + 1) * ad].copy_from_slice(&taken[r * ad..(r + 1) * ad]);
            for s in 0..c.samples {
                let dst = &mut acts[(r * k + 1 + s) * ad..(r * k + 2 + s) * ad];
                let src = &noise[(r * c.samples + s) * ad..(r * c.samples + s + 1) * ad];
                for ((d, &z), &mm) in dst.iter_mut().zip(src).zip(m) {
                    *d = mm + z;
                }
            }
        }
        for (d, (&a, &m)) in d_mu.iter_mut().zip(taken.iter().zip(mu)) {
            *d = 0.01 * (m - a);
        }
        marks[2] = Instant::now();
        if c.threads >= 2 {
            // SRDN forward on a second thread while this one runs the target forward.
            std::thread::scope(|sc| {
                sc.spawn(|| {
                    q.forward(&obs, &acts, t, b, k, &lengths);
                });
                tq.forward_no_grad(&obs, &acts, t, b, k, &lengths);
            });
            marks[3] = Instant::now();
            marks[4] = marks[3];
            // Both backward passes and Adam steps in parallel.
            std::thread::scope(|sc| {
                sc.spawn(|| {
                    q.params_mut().zero_grad();
                    q.backward(&d_v, &d_q);
                    opt_q.step(q.params_mut());
                });
                pi.params_mut().zero_grad();
                pi.backward(&d_mu);
                opt_p.step(pi.params_mut());
            });
            marks[5] = Instant::now();
            marks[6] = marks[5];
        } else {
            q.forward(&obs, &acts, t, b, k, &lengths);
            marks[3] = Instant::now();
            tq.forward_no_grad(&obs, &acts, t, b, k, &lengths);
            marks[4] = Instant::now();
            q.params_mut().zero_grad();
            q.backward(&d_v, &d_q);
            marks[5] = Instant::now();
            pi.params_mut().zero_grad();
            pi.backward(&d_mu);
            marks[6] = Instant::now();
            opt_q.step(q.params_mut());
            opt_p.step(pi.params_mut());
        }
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
