//! What READER, RDPGfD, behaviour cloning and the actor share: the learning step's error and
//! summary, the map from the policy's output to the Gaussian's mean, the networks' and optimisers'
//! settings from the scenario, the padded batch gather, and what acting needs of a learner. It
//! sits below every algorithm file, so none of them imports another's.

use rand::Rng;
use readerlab_nn::{Adam, AdamConfig, Float, NetConfig, Network, NnError, ParamLayout, Policy, Widths, gaussian};
use readerlab_scenario::{LearnerConfig, LogDensity, MeanBound};

use crate::episode::Episode;
use crate::normalize::ObservationNorm;
use crate::replay::JointReplay;

/// What went wrong in a learning step. Nothing is applied to the networks when a step fails.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("the replay cannot be sampled: {0}")]
    Replay(#[from] crate::replay::ReplayError),
    #[error("the {which} is not finite ({value}); the update was not applied")]
    NonFinite { which: &'static str, value: f64 },
}

/// Summary of one learning step, for metrics: a row of the run folder's one metrics table
/// (`readerlab_run::metrics`), which says how each statistic becomes a column.
pub use readerlab_run::StepStats;

/// A policy-mean element beyond this fraction of the half-range counts as saturated.
pub const SATURATED: f64 = 0.95;

/// The action range per dimension as its centre `c` and half-width `h`.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionRange {
    pub centre: Vec<f64>,
    pub half: Vec<f64>,
}

impl ActionRange {
    pub fn new(low: &[f32], high: &[f32]) -> Self {
        ActionRange {
            centre: low.iter().zip(high).map(|(&l, &h)| (l as f64 + h as f64) / 2.0).collect(),
            half: low.iter().zip(high).map(|(&l, &h)| (h as f64 - l as f64) / 2.0).collect(),
        }
    }

    /// Add one step's mean `mu` (one element per action dimension) to `extent`.
    pub fn measure<F: Float>(&self, mu: &[F], extent: &mut MeanExtent) {
        for ((&m, &c), &h) in mu.iter().zip(&self.centre).zip(&self.half) {
            let distance = (m.to_f64() - c).abs() / h;
            extent.sum += distance;
            extent.saturated += usize::from(distance > SATURATED);
            extent.elements += 1;
        }
    }
}

/// Running sums of [`ActionRange::measure`].
#[derive(Clone, Copy, Debug, Default)]
pub struct MeanExtent {
    sum: f64,
    saturated: usize,
    elements: usize,
}

impl MeanExtent {
    /// (mean `|μ − c| / h`, saturated share), NaN for no elements.
    pub fn means(&self) -> (f64, f64) {
        if self.elements == 0 {
            return (f64::NAN, f64::NAN);
        }
        let n = self.elements as f64;
        (self.sum / n, self.saturated as f64 / n)
    }
}

/// The policy's log-density of a stored action (docs/algorithm.md, Networks, option
/// `log_density`): the Gaussian's, or with each element the task clips (at or beyond a bound)
/// given the Gaussian's mass beyond that bound. The actor's behaviour `log μ` and the learner's
/// `log π` both come from here, so that `ρ = π/μ` is exactly 1 for an unchanged policy.
#[derive(Clone, Debug, PartialEq)]
pub enum PolicyDensity {
    Gaussian,
    Clipped { low: Vec<f64>, high: Vec<f64> },
}

impl PolicyDensity {
    pub fn new(mode: LogDensity, range: &ActionRange) -> Self {
        match mode {
            LogDensity::Gaussian => PolicyDensity::Gaussian,
            LogDensity::Clipped => PolicyDensity::Clipped {
                low: range.centre.iter().zip(&range.half).map(|(c, h)| c - h).collect(),
                high: range.centre.iter().zip(&range.half).map(|(c, h)| c + h).collect(),
            },
        }
    }

