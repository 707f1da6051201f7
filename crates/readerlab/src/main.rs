//! `readerlab`: the command-line front of the workbench. Each subcommand is a thin layer over
//! the library crates; this file only parses arguments and turns failures into exit codes.

mod commands;
mod failure;

use clap::{Parser, Subcommand};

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
    let cli = Cli::parse();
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

pub(crate) type CommandResult = Result<(), Failure>;
