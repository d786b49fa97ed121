//! The `ulmd` binary: parse the command line, run it, render an error chain once.
//!
//! The library (`ulmd::…`) does the work and speaks typed errors; this crate is the edge:
//! the command line (`cli`), one module per subcommand (`commands`), where tables go
//! (`output`), and `anyhow` for context. Exit codes: 0 success (also a reader that went
//! away, `| head`), 1 input or runtime error (`diff`: the tables differ), 2 usage error
//! (`diff`: trouble), 128 + N on signal N.

mod cli;
mod commands;
mod output;

// The command modules name the library's modules as `crate::…`, as if they were one crate.
use ulmd::{
    accuracy, diff, error, input, kinematics, log, pipeline, plot, rig, select, sensor, simulate, stages, table,
    trajectory,
};

use std::process::ExitCode;

fn main() -> ExitCode {
    commands::main()
}
