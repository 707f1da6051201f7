pub mod bench;
pub mod demos;
pub mod eval;
pub mod experiment;
pub mod record;
pub mod rollout;
pub mod tasks;
pub mod train;

use std::path::Path;

use readerlab_scenario::{Override, Scenario};

use crate::failure::Failure;

/// Load a scenario named on the command line, with `--set` overrides, as an input failure.
pub fn load_scenario(path: &Path, overrides: &[Override]) -> Result<Scenario, Failure> {
    Scenario::load(path, overrides).map_err(Failure::input)
}

/// `--seed`: clap alone reads `--seed -1` as an unknown flag; say what a seed is instead.
pub fn parse_seed(text: &str) -> Result<u64, String> {
    text.parse::<u64>().map_err(|_| format!("expected a whole number from 0 to {}, found `{text}`", u64::MAX))
}
