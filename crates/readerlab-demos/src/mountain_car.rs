//! Mountain-car demonstrators (they read the velocity the partially observed task hides).

use readerlab_tasks::Task;
use readerlab_tasks::mountain_car::MountainCar;

use crate::Demonstrator;

fn car(task: &dyn Task) -> &MountainCar {
    task.as_any().downcast_ref::<MountainCar>().expect("a mountain-car demonstrator drives a mountain car")
}

/// Energy pumping: push with full force the way the car is moving (right when at rest), so each
/// swing climbs higher until the car crosses the goal.
#[derive(Clone, Copy, Debug, Default)]
pub struct Expert;

impl Demonstrator for Expert {
    fn act(&mut self, task: &dyn Task, _observation: &[f32]) -> Vec<f32> {
        let v = car(task).velocity();
        vec![if v >= 0.0 { 1.0 } else { -1.0 }]
    }
}

/// Circles around the start: small swings, braking whenever the car gets further than
/// `AMPLITUDE` from where it started, for `circles` full back-and-forth swings; then pumps like
/// the expert. Slower, and it pays for every push, so its return is clearly below the expert's.
#[derive(Clone, Debug)]
pub struct Suboptimal {
    circles: u32,
    origin: Option<f64>,
    reversals: u32,
    last_sign: f64,
}

/// How far from the start a circling swing may go.
const AMPLITUDE: f64 = 0.08;

impl Suboptimal {
    pub fn new(circles: u32) -> Self {
        Suboptimal { circles, origin: None, reversals: 0, last_sign: 0.0 }
    }
}

impl Demonstrator for Suboptimal {
    fn reset(&mut self) {
        *self = Suboptimal::new(self.circles);
    }

    fn act(&mut self, task: &dyn Task, _observation: &[f32]) -> Vec<f32> {
        let car = car(task);
        let (x, v) = (car.position(), car.velocity());
        let origin = *self.origin.get_or_insert(x);
        let sign = if v >= 0.0 { 1.0 } else { -1.0 };
        if v != 0.0 && sign != self.last_sign {
            self.reversals += 1;
            self.last_sign = sign;
        }
        // Two reversals of the velocity per full circle.
        if self.reversals <= 2 * self.circles {
            let offset = x - origin;
            // Push back towards the start when too far out, otherwise along the motion.
            let push = if offset.abs() > AMPLITUDE { -offset.signum() } else { sign };
            vec![push as f32]
        } else {
            vec![sign as f32]
        }
    }
}
