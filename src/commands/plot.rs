//! `ulmd plot TABLE [TABLE2] -o out.svg|out.png`: a picture of a trajectory table or a
//! count log. The library reads the tables and draws ([`crate::plot`]); this module checks
//! the arguments and writes the picture whole or not at all.

use anyhow::Result;

use super::usage;
use crate::cli::PlotArgs;
use crate::error::PlotError;
use crate::input::Source;
use crate::output::{self, Guard, Output};
use crate::plot::{self, ImageFormat};

pub fn run(args: &PlotArgs) -> Result<()> {
    let Some(format) = ImageFormat::from_path(&args.output) else {
        if output::is_stdout(&args.output) {
            usage!(
                "-o {}: the picture's format comes from the file's extension; give a .svg or .png file",
                args.output.display()
            );
        }
        usage!(
            "-o {}: unknown picture format; the file name must end in .svg or .png",
            args.output.display()
        );
    };
    let sources: Vec<Source> = std::iter::once(&args.table)
        .chain(&args.other)
        .map(Source::from_arg)
        .collect();
    if sources.iter().filter(|s| **s == Source::Stdin).count() > 1 {
        usage!("stdin (-) can be read only once");
    }
    // Nothing is written before the picture is known not to be an input.
    let mut guard = Guard::new();
    for s in &sources {
        guard.input(s);
    }
    if let Some(r) = &args.rig.rig {
        guard.input(&Source::from_arg(r));
    }
    guard.output(&args.output);
    guard.check()?;
    let rig = super::load_rig(&args.rig)?;
    let mut tables = Vec::with_capacity(sources.len());
    for s in &sources {
        // The errors name the file (and line and column) themselves.
        tables.push(plot::read_table(s, &rig)?);
    }
    let figure = plot::figure(&tables).map_err(|e| match e {
        // Tables of two kinds are a choice of arguments, not a broken input.
        e @ PlotError::Mixed { .. } => anyhow::Error::new(super::UsageError(e.to_string())),
        e => anyhow::Error::new(e),
    })?;
    let bytes = plot::render(&figure, format)?;
    let mut out = Output::create(&args.output)?;
    out.put(&bytes)?;
    out.finish()
}
