//! The policy hold (docs/algorithm.md, Training loop, `policy_hold_success`), beyond the paper:
//! the training loop lowers the policy's learning rate, once and for the rest of the run, when
//! the mean evaluation success over the last `w` evaluations reaches `s*`.
//!
//! Why evaluations and not training episodes: the collapses it is for (docs/results/stability.md)
//! are the mean action drifting away from a policy that already succeeds, and only evaluations
//! act with the mean. On SequentialTouch the noisy training episodes succeed long before the mean
//! does, so a test on them would slow the policy before it has learned. Why a window: one
//! evaluation of 10 episodes reaches 90% by chance on tasks the policy has not learned.
//!
//! The hold's memory is checkpointed with the run's counters, so its type lives with them in
//! `readerlab_run::state`.

pub use readerlab_run::PolicyHold;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hold_starts_at_the_first_full_window_whose_mean_reaches_the_threshold_and_stays() {
        let mut hold = PolicyHold::default();
        // Window 3, threshold 0.9: 1.0 alone or 1.0, 1.0 is not a full window; 1.0, 1.0, 0.6
        // has mean 0.87; 1.0, 0.6, 1.0 too; 0.6, 1.0, 1.0 too; 1.0, 1.0, 1.0 starts it.
        let rates = [1.0, 1.0, 0.6, 1.0, 1.0, 1.0, 0.0];
        let started: Vec<bool> = rates.iter().enumerate().map(|(i, &s)| hold.observe(5 * (i as u32 + 1), s, 0.9, 3)).collect();
        assert_eq!(started, [false, false, false, false, false, true, false]);
        assert_eq!(hold.held_at(), Some(30));
        // Nothing after the start changes it.
        assert!(!hold.observe(40, 1.0, 0.9, 3));
        assert_eq!(hold.held_at(), Some(30));
    }

    #[test]
    fn a_window_of_one_holds_at_the_first_evaluation_at_the_threshold() {
        let mut hold = PolicyHold::default();
        assert!(!hold.observe(5, 0.8, 0.9, 1));
        assert!(hold.observe(10, 0.9, 0.9, 1));
        assert_eq!(hold.held_at(), Some(10));
    }

    #[test]
    fn the_remembered_rates_survive_serialisation() {
        let mut hold = PolicyHold::default();
        hold.observe(5, 1.0, 0.9, 2);
        let back: PolicyHold = serde_json::from_str(&serde_json::to_string(&hold).unwrap()).unwrap();
        let mut straight = hold.clone();
        let mut resumed = back;
        assert_eq!(straight.observe(10, 1.0, 0.9, 2), resumed.observe(10, 1.0, 0.9, 2));
        assert_eq!(straight, resumed);
        assert_eq!(resumed.held_at(), Some(10));
    }
}
