//! One module per subcommand; each takes its parsed arguments and does the job.

use anyhow::Result;

use crate::cli::{Command, RigArgs};
use crate::rig::Rig;

pub mod diff;
pub mod fk;
pub mod ik;
pub mod rig;
pub mod run;
pub mod sample;
pub mod simulate;

/// A bad flag value found after parsing (a range clap cannot check, a column name in
/// neither table): the binary exits 2 for it, as for any usage error.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Returns a [`UsageError`].
macro_rules! usage {
    ($($arg:tt)*) => {
        return Err(anyhow::Error::new($crate::commands::UsageError(format!($($arg)*))))
    };
}
pub(crate) use usage;

/// What a command asks the process to exit with when it did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Done {
    /// Exit 0.
    Success,
    /// Exit 1 without an error message of its own (e.g. `diff` found differences).
    Differ,
}

/// Runs a parsed command.
pub fn dispatch(command: Command) -> Result<Done> {
    match command {
        Command::Run(a) => run::run(&a).map(|()| Done::Success),
        Command::Simulate(a) => simulate::run(&a).map(|()| Done::Success),
        Command::Sample(a) => sample::run(&a).map(|()| Done::Success),
        Command::Fk(a) => fk::run(&a).map(|()| Done::Success),
        Command::Ik(a) => ik::run(&a).map(|()| Done::Success),
        Command::Diff(a) => diff::run(&a),
        Command::Rig => rig::run().map(|()| Done::Success),
    }
}

/// The rig of `--rig`, or the built-in one.
pub fn load_rig(args: &RigArgs) -> Result<Rig> {
    Ok(match &args.rig {
        Some(path) => Rig::from_path(path)?,
        None => Rig::default(),
    })
}
