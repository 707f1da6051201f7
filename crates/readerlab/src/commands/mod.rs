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
