//! The learner a scenario's `[learner] algorithm` names: READER or the RDPGfD baseline. The
//! training loop, the actor and the checkpoints see only this.

use rand::Rng;
use readerlab_nn::{Adam, AdamConfig, Policy};
use readerlab_scenario::{Algorithm, LearnerConfig, ObservationNormMode};

use crate::episode::Episode;
use crate::normalize::ObservationNorm;
use crate::rdpgfd::Rdpgfd;
use crate::reader::{LearnError, MeanMap, Reader, StepStats};
use crate::replay::JointReplay;

/// The checkpoint file of the observation statistics (only when `observation_norm` is not "none").
const NORM_FILE: &str = "observation_norm.safetensors";

/// One of the learning algorithms, in f32.
#[derive(Clone, Debug)]
// One learner per run, built once and never moved on a hot path: boxing the larger variant
// would only add an indirection to every learning step.
#[allow(clippy::large_enum_variant)]
pub enum Learner {
    Reader(Reader<f32>),
    Rdpgfd(Rdpgfd<f32>),
}

/// What acting needs: the policy, its mean map, the observation normalisation and the
/// exploration variance σ².
#[derive(Clone, Copy)]
pub struct Behaviour<'a> {
    pub policy: &'a Policy<f32>,
    pub mean_map: &'a MeanMap,
    pub obs_norm: &'a ObservationNorm,
    pub variance: f64,
}

impl Learner {
    /// Fresh networks for the algorithm `config` names, initialised from `rng`.
    pub fn new<R: Rng + ?Sized>(config: LearnerConfig, observation_size: usize, action_size: usize, action_low: &[f32], action_high: &[f32], rng: &mut R) -> Self {
        match config.algorithm {
            Algorithm::Reader => Learner::Reader(Reader::new(config, observation_size, action_size, action_low, action_high, rng)),
            Algorithm::Rdpgfd => Learner::Rdpgfd(Rdpgfd::new(config, observation_size, action_size, action_low, action_high, rng)),
        }
    }

    pub fn config(&self) -> &LearnerConfig {
        match self {
            Learner::Reader(r) => &r.config,
            Learner::Rdpgfd(r) => &r.config,
        }
    }

    pub fn policy(&self) -> &Policy<f32> {
        match self {
            Learner::Reader(r) => &r.policy,
            Learner::Rdpgfd(r) => &r.policy,
        }
    }

