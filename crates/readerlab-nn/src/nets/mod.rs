//! READER's two networks (docs/algorithm.md, "Networks"), batched over padded time-major episodes.
//!
//! * [`Policy`]: obs → FC(fc, relu) → LSTM(lstm) → FC(head, relu) → linear mean μ (act dim).
//! * [`Srdn`]: obs → FC(fc, relu) → LSTM(lstm) = h, then `V(h)` = linear and
//!   `A(h, a) = linear_out(relu(W_h·h + b_h + W_a·a))` with `head` hidden units, where `W_h·h` is
//!   computed once per step and `W_a·a` added for each of the K actions of that step (the taken
//!   one first, then the n sampled ones): `Q̃ = V + A(a₀) − (1/n)·Σ_{k≥1} A(a_k)`.
//!
//! Tensor names follow the PyTorch reference (`shared/bench/torch_reference.py`): `fc1`,
//! `lstm`, `fc2`, `out` for the policy; `fc1`, `lstm`, `v`, `adv_h`, `adv_a` (no bias), `adv_o`
//! for the SRDN.
//!
//! Inputs and outputs are padded time-major arrays `[T, B, ·]` with `lengths[b]` valid steps per
//! sequence; inside, the networks pack the valid steps ([`PackPlan`]) so that every layer works
//! on `Σ lengths` rows and padding never reaches a gradient. Outputs are zero at padded steps;
//! upstream gradients there are ignored.
//!
//! A network owns its parameters ([`ParamStore`]) and a workspace that its forward pass fills
//! and its backward pass reads; the workspace only grows, so steady-state calls do not
//! allocate. The two networks share nothing and are `Send + Sync`. A replica
//! ([`PolicyReplica`], [`SrdnReplica`]) is a second workspace with its own gradient buffer that
//! runs the same passes with the network's parameters, borrowed at each call: several replicas
//! on several threads share one network and split a batch between them ([`crate::split`]).
//!
//! [`Policy::step`] runs the policy one step at a time for `n` environments, the LSTM state of
//! each kept in a [`PolicyState`]: the same products and cell as the forward pass, so stepping
//! through an episode reproduces [`Policy::forward`]'s μ.
//!
//! The files: [`policy`] (the policy, its replica and its step-by-step state), [`srdn`] (the
//! SRDN and its replica) and `advantage` (the advantage head's kernels the SRDN runs). What
//! every network has in common — its parameters in a [`ParamStore`], safetensors persistence and
//! the soft target update — is the [`Network`] trait, written once.

use std::collections::HashMap;
use std::path::Path;

use crate::error::NnError;
use crate::io::read_file;
use crate::params::ParamStore;

mod advantage;
pub mod policy;
pub mod srdn;

pub use policy::{Policy, PolicyReplica, PolicyState};
pub use srdn::{Srdn, SrdnOutput, SrdnReplica};

/// Layer widths (all 64 in the paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Widths {
    /// Units of the first fully connected layer.
    pub fc: usize,
    /// LSTM hidden size.
    pub lstm: usize,
    /// Units of the layer after the LSTM: the policy's second FC, the SRDN's advantage MLP.
    pub head: usize,
}

impl Default for Widths {
    fn default() -> Self {
        Self { fc: 64, lstm: 64, head: 64 }
    }
}

impl Widths {
    /// All three widths equal to `w`.
    pub fn uniform(w: usize) -> Self {
        Self { fc: w, lstm: w, head: w }
    }
}

/// Sizes of a network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NetConfig {
    /// Observation features per step.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Hidden widths.
    pub widths: Widths,
}

impl NetConfig {
    /// The paper's widths (64) for the given observation and action sizes.
    pub fn new(obs_dim: usize, act_dim: usize) -> Self {
        Self { obs_dim, act_dim, widths: Widths::default() }
    }
    /// The same sizes with other widths.
    pub fn with_widths(self, widths: Widths) -> Self {
        Self { widths, ..self }
    }
    pub(crate) fn metadata(&self, kind: &str) -> HashMap<String, String> {
        HashMap::from([
            ("network".to_string(), kind.to_string()),
            ("obs_dim".to_string(), self.obs_dim.to_string()),
            ("act_dim".to_string(), self.act_dim.to_string()),
            ("fc".to_string(), self.widths.fc.to_string()),
            ("lstm".to_string(), self.widths.lstm.to_string()),
            ("head".to_string(), self.widths.head.to_string()),
        ])
    }
}

/// What READER's and RDPGfD's networks share: sizes, a parameter store, safetensors persistence
/// (the metadata records the sizes and the kind) and the soft target update. Implementors give
/// the three accessors and their kind; the rest is written here once.
pub trait Network<F: crate::float::Float>: Sized {
    /// The `kind` of its safetensors metadata.
    const KIND: &'static str;

    /// Its sizes.
    fn net_config(&self) -> &NetConfig;
    /// Its parameters and their gradients.
    fn store(&self) -> &ParamStore<F>;
    /// The same, to change.
    fn store_mut(&mut self) -> &mut ParamStore<F>;

    /// Soft target update `self ← β·self + (1−β)·online`.
    fn soft_update_from(&mut self, online: &Self, beta: F) -> Result<(), NnError> {
        self.store_mut().soft_update_from(online.store(), beta)
    }

    /// Parameters as safetensors bytes (metadata: the sizes).
    fn to_safetensors(&self) -> Result<Vec<u8>, NnError> {
        self.store().to_safetensors(self.net_config().metadata(Self::KIND))
    }

    /// Loads parameters from safetensors bytes (strict, see [`crate::io`]).
    fn load_safetensors(&mut self, bytes: &[u8]) -> Result<(), NnError> {
        self.store_mut().load_safetensors(bytes).map(|_| ())
    }

    /// Saves the parameters to a file, atomically.
    fn save_file(&self, path: impl AsRef<Path>) -> Result<(), NnError> {
        crate::io::write_atomic(path.as_ref(), &self.to_safetensors()?)
    }

    /// Loads the parameters from a file.
    fn load_file(&mut self, path: impl AsRef<Path>) -> Result<(), NnError> {
        self.load_safetensors(&read_file(path.as_ref())?)
    }
}
