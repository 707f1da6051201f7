//! The joint prioritized episodic replay (docs/algorithm.md, "Prioritized episodic replay over the
//! joint buffer"; the paper's Section "Prioritized Episodic Demonstration and Experience Replay").
//!
//! - The demonstration buffer D is never evicted; the experience buffer E is a FIFO of
//!   [`ReplayConfig::experience_capacity`] episodes (default 1000). Both live in one slot array
//!   and one [`SumTree`], so they are sampled as **one** buffer.
//! - Each episode `i` has a priority `p_i > 0`; the tree holds `p_i^α` (α = 0.3), so a draw picks
//!   `i` with `P(i) = p_i^α / Σ_j p_j^α` in `O(log n)`. A batch is `b` independent draws (with
//!   replacement): `O(b log n)`, no allocation beyond the caller's output vector.
//! - Importance weight `w_i = (1 / (N·P(i)))^β`, `N` the number of **steps** in the joint buffer
//!   (Equation "weight"; β = [`ReplayConfig::is_exponent`], 1 by default). Weights are not
//!   normalised by their maximum (the paper does not; Schaul et al. do).
//! - `prioritized = false` (the paper's PER ablation) draws slots uniformly, `P(i) = 1/n`, and
//!   the same weight formula gives `w_i = (n/N)^β` (1 / mean episode length for β = 1).
//!   Priorities are still recorded, so the priority statistics stay meaningful.
//! - New episodes, demonstrations included, enter with the largest priority seen so far (a running
//!   maximum over every priority ever stored, starting at
//!   [`ReplayConfig::initial_max_priority`] = 1). Priorities change only through
//!   [`JointReplay::update_priorities`], after the episode was replayed; each stored priority is
//!   the caller's `η·max δ + (1 − η)·mean δ` **plus ε** ([`ReplayConfig::epsilon`]), which keeps
//!   every priority positive.
//! - [`EpisodeHandle`]s carry a globally unique, never reused episode id besides the slot, so an
//!   update for an episode that was evicted in the meantime is recognised and ignored.
//! - Randomness comes only from the generator the caller passes to [`JointReplay::sample_into`]
//!   (docs/design.md: one stream per purpose).
//!
//! # Checkpoints
//! [`JointReplay`] implements `Serialize`/`Deserialize` (any serde format): the configuration,
//! every episode with its id and priority, the sum tree's leaves, the FIFO order, the running
//! maximum and the next id. Deserialising validates every invariant and rebuilds the tree's
//! internal sums exactly from its leaves (see [`crate::sumtree`]), so a resumed replay samples,
//! updates and evicts bit for bit as the original would have. [`JointReplay::to_bytes`] /
//! [`JointReplay::from_bytes`] use the crate's chosen file format: a 16-byte magic, a
//! little-endian `u32` version, then [postcard](https://docs.rs/postcard) — compact, and floats
//! are stored as their raw bytes, so the round trip is exact (JSON's default float parsing is
//! not guaranteed to be).

use std::collections::VecDeque;
use std::io::{Read, Write};

use rand::{Rng, RngExt};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::episode::Episode;
use crate::sumtree::SumTree;

/// Replay settings; defaults are the paper's (Table I) and docs/algorithm.md's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplayConfig {
    /// FIFO capacity of the experience buffer E, in episodes (`≥ 1`); default 1000.
    pub experience_capacity: usize,
    /// Sample by priority (`true`, default) or uniformly (the PER ablation).
    pub prioritized: bool,
    /// Priority exponent α of `P(i) = p_i^α / Σ_j p_j^α` (`≥ 0`); default 0.3.
    pub alpha: f64,
    /// Exponent β of the importance weight `(1/(N·P(i)))^β` (`≥ 0`); default 1.
    pub is_exponent: f64,
    /// ε added to every priority given to [`JointReplay::update_priorities`] (`> 0`); default
    /// 1e-6.
    pub epsilon: f64,
    /// The running maximum priority before any update (`> 0`); default 1.
    pub initial_max_priority: f64,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig { experience_capacity: 1000, prioritized: true, alpha: 0.3, is_exponent: 1.0, epsilon: 1e-6, initial_max_priority: 1.0 }
    }
}

