//! The `ulmd` binary: parse the command line, run it, render an error chain once.
//! Usage errors exit 2 (clap), input and runtime errors 1, a closed stdout 0.

use std::process::ExitCode;

use clap::Parser;
use ulmd::cli::Cli;
use ulmd::commands::{Done, UsageError, dispatch};

fn main() -> ExitCode {
    match dispatch(Cli::parse().command) {
        Ok(Done::Success) => ExitCode::SUCCESS,
        Ok(Done::Differ) => ExitCode::from(1),
        // `ulmd run log | head`: the reader went away; that is not a failure.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ulmd: error: {e:#}");
            ExitCode::from(if e.downcast_ref::<UsageError>().is_some() { 2 } else { 1 })
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
