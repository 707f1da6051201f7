//! # readerlab-nn
//!
//! The small neural-network crate under READER: explicit forward and backward passes, no
//! autograd, batched over padded episodes. It knows nothing of tasks, replay or visualisation.
//!
//! **Layout.** The networks take and return time-major `[T, B, features]` arrays, row-major and
//! contiguous. Sequences are padded to T; `lengths[b]` (≤ T) says how many steps of sequence `b`
//! are real. Inside, the valid steps are packed ([`PackPlan`], like PyTorch's `PackedSequence`):
//! every layer works on the `Σ lengths` valid rows as one matrix (one gemm per dense layer, one
//! for the LSTM's input projection), sequences that have ended drop out of the recurrence, and
//! padding is never read: padded inputs may hold anything (NaN included), padded upstream
//! gradients are ignored, padded outputs are zero.
//!
//! **Performance.** Matrix products go through `matrixmultiply`, except the LSTM's per-step
//! recurrent product (and its input gradient), which uses a register-blocked kernel with the
//! weight packed once per pass ([`recurrent`]). Elementwise kernels are compiled for AVX-512,
//! AVX2+FMA and baseline x86-64 and picked at run time. Every buffer lives in the network's
//! workspace and only grows: after the first call, forward and backward allocate nothing
//! (matrixmultiply still allocates its packing buffers inside the big products).
//!
//! **Pieces.**
//! * [`float`]: the [`Float`] element type (`f32` to train, `f64` for gradient checks; one
//!   generic code path), [`gemm`] over `matrixmultiply`, fast vectorisable `f32` sigmoid/tanh.
//! * [`params`]: a network's parameters and gradients as two flat buffers ([`ParamStore`]) of
//!   named, shaped tensors ([`ParamLayout`], PyTorch names), soft update, global-norm clipping,
//!   PyTorch-style uniform initialisation from a caller's `rand::Rng`.
//! * [`dense`]: [`Dense`] layer `y = x·Wᵀ + b` over all rows in one gemm, forward and backward,
//!   ReLU helpers.
//! * [`recurrent`]: `C (+)= A·B` with `B` packed once ([`recurrent::PackedB`]), for products
//!   repeated with the same right-hand side.
//! * [`pack`]: [`PackPlan`], the valid steps of a padded batch packed by step (PyTorch's
//!   `PackedSequence`): layers work on `Σ lengths` rows, padding never reaches a gradient.
//! * [`lstm`]: [`Lstm`], PyTorch's LSTM (gates i, f, g, o; h₋₁ = c₋₁ = 0) on packed rows: the
//!   input projection of all rows is one gemm, each step one recurrent gemm over the sequences
//!   still running; explicit backpropagation through time over the whole sequence.
//! * [`gaussian`]: [`FixedGaussian`], `log π(a|μ) = −|a−μ|²/(2σ²) − (d/2)·log(2πσ²)`, its
//!   gradient `(a−μ)/σ²` w.r.t. μ, and sampling.
//! * [`adam`]: [`Adam`] (PyTorch defaults, bias correction) with optional global-norm clipping;
//!   its state (step, m, v) round-trips through safetensors bit for bit.
//! * [`io`]: parameters in the safetensors format, strict loading with errors ([`NnError`])
//!   that name the tensor.
//! * [`nets`]: READER's [`Policy`] (obs → FC → LSTM → FC → μ) and [`Srdn`] (obs → FC → LSTM →
//!   V and the advantage MLP over `[h, a]` for K = 1 + n actions per step, Q̃ = V + A(a₀) −
//!   mean A(u)), with [`Widths`] (64 by default), soft update and clone for the target network;
//!   [`PolicyReplica`] and [`SrdnReplica`] (a share of a batch on another thread), and
//!   [`Policy::step`] with a [`PolicyState`] (acting one step at a time in n environments).
//! * [`split`]: [`split::BatchSplit`], a batch cut into sub-batches for threads, and the
//!   pattern of a learning step on several threads.
//! * [`bench`](mod@bench): a timing of the network part of one READER learning step at the reference sizes
//!   ([`bench::run`]; `cargo run --release -p readerlab-nn --example nn_bench`).
//!
//! **Gradients accumulate** into [`ParamStore::grads`] (like PyTorch); call
//! [`ParamStore::zero_grad`] before each backward pass (or after each optimiser step).
//!
//! **Threads.** A network's forward/backward borrow it mutably and touch nothing else, and the
//! networks are `Send + Sync`. To use two (or more) threads on one learning step, split the
//! *batch*: each thread runs its sub-batch with a replica of each network ([`Policy::replica`],
//! [`Srdn::replica`]: a workspace and a gradient buffer, the parameters borrowed from the shared
//! network at each call), then [`Policy::add_grads_from`] / [`Srdn::add_grads_from`] sum the
//! replicas' gradients in part order, so results never depend on timing. [`split`] has the
//! pattern with `std::thread::scope`; the [`bench`](mod@bench) measures it. Everything inside
//! a pass is single-threaded and deterministic for a given CPU (matrixmultiply picks its kernel
//! by CPU features).
//!
//! **Acting.** [`Policy::step`] advances `n` environments by one step, the LSTM's h and c per
//! environment kept in a [`PolicyState`] (`reset(i)` when environment `i` starts an episode);
//! it reads the policy's parameters at every call and allocates nothing. Stepping through an
//! episode gives the μ of [`Policy::forward`] over the whole episode.
//!
//! ```
//! use rand::SeedableRng;
//! use readerlab_nn::{Adam, AdamConfig, FixedGaussian, NetConfig, Network, Policy, Srdn};
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let cfg = NetConfig::new(1, 1);
//! let mut pi = Policy::<f32>::new(cfg, &mut rng);
//! let (t, b) = (5, 2);
//! let lengths = [5, 3];
//! let obs = vec![0.1f32; t * b];
//! let mu = pi.forward(&obs, t, b, &lengths).to_vec();
//! // d(−Σ log π(a|μ))/dμ for some actions a = 0.5
//! let gauss = FixedGaussian::new(0.1, 1);
//! let acts = vec![0.5f32; t * b];
//! let mut dmu = vec![0.0f32; t * b];
//! gauss.backward_rows(&acts, &mu, &vec![-1.0; t * b], &mut dmu);
//! pi.params_mut().zero_grad();
//! pi.backward(&dmu);
//! let mut opt = Adam::for_store(AdamConfig::new(1e-4), pi.params());
//! opt.step(pi.params_mut());
//!
//! // Acting in 2 environments, one step at a time.
//! let mut state = pi.new_state(2);
//! let mut mu_now = [0.0f32; 2];
//! pi.step(&mut state, &[0.1, 0.1], &mut mu_now);
//! state.reset(1); // environment 1 starts a new episode
//!
//! let mut q = Srdn::<f32>::new(cfg, &mut rng);
//! let k = 3; // the taken action and 2 samples per step
//! let all_acts = vec![0.2f32; t * b * k];
//! let out = q.forward(&obs, &all_acts, t, b, k, &lengths);
//! assert_eq!(out.q.len(), t * b);
//! q.backward(&vec![1.0; t * b], &vec![1.0; t * b]);
//! let mut target = q.clone();
//! target.soft_update_from(&q, 0.99).unwrap();
//! ```

#![warn(missing_docs)]

pub mod adam;
pub mod bench;
pub mod dense;
pub mod error;
pub mod float;
pub mod gaussian;
pub mod io;
pub mod lstm;
pub mod nets;
pub mod pack;
pub mod params;
pub mod qnet;
pub mod recurrent;
pub mod split;

pub use adam::{Adam, AdamConfig, AdamStep};
pub use dense::{Dense, relu_backward_inplace, relu_inplace};
pub use error::NnError;
pub use float::{Float, gemm};
pub use gaussian::FixedGaussian;
pub use lstm::{Lstm, LstmCarry, LstmState};
pub use nets::{NetConfig, Network, Policy, PolicyReplica, PolicyState, Srdn, SrdnOutput, SrdnReplica, Widths};
pub use pack::PackPlan;
pub use params::{ParamLayout, ParamStore, TensorSpec, clip_grad_norm, soft_update};
pub use qnet::QNet;