    /// Element `i`'s log-probability and its derivative in μ when the task clips it (`a` at or
    /// beyond a bound); `None` where the Gaussian density applies.
    pub fn tail(&self, i: usize, a: f64, mu: f64, variance: f64) -> Option<(f64, f64)> {
        match self {
            PolicyDensity::Gaussian => None,
            PolicyDensity::Clipped { low, high } => gaussian::clipped_tail(a, mu, variance.sqrt(), low[i], high[i]),
        }
    }

    /// `log π(a|μ)`: the Gaussian density's log over the elements inside the bounds plus the
    /// clipped elements' log-masses.
    pub fn log_density(&self, action: &[f32], mu: &[f64], variance: f64) -> f64 {
        if *self == PolicyDensity::Gaussian {
            return gaussian::log_density(action, mu, variance);
        }
        let (mut squared, mut inside, mut tails) = (0.0, 0, 0.0);
        for (i, (&a, &m)) in action.iter().zip(mu).enumerate() {
            match self.tail(i, a as f64, m, variance) {
                Some((log_mass, _)) => tails += log_mass,
                None => {
                    squared += (a as f64 - m).powi(2);
                    inside += 1;
                }
            }
        }
        gaussian::log_density_of_squared(squared, inside, variance) + tails
    }
}

/// The map from the policy network's output to the Gaussian's mean (docs/algorithm.md option
/// `mean_bound`): the identity, or `offset + scale·tanh(raw)` onto the action bounds.
#[derive(Clone, Debug, PartialEq)]
pub enum MeanMap {
    Identity,
    Tanh { offset: Vec<f64>, scale: Vec<f64> },
}

impl MeanMap {
    pub fn new(bound: MeanBound, range: &ActionRange) -> Self {
        match bound {
            MeanBound::None => MeanMap::Identity,
            MeanBound::Tanh => MeanMap::Tanh { offset: range.centre.clone(), scale: range.half.clone() },
        }
    }

    /// `μ = map(raw)`, element-wise over rows of `act_dim`.
    pub fn apply<F: Float>(&self, raw: &[F], mu: &mut [F]) {
        match self {
            MeanMap::Identity => mu.copy_from_slice(raw),
            MeanMap::Tanh { offset, scale } => {
                let d = offset.len();
                for (i, (m, &r)) in mu.iter_mut().zip(raw).enumerate() {
                    *m = F::from_f64(offset[i % d] + scale[i % d] * r.to_f64().tanh());
                }
            }
        }
    }

    /// Turn `∂L/∂μ` into `∂L/∂raw` in place, given the mapped `μ`.
    pub fn backward<F: Float>(&self, mu: &[F], grad: &mut [F]) {
        if let MeanMap::Tanh { offset, scale } = self {
            let d = offset.len();
            for (i, (g, &m)) in grad.iter_mut().zip(mu).enumerate() {
                let tanh = (m.to_f64() - offset[i % d]) / scale[i % d];
                *g = F::from_f64(g.to_f64() * scale[i % d] * (1.0 - tanh * tanh));
            }
        }
    }
}

/// The networks' sizes from the scenario's `[learner]` (Table I: FC 64, LSTM 64).
pub fn net_config(config: &LearnerConfig, observation_size: usize, action_size: usize) -> NetConfig {
    NetConfig::new(observation_size, action_size).with_widths(Widths { fc: config.hidden_size, lstm: config.lstm_size, head: config.hidden_size })
}

/// Adam at `learning_rate`, with global-norm clipping when `max_grad_norm` > 0.
pub fn adam_config(config: &LearnerConfig, learning_rate: f64) -> AdamConfig {
    let adam = AdamConfig::new(learning_rate);
    if config.max_grad_norm > 0.0 { adam.with_clip_norm(config.max_grad_norm) } else { adam }
}

