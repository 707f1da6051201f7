//! Adam (Kingma & Ba), as `torch.optim.Adam` with its defaults (β₁ = 0.9, β₂ = 0.999,
//! ε = 1e-8, no weight decay, no amsgrad), with optional global-norm gradient clipping first:
//!
//! ```text
//! t ← t + 1
//! g ← g · min(1, max_norm/(‖g‖ + 1e-6))                  (only with clipping, ‖·‖ over all)
//! m ← β₁·m + (1−β₁)·g        v ← β₂·v + (1−β₂)·g²
//! θ ← θ − (lr/(1−β₁ᵗ)) · m / (√v/√(1−β₂ᵗ) + ε)
//! ```
//!
//! The scalars are computed in `f64`, the elementwise update in the element type. The state
//! (step count t, m, v) saves to and loads from safetensors (`exp_avg.<tensor>`,
//! `exp_avg_sq.<tensor>`, metadata `step`) byte for byte, so a resumed run is bit-identical to
//! an uninterrupted one.

use crate::error::NnError;
use crate::float::{Float, simd_kernel};
use crate::io::{Group, decode, encode, read_file, write_atomic};
use crate::params::{ParamLayout, ParamStore, clip_grad_norm, l2_norm};
use std::collections::HashMap;
use std::path::Path;

/// Hyperparameters of [`Adam`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// Decay of the first moment.
    pub beta1: f64,
    /// Decay of the second moment.
    pub beta2: f64,
    /// Added to the denominator.
    pub eps: f64,
    /// Global-norm clipping threshold, none by default.
    pub clip_norm: Option<f64>,
}

impl AdamConfig {
    /// PyTorch defaults with learning rate `lr`, no clipping.
    pub fn new(lr: f64) -> Self {
        Self { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, clip_norm: None }
    }
    /// The same with global-norm clipping at `max_norm`.
    pub fn with_clip_norm(self, max_norm: f64) -> Self {
        Self { clip_norm: Some(max_norm), ..self }
    }
}

impl Default for AdamConfig {
    /// PyTorch's defaults: lr 1e-3.
    fn default() -> Self {
        Self::new(1e-3)
    }
}

/// What one [`Adam::step`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamStep {
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Whether clipping scaled the gradient.
    pub clipped: bool,
}

/// Adam optimiser state for one parameter buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam<F> {
    /// Hyperparameters (may be changed between steps).
    pub config: AdamConfig,
    step: u64,
    m: Vec<F>,
    v: Vec<F>,
}

impl<F: Float> Adam<F> {
    /// Fresh state (t = 0, m = v = 0) for `n` parameters.
    pub fn new(config: AdamConfig, n: usize) -> Self {
        Self { config, step: 0, m: vec![F::ZERO; n], v: vec![F::ZERO; n] }
    }

    /// Fresh state sized for `store`.
    pub fn for_store(config: AdamConfig, store: &ParamStore<F>) -> Self {
        Self::new(config, store.len())
    }

    /// State restored from its parts (see [`Adam::steps`], [`Adam::exp_avg`],
    /// [`Adam::exp_avg_sq`]), for callers that serialise it another way.
    ///
    /// # Panics
    /// If `m` and `v` differ in length.
    pub fn from_state(config: AdamConfig, step: u64, m: Vec<F>, v: Vec<F>) -> Self {
        assert_eq!(m.len(), v.len(), "adam: moments of different lengths");
        Self { config, step, m, v }
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }
    /// First moments m, flat.
    pub fn exp_avg(&self) -> &[F] {
        &self.m
    }
    /// Second moments v, flat.
    pub fn exp_avg_sq(&self) -> &[F] {
        &self.v
    }

    /// One step on a store: clip (if configured) its gradients in place, then update its values.
    pub fn step(&mut self, store: &mut ParamStore<F>) -> AdamStep {
        let (values, grads) = store.split_mut();
        self.step_slices(values, grads)
    }