    pub fn behaviour(&self) -> Behaviour<'_> {
        let (policy, mean_map, obs_norm) = match self {
            Learner::Reader(r) => (&r.policy, &r.mean_map, &r.obs_norm),
            Learner::Rdpgfd(r) => (&r.policy, &r.mean_map, &r.obs_norm),
        };
        Behaviour { policy, mean_map, obs_norm, variance: self.config().action_variance }
    }

    /// What the networks see of an observation ([`crate::normalize`]).
    pub fn observation_norm(&self) -> &ObservationNorm {
        match self {
            Learner::Reader(r) => &r.obs_norm,
            Learner::Rdpgfd(r) => &r.obs_norm,
        }
    }

    pub fn set_observation_norm(&mut self, norm: ObservationNorm) {
        match self {
            Learner::Reader(r) => r.obs_norm = norm,
            Learner::Rdpgfd(r) => r.obs_norm = norm,
        }
    }

    fn observation_size(&self) -> usize {
        match self {
            Learner::Reader(r) => r.observation_size(),
            Learner::Rdpgfd(r) => r.observation_size(),
        }
    }

    pub fn action_size(&self) -> usize {
        match self {
            Learner::Reader(r) => r.action_size(),
            Learner::Rdpgfd(r) => r.action_size(),
        }
    }

    /// Threads for READER's learning step (RDPGfD runs on one).
    pub fn set_threads(&mut self, threads: usize) {
        if let Learner::Reader(r) = self {
            r.threads = threads;
        }
    }

    /// One learning step of the algorithm.
    pub fn learning_step<R: Rng + ?Sized>(&mut self, replay: &mut JointReplay, rng: &mut R) -> Result<StepStats, LearnError> {
        match self {
            Learner::Reader(r) => r.learning_step(replay, rng),
            Learner::Rdpgfd(r) => r.learning_step(replay, rng),
        }
    }

    /// An Adam for behaviour cloning of the policy.
    pub fn cloning_optimizer(&self, learning_rate: f64) -> Adam<f32> {
        Adam::for_store(AdamConfig::new(learning_rate), self.policy().params())
    }

    /// One epoch of behaviour cloning of the policy ([`crate::cloning`]).
    pub fn behaviour_cloning_epoch<R: Rng + ?Sized>(&mut self, demos: &[Episode], optimizer: &mut Adam<f32>, rng: &mut R) -> f64 {
        match self {
            Learner::Reader(r) => r.behaviour_cloning_epoch(demos, optimizer, rng),
            Learner::Rdpgfd(r) => {
                let sizes = (r.observation_size(), r.action_size(), r.config.batch_size);
                let mut batch = crate::cloning::CloningBatch::default();
                crate::cloning::behaviour_cloning_epoch(&mut r.policy, (&r.mean_map, &r.obs_norm), sizes, demos, optimizer, rng, &mut batch)
            }
        }
    }

    /// The learned state as named files of a checkpoint: every network and optimiser state as
    /// safetensors. `policy.safetensors` comes first and is what evaluation reads.
    pub fn checkpoint_files(&self) -> Result<Vec<(&'static str, Vec<u8>)>, readerlab_nn::NnError> {
        let mut files = self.network_files()?;
        if self.config().observation_norm != ObservationNormMode::None {
            files.push((NORM_FILE, self.observation_norm().to_safetensors(self.observation_size())?));
        }
        Ok(files)
    }

    fn network_files(&self) -> Result<Vec<(&'static str, Vec<u8>)>, readerlab_nn::NnError> {
        Ok(match self {
            Learner::Reader(r) => vec![
                ("policy.safetensors", r.policy.to_safetensors()?),
                ("srdn.safetensors", r.srdn.to_safetensors()?),
                ("target_srdn.safetensors", r.target.to_safetensors()?),
                ("policy_adam.safetensors", r.policy_optimizer.to_safetensors(r.policy.params().layout())?),
                ("value_adam.safetensors", r.value_optimizer.to_safetensors(r.srdn.params().layout())?),
            ],
            Learner::Rdpgfd(r) => vec![
                ("policy.safetensors", r.policy.to_safetensors()?),
                ("target_policy.safetensors", r.target_policy.to_safetensors()?),
                ("critic.safetensors", r.critic.to_safetensors()?),
                ("target_critic.safetensors", r.target_critic.to_safetensors()?),
                ("policy_adam.safetensors", r.policy_optimizer.to_safetensors(r.policy.params().layout())?),
                ("critic_adam.safetensors", r.critic_optimizer.to_safetensors(r.critic.params().layout())?),
            ],
        })
    }

    /// The names [`Learner::checkpoint_files`] writes, in order.
    pub fn checkpoint_names(&self) -> Vec<&'static str> {
        match self {
            Learner::Reader(_) => vec!["policy.safetensors", "srdn.safetensors", "target_srdn.safetensors", "policy_adam.safetensors", "value_adam.safetensors"],
            Learner::Rdpgfd(_) => vec!["policy.safetensors", "target_policy.safetensors", "critic.safetensors", "target_critic.safetensors", "policy_adam.safetensors", "critic_adam.safetensors"],
        }
    }

    /// Load what [`Learner::checkpoint_files`] wrote; `file(name)` gives a file's bytes (or says
    /// why it cannot).
    pub fn restore<'a>(&mut self, file: impl Fn(&str) -> Result<&'a [u8], String>) -> Result<(), String> {
        let named = |name: &str, e: readerlab_nn::NnError| format!("checkpoint/{name}: {e}");
        macro_rules! load {
            ($net:expr, $name:literal) => {
                $net.load_safetensors(file($name)?).map_err(|e| named($name, e))?
            };
        }
        macro_rules! load_adam {
            ($adam:expr, $net:expr, $name:literal) => {{
                let layout = $net.params().layout().clone();
                $adam.load_safetensors(&layout, file($name)?).map_err(|e| named($name, e))?
            }};
        }
        if self.config().observation_norm != ObservationNormMode::None {
            let norm = ObservationNorm::from_safetensors(file(NORM_FILE)?, self.observation_size()).map_err(|e| format!("checkpoint/{NORM_FILE}: {e}"))?;
            self.set_observation_norm(norm);
        }
        match self {
            Learner::Reader(r) => {
                load!(r.policy, "policy.safetensors");
                load!(r.srdn, "srdn.safetensors");
                load!(r.target, "target_srdn.safetensors");
                load_adam!(r.policy_optimizer, r.policy, "policy_adam.safetensors");
                load_adam!(r.value_optimizer, r.srdn, "value_adam.safetensors");
            }
            Learner::Rdpgfd(r) => {
                load!(r.policy, "policy.safetensors");
                load!(r.target_policy, "target_policy.safetensors");
                load!(r.critic, "critic.safetensors");
                load!(r.target_critic, "target_critic.safetensors");
                load_adam!(r.policy_optimizer, r.policy, "policy_adam.safetensors");
                load_adam!(r.critic_optimizer, r.critic, "critic_adam.safetensors");
            }
        }
        Ok(())
    }
}