/// Episodes as a padded time-major batch (docs/design.md: a batch is a gather plus padding):
/// `observations` `[T+1, b, obs]` (normalised by `norm`) and `taken` `[T+1, b, act]` (zero past
/// each episode's end), where `T + 1` (returned) is the longest episode's length plus its final
/// observation.
pub fn gather_padded<F: Float>(
    episodes: &[&Episode],
    (obs_dim, norm): (usize, &ObservationNorm),
    act_dim: usize,
    observations: &mut Vec<F>,
    taken: &mut Vec<F>,
) -> usize {
    let b = episodes.len();
    let rows = episodes.iter().map(|e| e.len() + 1).max().unwrap_or(0);
    resize(observations, rows * b * obs_dim);
    resize(taken, rows * b * act_dim);
    for (j, episode) in episodes.iter().enumerate() {
        for t in 0..=episode.len() {
            let at = (t * b + j) * obs_dim;
            for (i, (dst, &src)) in observations[at..at + obs_dim].iter_mut().zip(episode.observation(t)).enumerate() {
                *dst = F::from_f64(norm.element(i, src));
            }
        }
        for t in 0..episode.len() {
            let at = (t * b + j) * act_dim;
            for (dst, &src) in taken[at..at + act_dim].iter_mut().zip(episode.action(t)) {
                *dst = F::from_f64(src as f64);
            }
        }
    }
    rows
}

pub fn resize<F: Float>(v: &mut Vec<F>, n: usize) {
    v.clear();
    v.resize(n, F::ZERO);
}

/// What acting needs: the policy, its mean map, the observation normalisation and the
/// exploration variance σ².
#[derive(Clone, Copy)]
pub struct Behaviour<'a> {
    pub policy: &'a Policy<f32>,
    pub mean_map: &'a MeanMap,
    pub obs_norm: &'a ObservationNorm,
    pub variance: f64,
    pub density: &'a PolicyDensity,
}

/// A learning algorithm as the training loop, the actor and the checkpoints see it. READER
/// ([`crate::reader::Reader`]) and RDPGfD ([`crate::rdpgfd::Rdpgfd`]) implement it;
/// [`crate::learner::Learner`] is the one a scenario names.
pub trait LearningAlgorithm {
    fn config(&self) -> &LearnerConfig;

    /// The policy, its mean map and observation normalisation, and the exploration variance.
    fn behaviour(&self) -> Behaviour<'_>;

    /// What the networks see of an observation ([`crate::normalize`]); the training loop sets it
    /// once the first episodes are in.
    fn observation_norm_mut(&mut self) -> &mut ObservationNorm;

    /// One learning step over the replay; `rng` draws the batch (and whatever else the algorithm
    /// samples). Nothing is applied to the networks when it fails.
    fn learning_step(&mut self, replay: &mut JointReplay, rng: &mut dyn Rng) -> Result<StepStats, LearnError>;

    /// One epoch of behaviour cloning of the policy ([`crate::cloning`]); returns its mean loss.
    fn behaviour_cloning_epoch(&mut self, demos: &[Episode], optimizer: &mut Adam<f32>, rng: &mut dyn Rng) -> f64;