    /// One step on raw slices (`params` and `grads` of the length given at construction).
    ///
    /// # Panics
    /// If the lengths do not match the state.
    pub fn step_slices(&mut self, params: &mut [F], grads: &mut [F]) -> AdamStep {
        assert_eq!(params.len(), self.m.len(), "adam: {} parameters for a state of {}", params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len(), "adam: {} gradients for a state of {}", grads.len(), self.m.len());
        let (grad_norm, clipped) = match self.config.clip_norm {
            Some(max) => {
                let n = clip_grad_norm(grads, max);
                (n, max / (n + 1e-6) < 1.0)
            }
            None => (l2_norm(grads), false),
        };
        self.step += 1;
        let c = &self.config;
        let t = self.step as i32;
        let bc1 = 1.0 - c.beta1.powi(t);
        let bc2_sqrt = (1.0 - c.beta2.powi(t)).sqrt();
        let step_size = F::from_f64(c.lr / bc1);
        let inv_bc2_sqrt = F::from_f64(1.0 / bc2_sqrt);
        let (b1, b2) = (F::from_f64(c.beta1), F::from_f64(c.beta2));
        let (ob1, ob2) = (F::from_f64(1.0 - c.beta1), F::from_f64(1.0 - c.beta2));
        let eps = F::from_f64(c.eps);
        adam_update(params, grads, &mut self.m, &mut self.v, [b1, ob1, b2, ob2, step_size, inv_bc2_sqrt, eps]);
        AdamStep { grad_norm, clipped }
    }

    /// The state as safetensors bytes, tensors named after `layout` (that of the parameters).
    pub fn to_safetensors(&self, layout: &ParamLayout) -> Result<Vec<u8>, NnError> {
        let c = &self.config;
        let meta = HashMap::from([
            ("step".to_string(), self.step.to_string()),
            ("lr".to_string(), c.lr.to_string()),
            ("beta1".to_string(), c.beta1.to_string()),
            ("beta2".to_string(), c.beta2.to_string()),
            ("eps".to_string(), c.eps.to_string()),
        ]);
        encode(&[Group { prefix: "exp_avg.", layout, values: &self.m }, Group { prefix: "exp_avg_sq.", layout, values: &self.v }], meta)
    }

    /// Restores the state (step count, m, v) from [`Adam::to_safetensors`] bytes; the
    /// configuration is kept. Nothing changes on error.
    pub fn load_safetensors(&mut self, layout: &ParamLayout, bytes: &[u8]) -> Result<(), NnError> {
        if layout.len() != self.m.len() {
            return Err(NnError::LayoutMismatch(format!("optimiser state of {} parameters, layout of {}", self.m.len(), layout.len())));
        }
        let mut m = vec![F::ZERO; layout.len()];
        let mut v = vec![F::ZERO; layout.len()];
        let meta = decode(bytes, &[("exp_avg.", layout), ("exp_avg_sq.", layout)], &mut [&mut m, &mut v])?;
        let step = meta
            .get("step")
            .ok_or_else(|| NnError::Metadata { key: "step".into(), reason: "missing".into() })?
            .parse::<u64>()
            .map_err(|e| NnError::Metadata { key: "step".into(), reason: e.to_string() })?;
        self.step = step;
        self.m = m;
        self.v = v;
        Ok(())
    }

    /// [`Adam::to_safetensors`] into a file, atomically.
    pub fn save_file(&self, layout: &ParamLayout, path: impl AsRef<Path>) -> Result<(), NnError> {
        write_atomic(path.as_ref(), &self.to_safetensors(layout)?)
    }

    /// [`Adam::load_safetensors`] from a file.
    pub fn load_file(&mut self, layout: &ParamLayout, path: impl AsRef<Path>) -> Result<(), NnError> {
        self.load_safetensors(layout, &read_file(path.as_ref())?)
    }
}

simd_kernel! {
    /// The elementwise Adam update; `c` = [β₁, 1−β₁, β₂, 1−β₂, step size, 1/√(1−β₂ᵗ), ε].
    fn adam_update<F: Float>(params: &mut [F], grads: &[F], m: &mut [F], v: &mut [F], c: [F; 7]) {
        let [b1, ob1, b2, ob2, step_size, inv_bc2_sqrt, eps] = c;
        for (((p, &g), m), v) in params.iter_mut().zip(grads.iter()).zip(m.iter_mut()).zip(v.iter_mut()) {
            *m = b1 * *m + ob1 * g;
            *v = b2 * *v + ob2 * g * g;
            *p -= step_size * *m / (v.sqrt() * inv_bc2_sqrt + eps);
        }
    }
}
