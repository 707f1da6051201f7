//! READER and the RDPGfD baseline: replay, targets, learning steps, acting and the training loop.
//!
//! The specification is `docs/algorithm.md` (the paper made precise, in this repository); every function
//! names the section it implements.
//!
//! - [`episode`]: [`Episode`], the unit of replay, stored contiguously (observations `L + 1`
//!   including the final one, unclipped actions `L`, rewards `L`, behaviour log-densities `L` or
//!   none for a demonstration, `terminated` / `truncated` / `is_demo`), validated on
//!   construction and on deserialisation; `Episode::from_rollout` and `from_demonstration` make
//!   one from a task's trajectory.
//! - [`targets`]: pure per-episode functions — Retrace `Q_ret` (with the `trace_ratio` option),
//!   the demonstrations' one-step `Q0`, `V_target`, the truncated policy weights `min(c, ρ)`,
//!   TD errors and the episode priority `η·max δ + (1 − η)·mean δ` — all with the termination /
//!   truncation rule at the end of the episode; [`EpisodeTargets`] computes them all for one
//!   episode into reused buffers.
//! - [`sumtree`]: the `O(log n)` proportional sampler under the replay.
//! - [`replay`]: [`JointReplay`], the demonstration buffer D (never evicted) and the FIFO
//!   experience buffer E sampled as one prioritized buffer, with importance weights
//!   `(1/(N·P(i)))^β` over `N` steps, stable handles, priority statistics and a bit-exact
//!   checkpoint format.
//!
//! - [`shared`]: what the algorithms, cloning and the actor share (the learning step's error and
//!   summary, the mean map, network and optimiser settings, the padded batch gather); every
//!   algorithm file imports from it and none from another.
//! - [`hold`]: the policy hold, the training loop's one learning-rate change (an option).
//! - [`rdpgfd`]: the RDPGfD baseline (docs/algorithm.md, RDPGfD) over the same replay; [`learner`]
//!   is the one of the two a scenario names, as the training loop, actor and checkpoints see it;
//!   [`cloning`]: behaviour-cloning pre-training of either policy.
//!
//! Numbers: observations and actions are `f32` (the tasks' and networks' type); rewards,
//! log-densities, targets, priorities and weights are `f64`.

pub mod actor;
pub mod bench;
pub mod checkpoint;
pub mod cloning;
pub mod episode;
pub mod hold;
pub mod learner;
pub mod normalize;
pub mod rdpgfd;
pub mod reader;
pub mod replay;
pub mod shared;
pub mod sumtree;
pub mod targets;
pub mod train;
pub mod trust_region;

pub use episode::{Episode, EpisodeError, EpisodeParts};
pub use replay::{EpisodeHandle, JointReplay, PriorityStats, Pushed, ReplayConfig, ReplayError, Sample};
pub use sumtree::SumTree;
pub use targets::{EpisodeTargets, Source, TargetInputs, TargetParams, TraceRatio};
