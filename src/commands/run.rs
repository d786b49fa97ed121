//! `ulmd run`: count logs → trajectories, streaming in blocks.

use std::io::Write;

use std::sync::mpsc;

use anyhow::{Context, Result};

use super::usage;
use crate::cli::RunArgs;
use crate::error::InputError;
use crate::log;
use crate::output::Output;
use crate::pipeline::{Exec, SolvedBlock, format_rows, select_block, solve_block};
use crate::select::{Start, Tracker};
use crate::stages::Sample;
use crate::trajectory::{Table, Units, header};

pub fn run(args: &RunArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    let start = match args.start_joints {
        Some(j) => Start::Joints(j.map(f64::to_radians)),
        None => Start::Configuration(args.start),
    };
    let units = Units {
        length: args.units.units,
        angle: args.units.angles,
    };
    // Two tables into one file, or stdin read twice, cannot be what was meant.
    let mut targets: Vec<std::path::PathBuf> = Vec::new();
    let to_stdout = args.output.is_none() && args.cartesian.is_none() && args.joints.is_none();
    let mut stdout_tables = usize::from(to_stdout);
    for p in [&args.output, &args.cartesian, &args.joints].into_iter().flatten() {
        if p.as_os_str() == "-" {
            stdout_tables += 1;
            continue;
        }
        let resolved = crate::output::resolve_links(p).unwrap_or_else(|_| p.clone());
        let abs = std::path::absolute(&resolved).unwrap_or(resolved);
        if targets.contains(&abs) {
            usage!("{} is given for two outputs", p.display());
        }
        targets.push(abs);
    }
    if stdout_tables > 1 {
        usage!("only one table can go to stdout (-)");
    }
    if args.logs.iter().filter(|l| l.as_str() == "-").count() > 1 {
        usage!("stdin (-) can be read only once");
    }
    let mut sinks: Vec<(Table, Output)> = Vec::new();
    match &args.output {
        Some(p) => sinks.push((Table::Combined, Output::create(p)?)),
        None if args.cartesian.is_none() && args.joints.is_none() => sinks.push((Table::Combined, Output::stdout())),
        None => {}
    }
    if let Some(p) = &args.cartesian {
        sinks.push((Table::Cartesian, Output::create(p)?));
    }
    if let Some(p) = &args.joints {
        sinks.push((Table::Joints, Output::create(p)?));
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
    let logs: Vec<String> = if args.logs.is_empty() {
        vec!["-".to_string()]
    } else {
        args.logs.clone()
    };
    for (k, path) in logs.iter().enumerate() {
        let mut reader = log::open(path, &rig, args.no_header)?;
        // The header once the first log has opened, so a missing log writes nothing.
        if k == 0 {
            for (table, out) in &mut sinks {
                out.write_all(header(*table, units).as_bytes())
                    .context("cannot write the output")?;
            }
        }
        let mut tracker = Tracker::new(&rig, start);
        // Selects and writes a solved block.
        let mut finish = |block: SolvedBlock| -> Result<()> {
            let rows = select_block(&rig, &block, &mut tracker, exec);
            for (table, out) in &mut sinks {
                out.write_all(&format_rows(&rows, *table, units, exec))
                    .context("cannot write the output")?;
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
    for (_, out) in sinks {
        out.finish()?;
    }
    Ok(())
}
