//! The arm model read from a URDF: the six arm joints, the collision shapes of every link and
//! the two hand-tip points, as plain `f64` data. Both the rapier world ([`crate::world`]) and
//! the rapier-free kinematics ([`crate::kinematics`]) are built from this one description.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs;

use crate::SimError;

/// The arm joints, in the task's order: left arm then right arm, each pitch, roll, elbow.
pub const JOINT_NAMES: [&str; 6] = ["l_sho_pitch", "l_sho_roll", "l_el", "r_sho_pitch", "r_sho_roll", "r_el"];

/// The fixed joints that place the hand tips (left, right) in the elbow links.
pub const TIP_JOINT_NAMES: [&str; 2] = ["l_hand_tip_joint", "r_hand_tip_joint"];

/// The bundled model, `assets/op2/op2_arms.urdf`, so that the binary works from any directory.
pub const BUNDLED_URDF: &str = include_str!("../../../assets/op2/op2_arms.urdf");

/// One revolute arm joint as the URDF states it.
#[derive(Clone, Debug, PartialEq)]
pub struct JointModel {
    pub name: String,
    pub parent: String,
    pub child: String,
    /// The child's frame in the parent's at angle 0.
    pub origin: Isometry3<f64>,
    /// Unit rotation axis in the child frame.
    pub axis: Vector3<f64>,
    pub lower: f64,
    pub upper: f64,
    /// Servo torque limit (N·m), `<limit effort>`.
    pub effort: f64,
    /// Servo speed limit (rad/s), `<limit velocity>`.
    pub velocity: f64,
    /// Viscous damping (N·m·s/rad) and dry friction (N·m), `<dynamics>` (0 when absent).
    pub damping: f64,
    pub friction: f64,
}

/// A primitive collision shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShapeKind {
    Box {
        half_extents: [f64; 3],
    },
    /// Along the shape frame's z axis, centred on its origin.
    Capsule {
        half_height: f64,
        radius: f64,
    },
    Ball {
        radius: f64,
    },
}

/// One collision shape of a link, placed in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeModel {
    pub name: String,
    pub kind: ShapeKind,
    pub pose: Isometry3<f64>,
}

/// The torso and the two arms.
#[derive(Clone, Debug)]
pub struct ArmModel {
    /// The root link (the torso, `body_link`), fixed in the world.
    pub root: String,
    /// In [`JOINT_NAMES`] order.
    pub joints: [JointModel; 6],
    /// Hand-tip points (left, right) in the frames of `joints[2].child` and `joints[5].child`.
    pub tips: [Vector3<f64>; 2],
    /// Collision shapes of the root (index 0) and of each joint's child link (index 1 + joint).
    pub shapes: [Vec<ShapeModel>; 7],
    /// The parsed URDF, for the rapier loader.
    pub(crate) robot: urdf_rs::Robot,
}

impl ArmModel {
    /// The bundled OP2 model.
    pub fn bundled() -> ArmModel {
        ArmModel::from_urdf_str(BUNDLED_URDF, "bundled assets/op2/op2_arms.urdf").expect("the bundled URDF is valid (checked by the test suite)")
    }

