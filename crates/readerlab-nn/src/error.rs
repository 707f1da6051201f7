//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong loading or saving parameters and optimiser state.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// The file lacks a tensor the network has.
    #[error("tensor `{name}` is missing from the file")]
    MissingTensor {
        /// Tensor name, e.g. `lstm.weight_hh_l0`.
        name: String,
    },
    /// The file has a tensor the network does not.
    #[error("tensor `{name}` in the file is not a parameter of this network")]
    UnexpectedTensor {
        /// Tensor name.
        name: String,
    },
    /// A tensor has the wrong shape (e.g. a network built for another observation size).
    #[error("tensor `{name}` has shape {found:?} in the file, the network expects {expected:?}")]
    ShapeMismatch {
        /// Tensor name.
        name: String,
        /// The network's shape.
        expected: Vec<usize>,
        /// The file's shape.
        found: Vec<usize>,
    },
    /// A tensor has the wrong element type.
    #[error("tensor `{name}` is {found} in the file, the network expects {expected}")]
    DtypeMismatch {
        /// Tensor name.
        name: String,
        /// The network's dtype.
        expected: String,
        /// The file's dtype.
        found: String,
    },
    /// A metadata entry is missing or malformed.
    #[error("metadata `{key}`: {reason}")]
    Metadata {
        /// Metadata key.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Two parameter sets that must have the same layout do not.
    #[error("parameter layouts differ: {0}")]
    LayoutMismatch(String),
    /// The bytes are not a valid safetensors file.
    #[error("invalid safetensors data: {0}")]
    SafeTensors(#[from] safetensors::SafeTensorError),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}
