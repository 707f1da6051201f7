//! Forward and inverse kinematics of both arms in `f64` nalgebra, straight from the URDF joint
//! table and without rapier, so that the physics and the kinematics can check each other.
//!
//! A joint at angle `q` places its child link at `origin · Rot(axis, q)` in its parent's frame
//! (URDF semantics); the hand tip is a fixed point in the elbow link.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::model::ArmModel;

/// Left or right arm; its joints are `3 * side .. 3 * side + 3` in the task's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left = 0,
    Right = 1,
}

impl Side {
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// The result of an inverse-kinematics solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution {
    /// Pitch, roll, elbow of that arm, within the joint limits.
    pub angles: [f64; 3],
    /// Distance (m) from the hand tip at `angles` to the target.
    pub error: f64,
}

/// Forward and inverse kinematics of the two arms.
#[derive(Clone, Debug)]
pub struct Kinematics {
    origins: [Isometry3<f64>; 6],
    axes: [Unit<Vector3<f64>>; 6],
    limits: [[f64; 2]; 6],
    tips: [Vector3<f64>; 2],
}

impl Kinematics {
    pub fn new(model: &ArmModel) -> Kinematics {
        Kinematics {
            origins: std::array::from_fn(|i| model.joints[i].origin),
            axes: std::array::from_fn(|i| Unit::new_normalize(model.joints[i].axis)),
            limits: model.limits(),
            tips: model.tips,
        }
    }

    /// Joint limits in the task's joint order.
    pub fn limits(&self) -> &[[f64; 2]; 6] {
        &self.limits
    }

    /// The hand-tip point in the elbow link's frame.
    pub fn tip_point(&self, side: Side) -> Vector3<f64> {
        self.tips[side.index()]
    }

    /// Poses, in the torso frame, of the pitch, roll and elbow links of one arm.
    pub fn arm_link_poses(&self, side: Side, q: &[f64; 3]) -> [Isometry3<f64>; 3] {
        let base = 3 * side.index();
        let mut pose = Isometry3::identity();
        std::array::from_fn(|k| {
            let rotation = UnitQuaternion::from_axis_angle(&self.axes[base + k], q[k]);
            pose = pose * self.origins[base + k] * Isometry3::from_parts(Translation3::identity(), rotation);
            pose
        })
    }

    /// Poses of all six arm links in the torso frame, in joint order (the child of each joint).
    pub fn link_poses(&self, q: &[f64; 6]) -> [Isometry3<f64>; 6] {
        let left = self.arm_link_poses(Side::Left, &[q[0], q[1], q[2]]);
        let right = self.arm_link_poses(Side::Right, &[q[3], q[4], q[5]]);
        [left[0], left[1], left[2], right[0], right[1], right[2]]
    }

    /// One hand tip in the torso frame.
    pub fn hand_tip(&self, side: Side, q: &[f64; 3]) -> Vector3<f64> {
        let elbow = self.arm_link_poses(side, q)[2];
        (elbow * Point3::from(self.tips[side.index()])).coords
    }

    /// Both hand tips (left, right) in the torso frame.
    pub fn hand_tips(&self, q: &[f64; 6]) -> [Vector3<f64>; 2] {
        [self.hand_tip(Side::Left, &[q[0], q[1], q[2]]), self.hand_tip(Side::Right, &[q[3], q[4], q[5]])]
    }

    /// The 3×3 Jacobian of one hand tip with respect to that arm's three angles.
    pub fn tip_jacobian(&self, side: Side, q: &[f64; 3]) -> Matrix3<f64> {
        let poses = self.arm_link_poses(side, q);
        let tip = (poses[2] * Point3::from(self.tips[side.index()])).coords;
        let base = 3 * side.index();
        let mut j = Matrix3::zeros();
        for (k, pose) in poses.iter().enumerate() {
            // A revolute joint turns everything after it about its axis through its origin;
            // the axis is fixed in the child frame, so it is read from the child's pose.
            let axis = pose.rotation * self.axes[base + k].into_inner();
            let origin = pose.translation.vector;
            j.set_column(k, &axis.cross(&(tip - origin)));
        }
        j
    }

    /// Joint angles within the limits that bring one hand tip as close as possible to `target`,
    /// by damped least squares from `start`, then from a few fixed starting poses if that stalls.
    pub fn solve_ik(&self, side: Side, target: &Vector3<f64>, start: &[f64; 3]) -> IkSolution {
        let mut best = self.refine(side, target, *start);
        if best.error < 1e-4 {
            return best;
        }
        let base = 3 * side.index();
        let mid = |k: usize, t: f64| self.limits[base + k][0] + t * (self.limits[base + k][1] - self.limits[base + k][0]);
        for (a, b, c) in [(0.5, 0.5, 0.5), (0.3, 0.5, 0.8), (0.4, 0.3, 0.6), (0.6, 0.7, 0.3), (0.2, 0.4, 0.5), (0.45, 0.6, 0.9)] {
            let candidate = self.refine(side, target, [mid(0, a), mid(1, b), mid(2, c)]);
            if candidate.error < best.error {
                best = candidate;
            }
            if best.error < 1e-4 {
                break;
            }
        }
        best
    }

    fn refine(&self, side: Side, target: &Vector3<f64>, start: [f64; 3]) -> IkSolution {
        let base = 3 * side.index();
        let clamp = |q: [f64; 3]| -> [f64; 3] { std::array::from_fn(|k| q[k].clamp(self.limits[base + k][0], self.limits[base + k][1])) };
        let mut q = clamp(start);
        let mut error = target - self.hand_tip(side, &q);
        let lambda2 = 1e-4; // damping², in m²: keeps steps bounded near singular poses
        for _ in 0..60 {
            if error.norm() < 1e-6 {
                break;
            }
            let j = self.tip_jacobian(side, &q);
            let jjt = j * j.transpose() + Matrix3::identity() * lambda2;
            let Some(inverse) = jjt.try_inverse() else { break };
            let dq = j.transpose() * inverse * error;
            // Limit a step to 0.3 rad so the linearisation holds.
            let scale = (0.3 / dq.amax()).min(1.0);
            let next = clamp([q[0] + scale * dq[0], q[1] + scale * dq[1], q[2] + scale * dq[2]]);
            let next_error = target - self.hand_tip(side, &next);
            if next_error.norm() >= error.norm() - 1e-9 {
                break;
            }
            q = next;
            error = next_error;
        }
        IkSolution { angles: q, error: error.norm() }
    }
}
