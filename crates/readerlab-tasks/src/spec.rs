/// A box-shaped space: one named element per dimension, each with closed bounds
/// (`f32::INFINITY` where a side is unbounded).
#[derive(Clone, Debug, PartialEq)]
pub struct BoxSpec {
    pub names: Vec<String>,
    pub low: Vec<f32>,
    pub high: Vec<f32>,
}

impl BoxSpec {
    pub fn new(elements: &[(&str, f32, f32)]) -> Self {
        BoxSpec {
            names: elements.iter().map(|e| e.0.to_string()).collect(),
            low: elements.iter().map(|e| e.1).collect(),
            high: elements.iter().map(|e| e.2).collect(),
        }
    }

    pub fn size(&self) -> usize {
        self.names.len()
    }
}

/// What a task looks like from outside.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskSpec {
    /// The task kind, as written in a scenario's `[task] kind`.
    pub name: &'static str,
    pub observation: BoxSpec,
    pub action: BoxSpec,
    /// Steps after which an episode is truncated.
    pub time_limit: u32,
    /// Seconds of task time per step, for real-time teleoperation and timestamps.
    pub control_period: f64,
}
