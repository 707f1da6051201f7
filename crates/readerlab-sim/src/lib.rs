//! The rapier3d world of the ROBOTIS OP2 arms for SequentialTouch.
//!
//! - [`model`]: the URDF read into plain data (joints, limits, servo limits, collision shapes,
//!   hand tips), with errors that name the file and the element;
//! - [`kinematics`]: forward and inverse kinematics in nalgebra, independent of rapier;
//! - [`world`]: the rapier multibody with servos, substeps, sensor balls and touch detection.
//!
//! All frames are the torso frame (`body_link`): origin centred between the shoulder-pitch axes
//! at their height, x forward, y left, z up. No global state: every world owns its rapier sets.

pub mod kinematics;
pub mod model;
pub mod world;

pub use kinematics::{IkSolution, Kinematics, Side};
pub use model::{ArmModel, JOINT_NAMES, JointModel, ShapeKind, ShapeModel};
pub use world::{ArmWorld, SimConfig};

/// What went wrong building a model or a world.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The URDF could not be read or does not describe the OP2 arms.
    #[error("URDF {origin}: {message}")]
    Urdf { origin: String, message: String },
    /// A simulation constant is out of range.
    #[error("{0}")]
    Config(String),
}
