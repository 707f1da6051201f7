//! Parameters as one flat buffer per network: a [`ParamLayout`] names the tensors (PyTorch
//! names and shapes, e.g. `lstm.weight_ih_l0` `[4H, I]`) and places each at an offset; a
//! [`ParamStore`] holds the values and the gradients in two contiguous `Vec`s of that layout.
//! Adam, clipping and the soft target update work on the whole flat slice; serialisation and
//! the layers see one sub-slice per tensor.

use crate::error::NnError;
use crate::float::Float;
use std::ops::Range;

/// One named tensor of a layout: row-major, `len = shape.iter().product()`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorSpec {
    /// PyTorch-style name, e.g. `fc1.weight`.
    pub name: String,
    /// Shape, PyTorch convention (`[out, in]` for a linear layer's weight).
    pub shape: Vec<usize>,
    /// Offset of the first element in the flat buffer.
    pub offset: usize,
}

impl TensorSpec {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    /// Whether the tensor has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The tensor's range in the flat buffer.
    pub fn range(&self) -> Range<usize> {
        self.offset..self.offset + self.len()
    }
}

/// The tensors of a network, in registration order, packed back to back.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ParamLayout {
    tensors: Vec<TensorSpec>,
    len: usize,
}

impl ParamLayout {
    /// An empty layout.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a tensor and returns its range in the flat buffer.
    ///
    /// # Panics
    /// If the name is already taken.
    pub fn push(&mut self, name: impl Into<String>, shape: &[usize]) -> Range<usize> {
        let name = name.into();
        assert!(self.get(&name).is_none(), "tensor {name} registered twice");
        let spec = TensorSpec { name, shape: shape.to_vec(), offset: self.len };
        let r = spec.range();
        self.len = r.end;
        self.tensors.push(spec);
        r
    }

    /// The tensors in registration order.
    pub fn tensors(&self) -> &[TensorSpec] {
        &self.tensors
    }

    /// The tensor called `name`.
    pub fn get(&self, name: &str) -> Option<&TensorSpec> {
        self.tensors.iter().find(|t| t.name == name)
    }

    /// Total number of scalars.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the layout has no scalars.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Values and gradients of one network, flat and contiguous, laid out by a [`ParamLayout`].
///
/// Gradients *accumulate* (like PyTorch's `.grad`): backward passes add into them, and
/// [`ParamStore::zero_grad`] clears them.
#[derive(Clone, Debug)]
pub struct ParamStore<F> {
    layout: ParamLayout,
    values: Vec<F>,
    grads: Vec<F>,
}

impl<F: Float> ParamStore<F> {
    /// Zero values and gradients for `layout`.
    pub fn zeros(layout: ParamLayout) -> Self {
        let n = layout.len();
        Self { layout, values: vec![F::ZERO; n], grads: vec![F::ZERO; n] }
    }

