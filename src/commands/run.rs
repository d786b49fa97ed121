//! `ulmd run`: count logs → trajectories, streaming in blocks.

use std::io::Write;

use anyhow::{Context, Result};

use crate::cli::RunArgs;
use crate::log;
use crate::output::Output;
use crate::pipeline::{Exec, format_rows, process_block};
use crate::select::{Start, Tracker};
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
    for (table, out) in &mut sinks {
        out.write_all(header(*table, units).as_bytes())
            .context("cannot write the output")?;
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
    let mut samples = Vec::with_capacity(args.block_size);
    for path in &logs {
        let mut reader = log::open(path, &rig, args.no_header)?;
        let mut tracker = Tracker::new(&rig, start);
        loop {
            samples.clear();
            if reader.read_block(&mut samples, args.block_size)? == 0 {
                break;
            }
            let mut work = || -> Result<()> {
                let rows = process_block(&rig, &samples, &mut tracker, exec);
                for (table, out) in &mut sinks {
                    out.write_all(&format_rows(&rows, *table, units, exec))
                        .context("cannot write the output")?;
                }
                Ok(())
            };
            match &pool {
                Some(p) => p.install(work)?,
                None => work()?,
            }
        }
    }
    for (_, out) in sinks {
        out.finish()?;
    }
    Ok(())
}
