//! SequentialReach demonstrator: steer to the next target in order.

use std::f64::consts::{PI, TAU};

use readerlab_tasks::Task;
use readerlab_tasks::sequential_reach::SequentialReach;

use crate::Demonstrator;

/// Turns towards the next target (in place when it is far off the heading) and drives at
/// `speed` (a fraction of full wheel speed), slowing down on the final approach.
#[derive(Clone, Copy, Debug)]
pub struct Expert {
    pub speed: f64,
}

impl Default for Expert {
    fn default() -> Self {
        Expert { speed: 1.0 }
    }
}

impl Demonstrator for Expert {
    fn act(&mut self, task: &dyn Task, _observation: &[f32]) -> Vec<f32> {
        let reach = task.as_any().downcast_ref::<SequentialReach>().expect("the SequentialReach demonstrator drives SequentialReach");
        let Some(next) = reach.next_target() else { return vec![0.0, 0.0] };
        let config = reach.config();
        let [x, y] = reach.position();
        let [tx, ty] = reach.targets()[next];
        let (dx, dy) = (tx - x, ty - y);
        let distance = dx.hypot(dy);
        // Bearing error in (-π, π].
        let mut error = dy.atan2(dx) - reach.heading();
        error = (error + PI).rem_euclid(TAU) - PI;
        // The turn this step is (a1 - a2) / 2 / half_wheelbase; the move uses the old heading,
        // so drive only when roughly facing the target.
        let turn = (error * config.half_wheelbase).clamp(-1.0, 1.0);
        let forward = if error.abs() < 0.6 { (distance / config.speed).min(1.0) * self.speed * error.cos() } else { 0.0 };
        let left = (forward + turn).clamp(-1.0, 1.0);
        let right = (forward - turn).clamp(-1.0, 1.0);
        vec![left as f32, right as f32]
    }
}
