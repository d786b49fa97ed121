//! One module per subcommand; each takes its parsed arguments and does the job. [`main`]
//! is the whole process: parse, run, report once, exit with a documented code.

use std::io::{IsTerminal, Write};
use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;

use crate::cli::{Cli, Command, RigArgs};
use crate::rig::Rig;

pub mod accuracy;
pub mod bench;
pub mod diff;
pub mod fk;
pub mod ik;
pub mod plot;
pub mod rig;
pub mod run;
pub mod sample;
pub mod simulate;

/// A bad flag value found after parsing (a range clap cannot check, a column name in
/// neither table): the binary exits 2 for it, as for any usage error.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// A `diff` that could not compare (a missing file, a malformed table): exit 2, as
/// diff(1) does for trouble.
#[derive(Debug, thiserror::Error)]
#[error("{0:#}")]
pub struct Trouble(pub anyhow::Error);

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

/// Writes to stderr; a stderr that cannot be written (closed, a full disk) loses the
/// message but never panics.
pub fn say(text: &str) {
    let mut e = std::io::stderr().lock();
    let _ = e.write_all(text.as_bytes());
    let _ = e.flush();
}

/// Writes a command's whole output to stdout: a closed stdout or a full disk is an
/// error; a reader that went away (`| head`) is not.
pub fn print(bytes: &[u8]) -> Result<()> {
    use anyhow::Context;
    let mut f = crate::output::stdout_file()?;
    match f.write_all(bytes).and_then(|()| f.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("cannot write to stdout"),
    }
}

/// The process: parse the command line, run the command, report an error chain once.
pub fn main() -> ExitCode {
    crate::output::clean_up_on_signals();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_exit(&e),
    };
    match dispatch(cli.command) {
        Ok(Done::Success) => ExitCode::SUCCESS,
        Ok(Done::Differ) => ExitCode::from(1),
        Err(e) => {
            say(&format!("ulmd: error: {e:#}\n"));
            let usage = e.downcast_ref::<UsageError>().is_some() || e.downcast_ref::<Trouble>().is_some();
            ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}

/// Help and version go to stdout and must arrive (exit 1 if they cannot, e.g. a full
/// disk); a usage error goes to stderr with exit 2.
fn clap_exit(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    let to_stdout = matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion)
        || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand && !e.use_stderr();
    let colour = |terminal: bool| terminal && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
    if to_stdout {
        let text = if colour(std::io::stdout().is_terminal()) {
            e.render().ansi().to_string()
        } else {
            e.render().to_string()
        };
        let written = crate::output::stdout_file().and_then(|mut f| {
            f.write_all(text.as_bytes())?;
            f.flush()?;
            Ok(())
        });
        return match written {
            Ok(()) => ExitCode::SUCCESS,
            // A reader that went away (`ulmd help | head -1`) is not a failure.
            Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
            Err(err) => {
                say(&format!("ulmd: error: cannot write the help: {err:#}\n"));
                ExitCode::from(1)
            }
        };
    }
    let text = if colour(std::io::stderr().is_terminal()) {
        e.render().ansi().to_string()
    } else {
        e.render().to_string()
    };
    say(&text);
    ExitCode::from(2)
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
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
        Command::Plot(a) => plot::run(&a).map(|()| Done::Success),
        Command::Rig => rig::run().map(|()| Done::Success),
        Command::Accuracy(a) => accuracy::run(&a).map(|()| Done::Success),
        Command::Completions(a) => {
            let mut out = Vec::new();
            let mut cmd = <Cli as clap::CommandFactory>::command();
            use clap_complete::Shell as S;
            let shell = match a.shell {
                crate::cli::Shell::Bash => S::Bash,
                crate::cli::Shell::Zsh => S::Zsh,
                crate::cli::Shell::Fish => S::Fish,
                crate::cli::Shell::Powershell => S::PowerShell,
                crate::cli::Shell::Elvish => S::Elvish,
            };
            clap_complete::generate(shell, &mut cmd, "ulmd", &mut out);
            print(&out).map(|()| Done::Success)
        }
        Command::Bench(a) => bench::run(&a).map(|()| Done::Success),
        Command::Man => {
            let mut out = Vec::new();
            clap_mangen::Man::new(<Cli as clap::CommandFactory>::command()).render(&mut out)?;
            print(&out).map(|()| Done::Success)
        }
    }
}

/// A table of numbers read row by row (`-` for stdin): the columns `bases` with a unit
/// suffix of a quantity, in SI units, and `time_s` if the table has it.
pub struct Numbers {
    csv: crate::input::CsvInput<crate::input::Stream>,
    names: Vec<String>,
    cols: Vec<(usize, f64)>,
    time: Option<usize>,
    values: Vec<f64>,
}

impl Numbers {
    pub fn open(path: &str, bases: &[&str], q: crate::input::Quantity) -> Result<Numbers> {
        use crate::input::{CsvInput, Source};
        let mut csv = CsvInput::open(&Source::from_arg(path), b',')?;
        let header = csv.header(|| bases.join(", "))?;
        let cols = header.require_quantities(csv.file(), bases, q)?;
        let time = header.find(csv.file(), "time_s")?;
        Ok(Numbers {
            csv,
            names: header.names,
            values: vec![0.0; cols.len()],
            cols,
            time,
        })
    }

    pub fn has_time(&self) -> bool {
        self.time.is_some()
    }

    /// The next row: its time, and its values (`None` where the row leaves one empty).
    /// A field that is not a number is an error naming its line and column.
    #[allow(clippy::type_complexity)]
    pub fn next_row(&mut self) -> Result<Option<(Option<f64>, Option<&[f64]>)>> {
        use crate::input::parse_finite;
        if !self.csv.next_record()? {
            return Ok(None);
        }
        let (csv, names) = (&self.csv, &self.names);
        let number = |col: usize, what: &'static str| {
            parse_finite(csv.field(col)).ok_or_else(|| crate::error::InputError::Field {
                file: csv.file().to_string(),
                line: csv.line(),
                column: col + 1,
                name: names.get(col).cloned().unwrap_or_default(),
                expected: what,
                found: csv.field_text(col),
            })
        };
        let t = match self.time {
            Some(c) if !csv.field(c).is_empty() => Some(number(c, "a time in seconds")?),
            _ => None,
        };
        let mut complete = true;
        for (v, &(col, factor)) in self.values.iter_mut().zip(&self.cols) {
            if csv.field(col).is_empty() {
                complete = false;
            } else {
                *v = number(col, "a number")? * factor;
            }
        }
        Ok(Some((t, complete.then_some(&self.values[..]))))
    }
}

/// Collects a command's output and writes it to stdout in chunks, so that a long table
/// streams.
pub struct Chunked(pub Vec<u8>);

impl Chunked {
    pub fn maybe_flush(&mut self) -> Result<()> {
        if self.0.len() > 1 << 16 {
            print(&self.0)?;
            self.0.clear();
        }
        Ok(())
    }
    pub fn done(self) -> Result<()> {
        print(&self.0)
    }
}

/// The rig of `--rig`, or the built-in one.
pub fn load_rig(args: &RigArgs) -> Result<Rig> {
    Ok(match &args.rig {
        Some(path) => Rig::from_path(path)?,
        None => Rig::default(),
    })
}