impl ReplayConfig {
    /// Checks the ranges documented on each field.
    pub fn validate(&self) -> Result<(), ReplayError> {
        let bad = |what: &str| Err(ReplayError::Config(what.to_string()));
        if self.experience_capacity == 0 {
            return bad("experience_capacity must be at least 1");
        }
        if u32::try_from(self.experience_capacity).is_err() {
            return bad("experience_capacity must fit in 32 bits");
        }
        if !(self.alpha.is_finite() && self.alpha >= 0.0) {
            return bad("alpha must be finite and non-negative");
        }
        if !(self.is_exponent.is_finite() && self.is_exponent >= 0.0) {
            return bad("is_exponent must be finite and non-negative");
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad("epsilon must be finite and positive");
        }
        if !(self.initial_max_priority.is_finite() && self.initial_max_priority > 0.0) {
            return bad("initial_max_priority must be finite and positive");
        }
        Ok(())
    }
}

/// What can go wrong with the replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("invalid replay configuration: {0}")]
    Config(String),
    #[error("cannot sample from an empty replay")]
    Empty,
    #[error("priority update {index} is {value}: priorities must be finite and non-negative")]
    InvalidPriority { index: usize, value: f64 },
    #[error("the replay would exceed 2^32 episodes")]
    TooManyEpisodes,
    #[error("not a readerlab replay file (bad magic)")]
    BadMagic,
    #[error("replay file version {0} is not supported (this build reads version {FORMAT_VERSION})")]
    UnsupportedVersion(u32),
    #[error("replay checkpoint: {0}")]
    Decode(String),
    #[error("replay checkpoint: {0}")]
    Io(#[from] std::io::Error),
}

/// A stable reference to one stored episode: its slot and its globally unique id. Handles of an
/// evicted episode stay harmless: [`JointReplay::get`] returns `None` for them and
/// [`JointReplay::update_priorities`] skips them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct EpisodeHandle {
    slot: u32,
    id: u64,
}

impl EpisodeHandle {
    /// Index in the joint slot array (reused after an eviction).
    pub fn slot(&self) -> usize {
        self.slot as usize
    }

    /// The episode's unique id: its insertion number, starting at 0, never reused.
    pub fn id(&self) -> u64 {
        self.id
    }
}

/// One draw of a batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub handle: EpisodeHandle,
    /// `P(i)` with which it was drawn (`1/n` when uniform).
    pub probability: f64,
    /// Importance weight `w_i = (1 / (N·P(i)))^β`.
    pub weight: f64,
}

/// What [`JointReplay::push`] did.
#[derive(Debug)]
pub struct Pushed {
    /// The new episode's handle.
    pub handle: EpisodeHandle,
    /// The oldest experience episode, when the FIFO was full: its handle (now stale) and the
    /// episode itself, whose buffers the caller may recycle.
    pub evicted: Option<(EpisodeHandle, Episode)>,
}

/// The paper's priority figure and buffer sizes, computed in `O(n)` without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PriorityStats {
    pub demonstrations: usize,
    pub experience: usize,
    /// Mean stored priority (ε included) of the demonstration episodes; `None` when D is empty.
    pub mean_demonstration_priority: Option<f64>,
    /// Mean stored priority (ε included) of the experience episodes; `None` when E is empty.
    pub mean_experience_priority: Option<f64>,
    /// The running maximum priority (what the next episode enters with).
    pub max_priority: f64,
    /// `N`, the number of steps in the joint buffer.
    pub total_steps: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Slot {
    id: u64,
    priority: f64,
    episode: Episode,
}

/// Everything that is checkpointed; the rest of [`JointReplay`] is derived from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    config: ReplayConfig,
    slots: Vec<Slot>,
    tree: SumTree,
    /// Slots of the experience episodes, oldest first.
    fifo: VecDeque<u32>,
    max_priority: f64,
    next_id: u64,
}