    /// Every network and optimiser state as named safetensors files, `policy.safetensors`
    /// first (what evaluation reads).
    fn network_files(&self) -> Result<Vec<(&'static str, Vec<u8>)>, NnError>;

    /// Load what [`LearningAlgorithm::network_files`] wrote; `file(name)` gives a file's bytes
    /// (or says why it cannot).
    fn restore_networks(&mut self, file: CheckpointFile<'_, '_>) -> Result<(), String>;

    /// The policy optimiser's learning rate, and setting it (the policy hold, [`crate::hold`]).
    fn policy_learning_rate(&self) -> f64;
    fn set_policy_learning_rate(&mut self, rate: f64);

    /// Whether a learning step applies its policy update (the value warm-up turns it off,
    /// docs/algorithm.md, Training loop): when off, the step skips the policy's optimiser step,
    /// so the policy and its Adam state stay exactly as they are; the value side, and whatever
    /// tracks the policy (READER's average policy, RDPGfD's target policy), update as usual.
    fn set_policy_updates(&mut self, on: bool);

    /// Threads for the learning step, where the algorithm can use them (it never changes the
    /// results).
    fn set_threads(&mut self, _threads: usize) {}
}

/// A checkpoint's file by name (or why it cannot be had), as [`LearningAlgorithm::restore_networks`] gets it.
pub type CheckpointFile<'f, 'a> = &'f dyn Fn(&str) -> Result<&'a [u8], String>;

/// Load the network file `name` into `net`; the error names the file.
pub fn load_network<N: Network<f32>>(net: &mut N, file: CheckpointFile<'_, '_>, name: &str) -> Result<(), String> {
    net.load_safetensors(file(name)?).map_err(|e| format!("checkpoint/{name}: {e}"))
}

/// Load the optimiser state `name` (of the parameters `layout` describes) into `adam`.
pub fn load_optimizer(adam: &mut Adam<f32>, layout: &ParamLayout, file: CheckpointFile<'_, '_>, name: &str) -> Result<(), String> {
    adam.load_safetensors(layout, file(name)?).map_err(|e| format!("checkpoint/{name}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipped_densities_replace_only_the_clipped_elements() {
        let range = ActionRange::new(&[-1.0, 0.0, -2.0], &[1.0, 1.0, 2.0]);
        let clipped = PolicyDensity::new(LogDensity::Clipped, &range);
        let (mu, variance) = ([0.2, 0.9, -1.5], 0.1);
        // Inside every bound: the Gaussian's density, bit for bit.
        let inside = [0.5f32, 0.3, 1.9];
        assert_eq!(clipped.log_density(&inside, &mu, variance).to_bits(), gaussian::log_density(&inside, &mu, variance).to_bits());
        assert_eq!(PolicyDensity::new(LogDensity::Gaussian, &range), PolicyDensity::Gaussian);
        // The second element past its upper bound 1, the third at its lower bound −2: their
        // masses beyond the bound, the first element's density.
        let action = [0.5f32, 1.4, -2.0];
        let sigma = variance.sqrt();
        let want = gaussian::log_density(&action[..1], &mu[..1], variance)
            + gaussian::log_normal_cdf((0.9 - 1.0) / sigma)
            + gaussian::log_normal_cdf((-2.0 + 1.5) / sigma);
        assert!((clipped.log_density(&action, &mu, variance) - want).abs() < 1e-12);
        assert_eq!(clipped.tail(0, 0.5, 0.2, variance), None);
        assert_eq!(PolicyDensity::Gaussian.tail(1, 1.4, 0.9, variance), None, "the paper's density clips nothing");
    }

    #[test]
    fn the_mean_extent_is_in_half_ranges_of_each_dimension() {
        // Dimension 0 spans [-1, 1], dimension 1 spans [0, 4] (centre 2, half-width 2).
        let range = ActionRange::new(&[-1.0, 0.0], &[1.0, 4.0]);
        let mut extent = MeanExtent::default();
        range.measure(&[0.5f32, 2.0], &mut extent); // 0.5 and 0
        range.measure(&[-3.0f32, 3.96], &mut extent); // 3 (saturated) and 0.98 (saturated)
        let (mean, saturation) = extent.means();
        assert!((mean - (0.5 + 0.0 + 3.0 + 0.98) / 4.0).abs() < 1e-6, "{mean}");
        assert_eq!(saturation, 0.5);
        assert!(MeanExtent::default().means().0.is_nan(), "no elements, no mean");
    }

    #[test]
    fn the_tanh_mean_map_spans_the_action_range() {
        let range = ActionRange::new(&[0.0], &[4.0]);
        let map = MeanMap::new(MeanBound::Tanh, &range);
        let mut mu = [0.0f64; 2];
        map.apply(&[0.0f64, 50.0], &mut mu);
        assert_eq!(mu, [2.0, 4.0]);
    }
}
