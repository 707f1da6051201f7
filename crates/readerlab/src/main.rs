//! `readerlab`: the command-line front of the workbench. Each subcommand is a thin layer over
//! the library crates; this file only parses arguments and turns failures into exit codes.

mod commands;
mod failure;

use clap::{CommandFactory, Parser, Subcommand};

use failure::Failure;

/// readerlab: learn memory-dependent continuous control from demonstrations (READER).
#[derive(Parser)]
#[command(name = "readerlab", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Tasks(commands::tasks::Args),
    Rollout(commands::rollout::Args),
    Demos(commands::demos::Args),
    Train(commands::train::Args),
    Eval(commands::eval::Args),
    Experiment(commands::experiment::Args),
    Bench(commands::bench::Args),
}

fn main() {
    failure::install_panic_policy();
    // A deliberate panic, so the test suite can check the policy on the real binary.
    if std::env::var_os("READERLAB_FORCE_PANIC").is_some() {
        panic!("READERLAB_FORCE_PANIC is set");
    }
    let cli = Cli::try_parse().unwrap_or_else(|error| usage_error(error));
    let result = match cli.command {
        Command::Tasks(args) => commands::tasks::run(args),
        Command::Rollout(args) => commands::rollout::run(args),
        Command::Demos(args) => commands::demos::run(args),
        Command::Train(args) => commands::train::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Experiment(args) => commands::experiment::run(args),
        Command::Bench(args) => commands::bench::run(args),
    };
    if let Err(failure) = result {
        std::process::exit(failure.report());
    }
}

/// A bad command line: clap's message (several lines: the error, a tip, the usage, a hint) folded
/// onto one `error:` line that names the command's `--help`, exit code 2. `--help` and
/// `--version` print as clap prints them, exit code 0.
fn usage_error(error: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(error.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        error.exit();
    }
    let args: Vec<String> = std::env::args_os().skip(1).map(|a| a.to_string_lossy().into_owned()).collect();
    let (path, command) = command_path(&args);
    let hint = format!(" (see `{path} --help`)");
    let text = if error.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        let names: Vec<&str> = command.get_subcommands().map(|c| c.get_name()).filter(|n| *n != "help").collect();
        format!("`{path}` needs a subcommand: one of {}", names.join(", "))
    } else {
        fold_clap_message(&error.render().to_string())
    };
    let budget = failure::MESSAGE_CHARS.saturating_sub(hint.chars().count());
    crate::note!("error: {}{hint}", failure::error_text_within(&text, budget));
    std::process::exit(2);
}

/// `readerlab` and the subcommands named at the start of `args` (`readerlab demos record`).
fn command_path(args: &[String]) -> (String, clap::Command) {
    let mut command = Cli::command();
    let mut path = vec!["readerlab".to_string()];
    for arg in args {
        let Some(sub) = command.find_subcommand(arg).cloned() else { break };
        path.push(sub.get_name().to_string());
        command = sub;
    }
    (path.join(" "), command)
}

/// clap's rendered error without its usage and `--help` lines, on one line: a list under a line
/// ending in `:` (the missing arguments) joined by commas, a tip after a semicolon.
fn fold_clap_message(rendered: &str) -> String {
    let body = rendered
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| l.strip_prefix("error: ").unwrap_or(l));
    let mut line = String::new();
    // The items so far under a line ending in `:`; `None` outside such a list.
    let mut items: Option<usize> = None;
    for piece in body {
        if !line.is_empty() {
            if piece.starts_with("tip:") {
                items = None;
            }
            line.push_str(match items {
                Some(0) => " ",
                Some(_) => ", ",
                None if piece.starts_with('[') => " ",
                None => "; ",
            });
            if let Some(n) = items.as_mut() {
                *n += 1;
            }
        }
        line.push_str(piece);
        if items.is_none() && piece.ends_with(':') {
            items = Some(0);
        }
    }
    line
}

pub(crate) type CommandResult = Result<(), Failure>;