/// The joint buffer D ∪ E (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct JointReplay {
    state: State,
    /// Derived: `N = Σ_i L(i)`.
    total_steps: usize,
    /// Derived: `|D|`.
    demonstrations: usize,
}

/// Magic at the start of [`JointReplay::to_bytes`]' output.
pub const FORMAT_MAGIC: &[u8; 16] = b"readerlab-replay";
/// Version of the [`JointReplay::to_bytes`] format.
pub const FORMAT_VERSION: u32 = 1;

impl JointReplay {
    /// An empty replay.
    pub fn new(config: ReplayConfig) -> Result<Self, ReplayError> {
        config.validate()?;
        Ok(JointReplay {
            state: State { config, slots: Vec::new(), tree: SumTree::new(), fifo: VecDeque::new(), max_priority: config.initial_max_priority, next_id: 0 },
            total_steps: 0,
            demonstrations: 0,
        })
    }

    pub fn config(&self) -> &ReplayConfig {
        &self.state.config
    }

    /// The tree's leaf for priority `p`: `p^α`.
    fn leaf(&self, priority: f64) -> f64 {
        priority.powf(self.state.config.alpha)
    }

    /// Stores an episode in D (when [`Episode::is_demo`]) or E, with the largest priority seen so
    /// far (docs/algorithm.md: "New episodes, demonstrations included, enter with the largest priority
    /// seen so far"). When E is full, its oldest episode is evicted and returned; D never is.
    pub fn push(&mut self, episode: Episode) -> Result<Pushed, ReplayError> {
        let priority = self.state.max_priority;
        let leaf = self.leaf(priority);
        let id = self.state.next_id;
        let steps = episode.len();
        let is_demo = episode.is_demo();
        let reuse = !is_demo && self.state.fifo.len() == self.state.config.experience_capacity;
        let (slot, evicted) = if reuse {
            let slot = self.state.fifo.pop_front().expect("a full FIFO is not empty");
            let old = std::mem::replace(&mut self.state.slots[slot as usize], Slot { id, priority, episode });
            self.state.tree.set(slot as usize, leaf);
            self.total_steps -= old.episode.len();
            (slot, Some((EpisodeHandle { slot, id: old.id }, old.episode)))
        } else {
            let slot = u32::try_from(self.state.slots.len()).map_err(|_| ReplayError::TooManyEpisodes)?;
            self.state.slots.push(Slot { id, priority, episode });
            self.state.tree.push(leaf);
            (slot, None)
        };
        if is_demo {
            self.demonstrations += 1;
        } else {
            self.state.fifo.push_back(slot);
        }
        self.state.next_id += 1;
        self.total_steps += steps;
        Ok(Pushed { handle: EpisodeHandle { slot, id }, evicted })
    }

    /// Number of episodes in D ∪ E.
    pub fn len(&self) -> usize {
        self.state.slots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.state.slots.is_empty()
    }

    /// `|D|`.
    pub fn num_demonstrations(&self) -> usize {
        self.demonstrations
    }

    /// `|E|`.
    pub fn num_experience(&self) -> usize {
        self.state.fifo.len()
    }

    /// `N`, the number of steps in the joint buffer (Equation "weight").
    pub fn total_steps(&self) -> usize {
        self.total_steps
    }

    /// The running maximum priority: what the next episode enters with.
    pub fn max_priority(&self) -> f64 {
        self.state.max_priority
    }

    fn current(&self, handle: EpisodeHandle) -> Option<&Slot> {
        self.state.slots.get(handle.slot as usize).filter(|s| s.id == handle.id)
    }

    /// The episode, or `None` when the handle is stale (evicted).
    pub fn get(&self, handle: EpisodeHandle) -> Option<&Episode> {
        self.current(handle).map(|s| &s.episode)
    }

    /// The stored priority `p_i` (ε included), or `None` when the handle is stale.
    pub fn priority(&self, handle: EpisodeHandle) -> Option<f64> {
        self.current(handle).map(|s| s.priority)
    }