    /// Read a URDF file.
    pub fn from_urdf_file(path: &std::path::Path) -> Result<ArmModel, SimError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Urdf { origin: origin.clone(), message: format!("cannot read it: {e}") })?;
        ArmModel::from_urdf_str(&text, &origin)
    }

    /// Parse URDF text; `origin` names it in errors.
    pub fn from_urdf_str(text: &str, origin: &str) -> Result<ArmModel, SimError> {
        let fail = |message: String| SimError::Urdf { origin: origin.to_string(), message };
        let robot = urdf_rs::read_from_string(text).map_err(|e| fail(format!("not a valid URDF: {}", readerlab_io::one_line(&e.to_string()))))?;

        let find_joint = |name: &str| {
            robot
                .joints
                .iter()
                .find(|j| j.name == name)
                .ok_or_else(|| fail(format!("joint `{name}` not found (expected the joints {})", JOINT_NAMES.join(", "))))
        };
        let mut joints = Vec::with_capacity(6);
        for (i, name) in JOINT_NAMES.iter().enumerate() {
            let j = find_joint(name)?;
            if !matches!(j.joint_type, urdf_rs::JointType::Revolute) {
                return Err(fail(format!("joint `{name}` must be revolute, found {:?}", j.joint_type)));
            }
            // Each arm is a chain root → pitch → roll → elbow.
            if i % 3 != 0 {
                let previous: &JointModel = &joints[i - 1];
                if j.parent.link != previous.child {
                    return Err(fail(format!(
                        "joint `{name}` must have parent link `{}` (the child of `{}`), found `{}`",
                        previous.child, previous.name, j.parent.link
                    )));
                }
            }
            let axis = Vector3::from(j.axis.xyz.0);
            if axis.norm() <= 1e-9 || !axis.iter().all(|v| v.is_finite()) {
                return Err(fail(format!("joint `{name}` has no valid axis ({:?})", j.axis.xyz.0)));
            }
            let (lower, upper) = (j.limit.lower, j.limit.upper);
            if !(lower.is_finite() && upper.is_finite() && lower < upper) {
                return Err(fail(format!("joint `{name}`: expected <limit lower < upper>, found lower {lower}, upper {upper}")));
            }
            if !(j.limit.effort.is_finite() && j.limit.effort > 0.0) {
                return Err(fail(format!("joint `{name}`: expected <limit effort> > 0 (the servo torque limit, N·m), found {}", j.limit.effort)));
            }
            if !(j.limit.velocity.is_finite() && j.limit.velocity > 0.0) {
                return Err(fail(format!("joint `{name}`: expected <limit velocity> > 0 (the servo speed limit, rad/s), found {}", j.limit.velocity)));
            }
            let (damping, friction) = j.dynamics.as_ref().map(|d| (d.damping, d.friction)).unwrap_or((0.0, 0.0));
            if !(damping >= 0.0 && friction >= 0.0) {
                return Err(fail(format!("joint `{name}`: expected <dynamics damping, friction> >= 0, found {damping}, {friction}")));
            }
            joints.push(JointModel {
                name: name.to_string(),
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin: pose(&j.origin),
                axis: axis.normalize(),
                lower,
                upper,
                effort: j.limit.effort,
                velocity: j.limit.velocity,
                damping,
                friction,
            });
        }
        let root = joints[0].parent.clone();
        if joints[3].parent != root {
            return Err(fail(format!(
                "joints `l_sho_pitch` and `r_sho_pitch` must share the torso link as parent, found `{}` and `{}`",
                root, joints[3].parent
            )));
        }
        if robot.joints.iter().any(|j| j.child.link == root) {
            return Err(fail(format!("the torso link `{root}` must be the URDF's root (no joint may have it as child)")));
        }

        let mut tips = [Vector3::zeros(); 2];
        for (side, name) in TIP_JOINT_NAMES.iter().enumerate() {
            let j = find_joint(name)?;
            let elbow = &joints[3 * side + 2];
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) || j.parent.link != elbow.child {
                return Err(fail(format!("joint `{name}` must be a fixed joint on link `{}` (it places the hand tip)", elbow.child)));
            }
            let rest = pose(&j.origin);
            tips[side] = rest.translation.vector;
        }

        let mut shapes: [Vec<ShapeModel>; 7] = Default::default();
        let link_names: Vec<&str> = std::iter::once(root.as_str()).chain(joints.iter().map(|j| j.child.as_str())).collect();
        for (slot, link_name) in shapes.iter_mut().zip(&link_names) {
            let link = robot.links.iter().find(|l| l.name == *link_name).ok_or_else(|| fail(format!("link `{link_name}` not found")))?;
            for (k, c) in link.collision.iter().enumerate() {
                let name = c.name.clone().unwrap_or_else(|| format!("{link_name}_collision_{k}"));
                let kind = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => ShapeKind::Box { half_extents: [size.0[0] / 2.0, size.0[1] / 2.0, size.0[2] / 2.0] },
                    // The project's convention (assets/op2/README.md): a cylinder whose name ends
                    // in `_capsule` is a capsule of that radius and full tip-to-tip length.
                    urdf_rs::Geometry::Cylinder { radius, length } if name.ends_with("_capsule") => {
                        if *length < 2.0 * radius {
                            return Err(fail(format!(
                                "collision `{name}` on link `{link_name}`: a capsule's length ({length}) must be at least twice its radius ({radius})"
                            )));
                        }
                        ShapeKind::Capsule { half_height: length / 2.0 - radius, radius: *radius }
                    }
                    urdf_rs::Geometry::Capsule { radius, length } => ShapeKind::Capsule { half_height: length / 2.0, radius: *radius },
                    urdf_rs::Geometry::Sphere { radius } => ShapeKind::Ball { radius: *radius },
                    other => {
                        return Err(fail(format!("collision `{name}` on link `{link_name}`: only boxes, spheres and capsules are supported, found {other:?}")));
                    }
                };
                let positive = match kind {
                    ShapeKind::Box { half_extents } => half_extents.iter().all(|v| *v > 0.0),
                    ShapeKind::Capsule { half_height, radius } => half_height >= 0.0 && radius > 0.0,
                    ShapeKind::Ball { radius } => radius > 0.0,
                };
                if !positive {
                    return Err(fail(format!("collision `{name}` on link `{link_name}` has a size that is not positive")));
                }
                slot.push(ShapeModel { name, kind, pose: pose(&c.origin) });
            }
        }
        for (side, arm) in ["left", "right"].iter().enumerate() {
            let forearm = &shapes[1 + 3 * side + 2];
            if !forearm.iter().any(|s| matches!(s.kind, ShapeKind::Capsule { .. } | ShapeKind::Ball { .. } | ShapeKind::Box { .. })) {
                return Err(fail(format!(
                    "the {arm} lower-arm link `{}` has no collision shape: it is the hand collider that touches the balls",
                    joints[3 * side + 2].child
                )));
            }
        }
        let joints: [JointModel; 6] = joints.try_into().unwrap_or_else(|_| unreachable!("six joints were pushed"));
        Ok(ArmModel { root, joints, tips, shapes, robot })
    }

    /// Lower and upper joint limits, in [`JOINT_NAMES`] order.
    pub fn limits(&self) -> [[f64; 2]; 6] {
        std::array::from_fn(|i| [self.joints[i].lower, self.joints[i].upper])
    }
}

/// A URDF origin: `xyz` then fixed-axis roll-pitch-yaw (`R = Rz(yaw)·Ry(pitch)·Rx(roll)`).
fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, pitch, yaw))
}
