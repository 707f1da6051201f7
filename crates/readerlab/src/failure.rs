//! How a command fails: a one-line message on stderr and an exit code.
//!
//! Usage and input errors (a bad scenario, a malformed action file, a missing file) exit with 2,
//! as clap does for bad arguments; anything else (an output that cannot be written) with 1; a
//! run stopped by Ctrl-C with 130 (as a shell reports SIGINT); a bug (a panic) with 70
//! (`EX_SOFTWARE`), after one line saying so — never a backtrace.
//!
//! Nothing written to stderr may panic: a full or broken stderr (`2>/dev/full`) would otherwise
//! turn every message into a panic, and the panic hook's own message into an abort. Every stderr
//! write goes through [`note!`](crate::note), which drops write errors.

use std::fmt::Display;
use std::io::Write as _;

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

    /// What [`report`](Failure::report) would say, for a failure told as part of another.
    pub fn message(&self) -> &str {
        match self {
            Failure::Input(message) | Failure::Internal(message) | Failure::Interrupted(message) => message,
            Failure::OutputClosed => "the reader of standard output went away",
        }
    }

    /// Writing to standard output failed.
    pub fn output(error: std::io::Error) -> Failure {
        if error.kind() == std::io::ErrorKind::BrokenPipe { Failure::OutputClosed } else { Failure::Internal(format!("cannot write the output: {error}")) }
    }

    /// Print the message and return the exit code.
    pub fn report(self) -> i32 {
        match self {
            Failure::Input(message) => {
                crate::note!("error: {}", error_text(&message));
                2
            }
            Failure::Internal(message) => {
                crate::note!("error: {}", error_text(&message));
                1
            }
            Failure::OutputClosed => 0,
            Failure::Interrupted(message) => {
                // Not clipped: it ends with the command that resumes the run.
                crate::note!("{}", escape_controls(&readerlab_io::one_line(&message)));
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
        // A library's `eprintln!` on a stderr that cannot be written: not a bug, an output that
        // cannot be written (and there is nowhere to say so).
        if message.starts_with("failed printing to stderr") {
            std::process::exit(1);
        }
        let place = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        // Lossy: `std::env::args` panics on an argument that is not UTF-8, here of all places.
        let command: Vec<String> = std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect();
        let line = format!(
            "this is a bug in readerlab {} ({}{place}); please report it with the command `{}` and the scenario file it names",
            env!("CARGO_PKG_VERSION"),
            clip(&escape_controls(&readerlab_io::one_line(&message)), MESSAGE_CHARS / 2),
            clip(&escape_controls(&command.join(" ")), MESSAGE_CHARS / 2),
        );
        let _ = writeln!(std::io::stderr().lock(), "error: {line}");
        std::process::exit(BUG_EXIT_CODE);
    }));
}

/// The longest error message, in characters: enough for a path, a key, two values and what to do
/// about them, short enough that a hostile value (a megabyte-long `--set`) cannot fill the terminal.
pub const MESSAGE_CHARS: usize = 400;

/// The longest run of characters without a space kept whole (a path, a quoted value); a longer
/// one keeps its start and its end (a path's file name) around an ellipsis.
const WORD_CHARS: usize = 120;

/// An error message as printed: on one line, control characters (a newline, a carriage return,
/// an escape sequence, a bidirectional override) shown as visible escapes, long words and the
/// whole message shortened in its middle, keeping how it ends (what was expected, what to do).
pub fn error_text(message: &str) -> String {
    error_text_within(message, MESSAGE_CHARS)
}

/// [`error_text`] in at most `max` characters.
pub fn error_text_within(message: &str, max: usize) -> String {
    let escaped = escape_controls(&readerlab_io::one_line(message));
    let words: Vec<String> = escaped.split(' ').map(|word| clip(word, WORD_CHARS)).collect();
    clip(&words.join(" "), max)
}

/// Characters that move the cursor, recolour or reorder the terminal, as Rust escapes.
fn escape_controls(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x80 && c.is_control() => out.push_str(&format!("\\x{:02x}", c as u32)),
            c if c.is_control() || is_format_control(c) => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// Unicode's invisible format characters that reorder or hide text (bidirectional overrides and
/// isolates, zero-width characters).
fn is_format_control(c: char) -> bool {
    matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2060}'..='\u{2069}' | '\u{feff}')
}

/// At most `max` characters: the start and the end around an ellipsis.
fn clip(text: &str, max: usize) -> String {
    let count = text.chars().count();
    if count <= max {
        return text.to_string();
    }
    let tail = max / 3;
    let head = max.saturating_sub(tail + 1);
    text.chars().take(head).chain(std::iter::once('…')).chain(text.chars().skip(count - tail)).collect()
}

/// `eprintln!` that never panics: a message that cannot be written to stderr is dropped (there
/// is nowhere else to say it), and the command goes on to its own exit code.
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// `writeln!` to standard output, returning [`Failure::OutputClosed`] when the reader has gone.
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err($crate::failure::Failure::output)?
    }};
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_shown_as_escapes() {
        assert_eq!(error_text("a\rb\tc\x1b[31md\x07e\u{9b}f\u{202e}g"), "a\\rb\\tc\\x1b[31md\\x07e\\u{9b}f\\u{202e}g");
        // Newlines fold the message onto one line, as parser messages need.
        assert_eq!(error_text("first\n  |\nsecond"), "first second");
        assert_eq!(error_text("plain: `café` — ok"), "plain: `café` — ok");
    }

    #[test]
    fn long_words_and_long_messages_are_shortened() {
        let path = format!("/{}/scenario.toml", "d".repeat(500));
        let text = error_text(&format!("cannot read {path}: not found"));
        assert!(text.starts_with("cannot read /ddd") && text.ends_with("/scenario.toml: not found"), "{text}");
        assert!(text.contains('…') && text.chars().count() < 160, "{text}");
        let text = error_text(&format!("{}expected a number", "word ".repeat(1000)));
        assert_eq!(text.chars().count(), MESSAGE_CHARS);
        assert!(text.contains('…') && text.ends_with("expected a number"), "{text}");
        assert_eq!(error_text_within("abcdef", 4), "ab…f");
        assert_eq!(error_text("short"), "short");
    }
}
