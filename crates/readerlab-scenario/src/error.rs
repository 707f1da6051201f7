use std::path::PathBuf;

/// A scenario that cannot be used, with where and why.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// `what` is "scenario file" or "experiment file".
    #[error("cannot read {what} {}: {source}", file.display())]
    Io { what: &'static str, file: PathBuf, source: std::io::Error },
    #[error("{}: not valid TOML: {message}", file.display())]
    Syntax { file: PathBuf, message: String },
    #[error("{}: key `{key}`: {message}", file.display())]
    Key { file: PathBuf, key: String, message: String },
}
