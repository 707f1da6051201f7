//! Placeholder: being implemented.
use readerlab_scenario::SequentialReachConfig;
use crate::{Task, TaskSpec, StepOutcome};

pub struct SequentialReach;
impl SequentialReach { pub fn new(_c: SequentialReachConfig) -> Self { todo!() } }
impl Task for SequentialReach {
    fn spec(&self) -> &TaskSpec { todo!() }
    fn reset_into(&mut self, _seed: Option<u64>, _o: &mut [f32]) { todo!() }
    fn advance(&mut self, _a: &[f32], _o: &mut [f32]) -> StepOutcome { todo!() }
    fn episode_over(&self) -> bool { todo!() }
    fn as_any(&self) -> &dyn std::any::Any { self }
}
