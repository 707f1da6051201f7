//! How a command fails: a one-line message on stderr and an exit code.
//!
//! Usage and input errors (a bad scenario, a malformed action file, a missing file) exit with 2,
//! as clap does for bad arguments; anything else (an output that cannot be written) with 1.
//! Never a panic, never a backtrace.

use std::fmt::Display;

pub enum Failure {
    /// The user's input is wrong: exit code 2.
    Input(String),
    /// Something went wrong that the input does not explain: exit code 1.
    Internal(String),
    /// Standard output was closed by the reader (`| head`): stop quietly.
    OutputClosed,
}

impl Failure {
    pub fn input(message: impl Display) -> Failure {
        Failure::Input(message.to_string())
    }

    pub fn internal(message: impl Display) -> Failure {
        Failure::Internal(message.to_string())
    }

    /// Writing to standard output failed.
    pub fn output(error: std::io::Error) -> Failure {
        if error.kind() == std::io::ErrorKind::BrokenPipe {
            Failure::OutputClosed
        } else {
            Failure::Internal(format!("cannot write the output: {error}"))
        }
    }

    /// Print the message and return the exit code.
    pub fn report(self) -> i32 {
        match self {
            Failure::Input(message) => {
                eprintln!("error: {}", one_line(&message));
                2
            }
            Failure::Internal(message) => {
                eprintln!("error: {}", one_line(&message));
                1
            }
            Failure::OutputClosed => 0,
        }
    }
}

/// Errors from parsers can span lines (TOML shows the offending line); keep the first screen short
/// by folding them into one.
fn one_line(message: &str) -> String {
    message.lines().map(str::trim).filter(|l| !l.is_empty() && !l.chars().all(|c| c == '|' || c == '^' || c.is_whitespace())).collect::<Vec<_>>().join(" ")
}
