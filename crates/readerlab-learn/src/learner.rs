//! The learner a scenario's `[learner] algorithm` names: READER or the RDPGfD baseline. The
//! training loop, the actor and the checkpoints see only this.

use rand::Rng;
use readerlab_nn::{Adam, AdamConfig, Policy};
use readerlab_scenario::{Algorithm, LearnerConfig, ObservationNormMode};

use readerlab_tasks::TaskSpec;

use crate::episode::Episode;
use crate::normalize::ObservationNorm;
use crate::rdpgfd::Rdpgfd;
use crate::reader::Reader;
use crate::replay::JointReplay;
use crate::shared::{Behaviour, LearnError, LearningAlgorithm, StepStats};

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

impl Learner {
    /// Fresh networks for the algorithm `config` names, initialised from `rng`.
    pub fn new<R: Rng + ?Sized>(
        config: LearnerConfig,
        observation_size: usize,
        action_size: usize,
        action_low: &[f32],
        action_high: &[f32],
        rng: &mut R,
    ) -> Self {
        match config.algorithm {
            Algorithm::Reader => Learner::Reader(Reader::new(config, observation_size, action_size, action_low, action_high, rng)),
            Algorithm::Rdpgfd => Learner::Rdpgfd(Rdpgfd::new(config, observation_size, action_size, action_low, action_high, rng)),
        }
    }

    /// The learner a run of `config` on a task of `spec` starts from: fresh networks initialised
    /// from the network-initialisation stream of `seed`, and the observation scales from the
    /// task's bounds when `observation_norm = "bounds"` (a checkpoint restored over it replaces
    /// both). The one way the training loop, resume and evaluation build a learner.
    pub fn for_task(config: &LearnerConfig, spec: &TaskSpec, seed: u64) -> Self {
        let mut init = readerlab_tasks::seeding::stream(seed, readerlab_tasks::seeding::Purpose::NetworkInit);
        let mut learner = Learner::new(config.clone(), spec.observation.size(), spec.action.size(), &spec.action.low, &spec.action.high, &mut init);
        if config.observation_norm == ObservationNormMode::Bounds {
            learner.set_observation_norm(ObservationNorm::from_bounds(&spec.observation.low, &spec.observation.high));
        }
        learner
    }

    /// The algorithm, for what every algorithm does (the only two `match`es on the variant).
    pub fn algorithm(&self) -> &dyn LearningAlgorithm {
        match self {
            Learner::Reader(r) => r,
            Learner::Rdpgfd(r) => r,
        }
    }

    pub fn algorithm_mut(&mut self) -> &mut dyn LearningAlgorithm {
        match self {
            Learner::Reader(r) => r,
            Learner::Rdpgfd(r) => r,
        }
    }

    pub fn config(&self) -> &LearnerConfig {
        self.algorithm().config()
    }

    pub fn policy(&self) -> &Policy<f32> {
        self.behaviour().policy
    }

    pub fn behaviour(&self) -> Behaviour<'_> {
        self.algorithm().behaviour()
    }

    /// What the networks see of an observation ([`crate::normalize`]).
    pub fn observation_norm(&self) -> &ObservationNorm {
        self.behaviour().obs_norm
    }

    pub fn set_observation_norm(&mut self, norm: ObservationNorm) {
        *self.algorithm_mut().observation_norm_mut() = norm;
    }

    fn observation_size(&self) -> usize {
        self.policy().config().obs_dim
    }

    pub fn action_size(&self) -> usize {
        self.policy().config().act_dim
    }

    /// Threads for the learning step (READER uses them; RDPGfD runs on one).
    pub fn set_threads(&mut self, threads: usize) {
        self.algorithm_mut().set_threads(threads);
    }

    /// One learning step of the algorithm.
    pub fn learning_step(&mut self, replay: &mut JointReplay, rng: &mut dyn Rng) -> Result<StepStats, LearnError> {
        self.algorithm_mut().learning_step(replay, rng)
    }

    /// An Adam for behaviour cloning of the policy.
    pub fn cloning_optimizer(&self, learning_rate: f64) -> Adam<f32> {
        Adam::for_store(AdamConfig::new(learning_rate), self.policy().params())
    }

    /// One epoch of behaviour cloning of the policy ([`crate::cloning`]).
    pub fn behaviour_cloning_epoch(&mut self, demos: &[Episode], optimizer: &mut Adam<f32>, rng: &mut dyn Rng) -> f64 {
        self.algorithm_mut().behaviour_cloning_epoch(demos, optimizer, rng)
    }

    /// The learned state as named files of a checkpoint: every network and optimiser state as
    /// safetensors, then the observation statistics when they are used. `policy.safetensors`
    /// comes first and is what evaluation reads.
    pub fn checkpoint_files(&self) -> Result<Vec<(&'static str, Vec<u8>)>, readerlab_nn::NnError> {
        let mut files = self.algorithm().network_files()?;
        if self.config().observation_norm != ObservationNormMode::None {
            files.push((NORM_FILE, self.observation_norm().to_safetensors(self.observation_size())?));
        }
        Ok(files)
    }

    /// Load what [`Learner::checkpoint_files`] wrote; `file(name)` gives a file's bytes (or says
    /// why it cannot).
    pub fn restore<'a>(&mut self, file: impl Fn(&str) -> Result<&'a [u8], String>) -> Result<(), String> {
        if self.config().observation_norm != ObservationNormMode::None {
            let norm = ObservationNorm::from_safetensors(file(NORM_FILE)?, self.observation_size()).map_err(|e| format!("checkpoint/{NORM_FILE}: {e}"))?;
            self.set_observation_norm(norm);
        }
        self.algorithm_mut().restore_networks(&file)
    }
}
