//! How a command fails: a one-line message on stderr and an exit code.
//!
//! Usage and input errors (a bad scenario, a malformed action file, a missing file) exit with 2,
//! as clap does for bad arguments; anything else (an output that cannot be written) with 1; a
//! run stopped by Ctrl-C with 130 (as a shell reports SIGINT); a bug (a panic) with 70
//! (`EX_SOFTWARE`), after one line saying so — never a backtrace.

use std::fmt::Display;

pub enum Failure {
    /// The user's input is wrong: exit code 2.
    Input(String),
    /// Something went wrong that the input does not explain: exit code 1.
    Internal(String),
    /// Standard output was closed by the reader (`| head`): stop quietly.
    OutputClosed,
    /// Stopped by the user (Ctrl-C) with everything saved; the message says how to go on.
    Interrupted(String),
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
        if error.kind() == std::io::ErrorKind::BrokenPipe { Failure::OutputClosed } else { Failure::Internal(format!("cannot write the output: {error}")) }
    }

    /// Print the message and return the exit code.
    pub fn report(self) -> i32 {
        match self {
            Failure::Input(message) => {
                eprintln!("error: {}", readerlab_io::one_line(&message));
                2
            }
            Failure::Internal(message) => {
                eprintln!("error: {}", readerlab_io::one_line(&message));
                1
            }
            Failure::OutputClosed => 0,
            Failure::Interrupted(message) => {
                eprintln!("{message}");
                130
            }
        }
    }
}

/// The exit code of a panic: a bug in readerlab.
pub const BUG_EXIT_CODE: i32 = 70;

/// Replace Rust's panic output (a message and a backtrace hint, on every thread that panics)
/// with one line that says it is a bug and what to report, then exit with [`BUG_EXIT_CODE`].
/// A panic from printing to a closed standard output (`| head`) exits quietly instead, as the
/// commands' own writes do.
pub fn install_panic_policy() {
    std::panic::set_hook(Box::new(|info| {
        // The parquet reader panics on some damaged set files; readerlab-dataset catches it and
        // names the file (exit code 2), so let it unwind there.
        if readerlab_dataset::in_guarded_read() {
            return;
        }
        let payload = info.payload();
        let message =
            payload.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| payload.downcast_ref::<String>().cloned()).unwrap_or_else(|| "a panic".into());
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        let place = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        let command: Vec<String> = std::env::args().collect();
        eprintln!(
            "error: this is a bug in readerlab {} ({}{place}); please report it with the command `{}` and the scenario file it names",
            env!("CARGO_PKG_VERSION"),
            readerlab_io::one_line(&message),
            command.join(" ")
        );
        std::process::exit(BUG_EXIT_CODE);
    }));
}

/// `writeln!` to standard output, returning [`Failure::OutputClosed`] when the reader has gone.
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err($crate::failure::Failure::output)?
    }};
}