    /// The layout.
    pub fn layout(&self) -> &ParamLayout {
        &self.layout
    }
    /// Number of scalars.
    pub fn len(&self) -> usize {
        self.values.len()
    }
    /// Whether there are no parameters.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
    /// All values, flat.
    pub fn values(&self) -> &[F] {
        &self.values
    }
    /// All values, flat, writable.
    pub fn values_mut(&mut self) -> &mut [F] {
        &mut self.values
    }
    /// All gradients, flat.
    pub fn grads(&self) -> &[F] {
        &self.grads
    }
    /// All gradients, flat, writable.
    pub fn grads_mut(&mut self) -> &mut [F] {
        &mut self.grads
    }
    /// Values and gradients at once (what an optimiser step needs).
    pub fn split_mut(&mut self) -> (&mut [F], &mut [F]) {
        (&mut self.values, &mut self.grads)
    }
    pub(crate) fn layout_and_values_mut(&mut self) -> (&ParamLayout, &mut [F]) {
        (&self.layout, &mut self.values)
    }
    /// Values of the tensor called `name`.
    pub fn tensor(&self, name: &str) -> Option<&[F]> {
        self.layout.get(name).map(|t| &self.values[t.range()])
    }
    /// Values of the tensor called `name`, writable.
    pub fn tensor_mut(&mut self, name: &str) -> Option<&mut [F]> {
        let r = self.layout.get(name)?.range();
        Some(&mut self.values[r])
    }
    /// Gradient of the tensor called `name`.
    pub fn tensor_grad(&self, name: &str) -> Option<&[F]> {
        self.layout.get(name).map(|t| &self.grads[t.range()])
    }
    /// Adds `g` (flat, in this store's layout) into the gradients: how the gradients of
    /// replicas that each ran a share of a batch join the network's (see [`crate::split`]).
    ///
    /// # Panics
    /// If `g` does not have [`ParamStore::len`] values.
    pub fn add_grads(&mut self, g: &[F]) {
        assert_eq!(g.len(), self.grads.len(), "add_grads: {} values for a store of {}", g.len(), self.grads.len());
        for (a, &b) in self.grads.iter_mut().zip(g) {
            *a += b;
        }
    }
    /// Sets every gradient to zero.
    pub fn zero_grad(&mut self) {
        self.grads.fill(F::ZERO);
    }
    /// Euclidean norm of the whole gradient (accumulated in `f64`).
    pub fn grad_norm(&self) -> f64 {
        l2_norm(&self.grads)
    }

    /// Soft target update `self ← β·self + (1−β)·online`, for every parameter.
    ///
    /// # Errors
    /// [`NnError::LayoutMismatch`] if the two stores do not have the same layout.
    pub fn soft_update_from(&mut self, online: &ParamStore<F>, beta: F) -> Result<(), NnError> {
        if self.layout != online.layout {
            return Err(NnError::LayoutMismatch("soft update between networks of different shapes".into()));
        }
        soft_update(&mut self.values, &online.values, beta);
        Ok(())
    }

    /// Copies the values of `other` (same layout) into `self`; gradients are left alone.
    ///
    /// # Errors
    /// [`NnError::LayoutMismatch`] if the layouts differ.
    pub fn copy_values_from(&mut self, other: &ParamStore<F>) -> Result<(), NnError> {
        if self.layout != other.layout {
            return Err(NnError::LayoutMismatch("copy between networks of different shapes".into()));
        }
        self.values.copy_from_slice(&other.values);
        Ok(())
    }
}

/// `target ← β·target + (1−β)·online`, elementwise.
///
/// # Panics
/// If the lengths differ.
pub fn soft_update<F: Float>(target: &mut [F], online: &[F], beta: F) {
    assert_eq!(target.len(), online.len(), "soft_update: lengths differ");
    let one_minus = F::ONE - beta;
    for (t, &o) in target.iter_mut().zip(online) {
        *t = beta * *t + one_minus * o;
    }
}

/// Euclidean norm of a slice, accumulated in `f64`.
pub fn l2_norm<F: Float>(x: &[F]) -> f64 {
    x.iter().map(|&g| g.to_f64() * g.to_f64()).sum::<f64>().sqrt()
}

/// Global-norm gradient clipping, as `torch.nn.utils.clip_grad_norm_`: if the norm of `grads`
/// exceeds `max_norm`, scales it by `max_norm / (norm + 1e-6)`. Returns the norm before
/// clipping.
pub fn clip_grad_norm<F: Float>(grads: &mut [F], max_norm: f64) -> f64 {
    let norm = l2_norm(grads);
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        let c = F::from_f64(coef);
        grads.iter_mut().for_each(|g| *g *= c);
    }
    norm
}

/// Fills `x` with draws from U(−bound, bound), drawn in `f64` and rounded, so that `f32` and
/// `f64` networks built from the same seed hold the same numbers.
pub fn init_uniform<F: Float, R: rand::Rng + ?Sized>(x: &mut [F], bound: f64, rng: &mut R) {
    use rand::RngExt;
    for v in x {
        *v = F::from_f64(rng.random_range(-bound..bound));
    }
}