    /// `P(i)` under the current mode: `p_i^α / Σ_j p_j^α`, or `1/n` when uniform.
    pub fn probability(&self, handle: EpisodeHandle) -> Option<f64> {
        self.current(handle)?;
        Some(self.probability_of_slot(handle.slot as usize))
    }

    fn probability_of_slot(&self, slot: usize) -> f64 {
        if self.state.config.prioritized { self.state.tree.get(slot) / self.state.tree.total() } else { 1.0 / self.len() as f64 }
    }

    /// The importance weight `w_i = (1/(N·P(i)))^β` (Equation "weight", with the `is_exponent`
    /// option), or `None` when the handle is stale.
    pub fn weight(&self, handle: EpisodeHandle) -> Option<f64> {
        self.probability(handle).map(|p| self.weight_of_probability(p))
    }

    fn weight_of_probability(&self, probability: f64) -> f64 {
        let w = 1.0 / (self.total_steps as f64 * probability);
        let beta = self.state.config.is_exponent;
        if beta == 1.0 { w } else { w.powf(beta) }
    }

    /// Draws `batch_size` episodes independently, with replacement, by `P(i)` (docs/algorithm.md: "A
    /// batch is b = 32 episodes drawn independently by P"), into `out` (cleared first), in
    /// `O(b log n)`. Each prioritized draw consumes one `f64` from `rng`; each uniform draw one
    /// `random_range(0..n)`.
    pub fn sample_into<R: Rng + ?Sized>(&self, rng: &mut R, batch_size: usize, out: &mut Vec<Sample>) -> Result<(), ReplayError> {
        out.clear();
        if self.is_empty() {
            return Err(ReplayError::Empty);
        }
        out.reserve(batch_size);
        for _ in 0..batch_size {
            let slot = self.draw_joint(rng);
            out.push(self.sample_of(slot));
        }
        Ok(())
    }

    /// One slot drawn from D ∪ E by `P(i)` (one `f64`, or one `random_range` when uniform).
    fn draw_joint<R: Rng + ?Sized>(&self, rng: &mut R) -> usize {
        if self.state.config.prioritized {
            let u = rng.random::<f64>() * self.state.tree.total();
            self.state.tree.find(u).expect("every priority is positive")
        } else {
            rng.random_range(0..self.len())
        }
    }

    /// The draw of `slot`, with its probability and weight under `P(i)`.
    fn sample_of(&self, slot: usize) -> Sample {
        let probability = self.probability_of_slot(slot);
        Sample { handle: EpisodeHandle { slot: slot as u32, id: self.state.slots[slot].id }, probability, weight: self.weight_of_probability(probability) }
    }

    /// [`JointReplay::sample_into`] with a floor on the demonstrations' share (the `demo_share`
    /// option, docs/algorithm.md, Replay): each draw first takes one `f64` `u` from `rng`; when
    /// `u < share` (and D is not empty) the episode is drawn from D alone, by priority within D
    /// (uniformly when replay is uniform), else from D ∪ E as [`JointReplay::sample_into`] draws.
    /// Each sample keeps the probability and weight of `P(i)`. With `share = 0` this is
    /// [`JointReplay::sample_into`], draw for draw.
    pub fn sample_with_demo_share_into<R: Rng + ?Sized>(&self, rng: &mut R, batch_size: usize, share: f64, out: &mut Vec<Sample>) -> Result<(), ReplayError> {
        if share <= 0.0 || self.demonstrations == 0 {
            return self.sample_into(rng, batch_size, out);
        }
        out.clear();
        out.reserve(batch_size);
        let demo_slots: Vec<usize> = (0..self.len()).filter(|&s| self.state.slots[s].episode.is_demo()).collect();
        let leaf = |slot: usize| if self.state.config.prioritized { self.state.tree.get(slot) } else { 1.0 };
        let demo_total: f64 = demo_slots.iter().map(|&s| leaf(s)).sum();
        for _ in 0..batch_size {
            let from_demos = rng.random::<f64>() < share;
            let slot = if from_demos {
                let mut u = rng.random::<f64>() * demo_total;
                let mut chosen = *demo_slots.last().expect("D is not empty");
                for &s in &demo_slots {
                    if u < leaf(s) {
                        chosen = s;
                        break;
                    }
                    u -= leaf(s);
                }
                chosen
            } else {
                self.draw_joint(rng)
            };
            out.push(self.sample_of(slot));
        }
        Ok(())
    }

