//! Running the stages over blocks of samples: the sequential reference path and the
//! parallel one (rayon standing in for the paper's transputer network) over the same pure
//! per-sample function, then the one sequential selection scan. Both give the same rows,
//! so the output is byte-identical for any thread count and block size.

use rayon::prelude::*;

use crate::rig::Rig;
use crate::select::Tracker;
use crate::stages::{self, Sample};
use crate::trajectory::{self, Row, Table, Units};

/// How a block is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exec {
    /// One sample after another on this thread: the reference.
    Sequential,
    /// Samples spread over the rayon pool.
    Parallel,
}

/// The default number of samples in flight: enough to keep every core busy, few enough
/// that memory stays small (a few MiB) whatever the log size.
pub const DEFAULT_BLOCK: usize = 8192;

/// Solves a block of samples and selects their joints, in order.
pub fn process_block(rig: &Rig, samples: &[Sample], tracker: &mut Tracker, exec: Exec) -> Vec<Row> {
    let solved: Vec<stages::Solved> = match exec {
        Exec::Sequential => samples.iter().map(|s| stages::solve(rig, s)).collect(),
        Exec::Parallel => samples
            .par_iter()
            .with_min_len(64)
            .map(|s| stages::solve(rig, s))
            .collect(),
    };
    // The one sequential step; the rows (forward kinematics for the orientation) are
    // built in parallel again.
    let outcomes: Vec<_> = samples
        .iter()
        .zip(&solved)
        .map(|(s, sol)| tracker.select(s, sol))
        .collect();
    match exec {
        Exec::Sequential => (0..samples.len())
            .map(|k| Row::new(rig, &samples[k], &solved[k], &outcomes[k]))
            .collect(),
        Exec::Parallel => (0..samples.len())
            .into_par_iter()
            .with_min_len(64)
            .map(|k| Row::new(rig, &samples[k], &solved[k], &outcomes[k]))
            .collect(),
    }
}

/// Formats rows as CSV lines of `table`.
pub fn format_rows(rows: &[Row], table: Table, units: Units, exec: Exec) -> Vec<u8> {
    let one = |chunk: &[Row]| {
        let mut out = Vec::with_capacity(chunk.len() * 200);
        for r in chunk {
            trajectory::write_row(&mut out, table, units, r);
        }
        out
    };
    match exec {
        Exec::Sequential => one(rows),
        Exec::Parallel => rows.par_chunks(512).map(one).collect::<Vec<_>>().concat(),
    }
}
