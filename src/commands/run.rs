//! `ulmd run`: count logs → trajectories, streaming in blocks.

use std::sync::mpsc;

use anyhow::Result;

use super::usage;
use crate::cli::RunArgs;
use crate::error::InputError;
use crate::input::Source;
use crate::log;
use crate::output::{self, Guard, Output};
use crate::pipeline::{Exec, SolvedBlock, format_rows, select_block, solve_block};
use crate::select::{Start, Tracker};
use crate::stages::Sample;
use crate::trajectory::{Table, header};

pub fn run(args: &RunArgs) -> Result<()> {
    let mut rig = super::load_rig(&args.rig)?;
    if let Some(d) = args.delimiter {
        rig.log.delimiter = d;
    }
    let start = match args.start_joints {
        Some(j) => Start::Joints(j.map(f64::to_radians)),
        None => Start::Configuration(args.start),
    };
    let units = args.units.units();
    let logs: Vec<Source> = if args.logs.is_empty() {
        vec![Source::Stdin]
    } else {
        args.logs.iter().map(Source::from_arg).collect()
    };
    if logs.iter().filter(|l| **l == Source::Stdin).count() > 1 {
        usage!("stdin (-) can be read only once");
    }
    let to_stdout = args.output.is_none() && args.cartesian.is_none() && args.joints.is_none();
    let requested: Vec<(Table, std::path::PathBuf)> = [
        (Table::Combined, to_stdout.then(|| "-".into()).or(args.output.clone())),
        (Table::Cartesian, args.cartesian.clone()),
        (Table::Joints, args.joints.clone()),
    ]
    .into_iter()
    .filter_map(|(t, p)| Some((t, p?)))
    .collect();
    if requested.iter().filter(|(_, p)| output::is_stdout(p)).count() > 1 {
        usage!("only one table can go to stdout (-)");
    }
    // Nothing is written before every output is known not to be an input or another output.
    let mut guard = Guard::new();
    for l in &logs {
        guard.input(l);
    }
    if let Some(r) = &args.rig.rig {
        guard.input(&Source::from_arg(r));
    }
    for (_, p) in &requested {
        guard.output(p);
    }
    guard.check()?;
    let mut sinks: Vec<(Table, Output)> = Vec::new();
    for (table, p) in &requested {
        sinks.push((*table, Output::create(p)?));
    }
    let exec = if args.threads == Some(1) {
        Exec::Sequential
    } else {
        Exec::Parallel
    };
    let pool = match args.threads {
        Some(n) if n > 1 => Some(rayon::ThreadPoolBuilder::new().num_threads(usize::from(n)).build()?),
        _ => None,
    };
    let mut solve_all = || -> Result<()> {
        for (k, path) in logs.iter().enumerate() {
            let mut reader = log::open(path, &rig, args.no_header)?;
            // The header once the first log has opened, so a missing log writes nothing.
            if k == 0 {
                for (table, out) in &mut sinks {
                    out.put(header(*table, units).as_bytes())?;
                }
            }
            let mut tracker = Tracker::new(&rig, start);
            // Selects and writes a solved block.
            let mut finish = |block: SolvedBlock| -> Result<()> {
                let rows = select_block(&rig, &block, &mut tracker, exec);
                for (table, out) in sinks.iter_mut().filter(|(_, o)| o.alive()) {
                    out.put(&format_rows(&rows, *table, units, exec))?;
                }
                // stdout's reader went away and nothing else is written: stop quietly.
                if sinks.iter().all(|(_, o)| !o.alive()) {
                    return Err(ReaderGone.into());
                }
                Ok(())
            };
            match exec {
                Exec::Sequential => {
                    let mut samples = Vec::with_capacity(args.block_size);
                    loop {
                        match reader.read_block(&mut samples, args.block_size) {
                            Ok(0) => break,
                            Ok(_) => finish(solve_block(&rig, std::mem::take(&mut samples), exec))?,
                            // The rows before a bad line are still written, then the error.
                            Err(e) => {
                                finish(solve_block(&rig, std::mem::take(&mut samples), exec))?;
                                return Err(e.into());
                            }
                        }
                    }
                }
                Exec::Parallel => {
                    // Parsing runs on its own thread, a block or two ahead of the solver.
                    let block = args.block_size;
                    let (tx, rx) = mpsc::sync_channel::<Result<Vec<Sample>, InputError>>(2);
                    std::thread::spawn(move || {
                        loop {
                            let mut samples = Vec::with_capacity(block);
                            let result = reader.read_block(&mut samples, block);
                            // The rows before a bad line go first, then the error.
                            if !samples.is_empty() && tx.send(Ok(samples)).is_err() {
                                break;
                            }
                            match result {
                                Ok(0) => break,
                                Ok(_) => {}
                                Err(e) => {
                                    let _ = tx.send(Err(e));
                                    break;
                                }
                            }
                        }
                    });
                    // A two-stage pipeline: block k+1 is solved while block k is selected and
                    // written, so the sequential selection does not leave cores idle.
                    let (rig, finish) = (&rig, &mut finish);
                    let run_all = move || -> Result<()> {
                        let mut pending: Option<SolvedBlock> = None;
                        for msg in rx {
                            let samples = match msg {
                                Ok(s) => s,
                                Err(e) => {
                                    // What was solved before the bad line is still written.
                                    pending.map_or(Ok(()), &mut *finish)?;
                                    return Err(e.into());
                                }
                            };
                            let prev = pending.take();
                            let (next, written) =
                                rayon::join(|| solve_block(rig, samples, exec), || prev.map_or(Ok(()), &mut *finish));
                            written?;
                            pending = Some(next);
                        }
                        pending.map_or(Ok(()), finish)
                    };
                    match &pool {
                        Some(p) => p.install(run_all)?,
                        None => run_all()?,
                    }
                }
            }
        }
        Ok(())
    };
    match solve_all() {
        Err(e) if e.is::<ReaderGone>() => Ok(()),
        Err(e) => Err(e),
        Ok(()) => finish(sinks),
    }
}

/// Every output alive is flushed, the files renamed into place.
fn finish(sinks: Vec<(Table, Output)>) -> Result<()> {
    for (_, out) in sinks {
        out.finish()?;
    }
    Ok(())
}

/// The only output was stdout and its reader went away: not a failure.
#[derive(Debug, thiserror::Error)]
#[error("stdout closed")]
struct ReaderGone;