    /// [`JointReplay::sample_into`] into a new vector.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R, batch_size: usize) -> Result<Vec<Sample>, ReplayError> {
        let mut out = Vec::with_capacity(batch_size);
        self.sample_into(rng, batch_size, &mut out)?;
        Ok(out)
    }

    /// Sets the priorities of replayed episodes (docs/algorithm.md: "recorded when the episode is
    /// replayed (only then)"): each `(handle, p)` stores `p + ε`, with `p` the raw
    /// `η·max δ + (1 − η)·mean δ` of [`crate::targets::episode_priority`], and raises the running
    /// maximum. Stale handles (evicted episodes) are skipped; when a handle appears twice the last
    /// value wins. All values are checked before any is applied. Returns how many were applied.
    pub fn update_priorities(&mut self, updates: &[(EpisodeHandle, f64)]) -> Result<usize, ReplayError> {
        if let Some((index, &(_, value))) = updates.iter().enumerate().find(|(_, (_, p))| !(p.is_finite() && *p >= 0.0)) {
            return Err(ReplayError::InvalidPriority { index, value });
        }
        let mut applied = 0;
        for &(handle, raw) in updates {
            if self.current(handle).is_none() {
                continue;
            }
            let priority = raw + self.state.config.epsilon;
            let leaf = self.leaf(priority);
            let slot = handle.slot as usize;
            self.state.slots[slot].priority = priority;
            self.state.tree.set(slot, leaf);
            self.state.max_priority = self.state.max_priority.max(priority);
            applied += 1;
        }
        Ok(applied)
    }

    /// Every stored episode with its handle and priority, in slot order.
    pub fn iter(&self) -> impl Iterator<Item = (EpisodeHandle, &Episode, f64)> + '_ {
        self.state.slots.iter().enumerate().map(|(i, s)| (EpisodeHandle { slot: i as u32, id: s.id }, &s.episode, s.priority))
    }

    /// The demonstrations (D), in slot order (e.g. for behaviour-cloning pre-training).
    pub fn demonstrations(&self) -> impl Iterator<Item = (EpisodeHandle, &Episode)> + '_ {
        self.iter().filter(|(_, e, _)| e.is_demo()).map(|(h, e, _)| (h, e))
    }

    /// The experience (E), oldest first.
    pub fn experience(&self) -> impl Iterator<Item = (EpisodeHandle, &Episode)> + '_ {
        self.state.fifo.iter().map(|&slot| {
            let s = &self.state.slots[slot as usize];
            (EpisodeHandle { slot, id: s.id }, &s.episode)
        })
    }

    /// Average priority of demonstrations and of experience (docs/algorithm.md, "Training loop" item
    /// 3, the paper's priority figure), sizes, `N` and the running maximum.
    pub fn stats(&self) -> PriorityStats {
        let (mut demo_sum, mut exp_sum) = (0.0, 0.0);
        for s in &self.state.slots {
            if s.episode.is_demo() {
                demo_sum += s.priority;
            } else {
                exp_sum += s.priority;
            }
        }
        let mean = |sum: f64, n: usize| (n > 0).then(|| sum / n as f64);
        PriorityStats {
            demonstrations: self.demonstrations,
            experience: self.num_experience(),
            mean_demonstration_priority: mean(demo_sum, self.demonstrations),
            mean_experience_priority: mean(exp_sum, self.num_experience()),
            max_priority: self.state.max_priority,
            total_steps: self.total_steps,
        }
    }

    /// The checkpoint file format: [`FORMAT_MAGIC`], [`FORMAT_VERSION`] as little-endian `u32`,
    /// then the postcard encoding of the replay.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(20 + 16 * self.total_steps);
        out.extend_from_slice(FORMAT_MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        postcard::to_io(self, &mut out).expect("writing to a Vec cannot fail");
        out
    }

    /// Reads [`JointReplay::to_bytes`]' format, validating every invariant.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ReplayError> {
        let rest = bytes.strip_prefix(FORMAT_MAGIC.as_slice()).ok_or(ReplayError::BadMagic)?;
        if rest.len() < 4 {
            return Err(ReplayError::Decode("truncated header".into()));
        }
        let version = u32::from_le_bytes(rest[..4].try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            return Err(ReplayError::UnsupportedVersion(version));
        }
        let (replay, tail) = postcard::take_from_bytes::<JointReplay>(&rest[4..]).map_err(|e| ReplayError::Decode(e.to_string()))?;
        if !tail.is_empty() {
            return Err(ReplayError::Decode(format!("{} trailing bytes", tail.len())));
        }
        Ok(replay)
    }

    /// Writes [`JointReplay::to_bytes`] to `writer`.
    pub fn write_to<W: Write>(&self, mut writer: W) -> Result<(), ReplayError> {
        writer.write_all(&self.to_bytes())?;
        Ok(writer.flush()?)
    }

    /// Reads everything from `reader` and decodes it with [`JointReplay::from_bytes`].
    pub fn read_from<R: Read>(mut reader: R) -> Result<Self, ReplayError> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes)?;
        Self::from_bytes(&bytes)
    }

    /// Checks a deserialised state and derives the cached counts.
    fn from_state(state: State) -> Result<Self, String> {
        state.config.validate().map_err(|e| e.to_string())?;
        let n = state.slots.len();
        if state.tree.len() != n {
            return Err(format!("{} tree leaves for {n} episodes", state.tree.len()));
        }
        if u32::try_from(n).is_err() {
            return Err("more than 2^32 episodes".into());
        }
        if !(state.max_priority.is_finite() && state.max_priority > 0.0) {
            return Err(format!("maximum priority {} is not positive", state.max_priority));
        }
        let mut ids: Vec<u64> = Vec::with_capacity(n);
        let (mut total_steps, mut demonstrations) = (0, 0);
        for (i, s) in state.slots.iter().enumerate() {
            if !(s.priority.is_finite() && s.priority > 0.0) || s.priority > state.max_priority {
                return Err(format!("episode {i} has priority {} (maximum {})", s.priority, state.max_priority));
            }
            if state.tree.get(i) <= 0.0 {
                return Err(format!("episode {i} has a zero sampling weight"));
            }
            if s.id >= state.next_id {
                return Err(format!("episode {i} has id {} not below the next id {}", s.id, state.next_id));
            }
            ids.push(s.id);
            total_steps += s.episode.len();
            demonstrations += usize::from(s.episode.is_demo());
        }
        ids.sort_unstable();
        if ids.windows(2).any(|w| w[0] == w[1]) {
            return Err("two episodes share an id".into());
        }
        if state.fifo.len() != n - demonstrations || state.fifo.len() > state.config.experience_capacity {
            return Err(format!(
                "FIFO holds {} slots for {} experience episodes (capacity {})",
                state.fifo.len(),
                n - demonstrations,
                state.config.experience_capacity
            ));
        }
        let mut seen = vec![false; n];
        for &slot in &state.fifo {
            let slot = slot as usize;
            if slot >= n || seen[slot] || state.slots[slot].episode.is_demo() {
                return Err(format!("FIFO slot {slot} is out of range, repeated or a demonstration"));
            }
            seen[slot] = true;
        }
        Ok(JointReplay { state, total_steps, demonstrations })
    }
}

impl Serialize for JointReplay {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.state.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for JointReplay {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let state = State::deserialize(deserializer)?;
        JointReplay::from_state(state).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests;
