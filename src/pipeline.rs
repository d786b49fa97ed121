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

/// The default number of samples per block: enough to keep every core busy, few enough
/// that memory stays bounded whatever the log size. `run` holds up to about five blocks
/// (two queued by the reader, one solving, one selecting and writing), some 40 MB.
pub const DEFAULT_BLOCK: usize = 4096;

/// A block of samples whose five stages have run but whose joints are not yet selected.
#[derive(Debug)]
pub struct SolvedBlock {
    pub samples: Vec<Sample>,
    pub solved: Vec<stages::Solved>,
}

/// MU → AU → IJU → RU → FJU for every sample of a block (pure: any order, any thread).
pub fn solve_block(rig: &Rig, samples: Vec<Sample>, exec: Exec) -> SolvedBlock {
    let solved = match exec {
        Exec::Sequential => samples.iter().map(|s| stages::solve(rig, s)).collect(),
        Exec::Parallel => samples
            .par_iter()
            .with_min_len(64)
            .map(|s| stages::solve(rig, s))
            .collect(),
    };
    SolvedBlock { samples, solved }
}

/// The one sequential step, in sample order, then the rows (forward kinematics for the
/// orientation), which are independent again.
pub fn select_block(rig: &Rig, block: &SolvedBlock, tracker: &mut Tracker, exec: Exec) -> Vec<Row> {
    let (samples, solved) = (&block.samples, &block.solved);
    let outcomes: Vec<_> = samples
        .iter()
        .zip(solved)
        .map(|(s, sol)| tracker.select(s, sol))
        .collect();
    let row = |k: usize| Row::new(rig, &samples[k], &solved[k], &outcomes[k]);
    match exec {
        Exec::Sequential => (0..samples.len()).map(row).collect(),
        Exec::Parallel => (0..samples.len()).into_par_iter().with_min_len(64).map(row).collect(),
    }
}

/// Selection over one log: solved blocks in, decided rows out, in sample order.
#[derive(Debug)]
pub struct Selection {
    tracker: Tracker,
}

impl Selection {
    pub fn new(tracker: Tracker) -> Selection {
        Selection { tracker }
    }

    /// Feeds a block to the tracker; returns the rows decided so far.
    pub fn push_block(&mut self, rig: &Rig, block: SolvedBlock, exec: Exec) -> Vec<Row> {
        select_block(rig, &block, &mut self.tracker, exec)
    }

    /// Decides the rest of the log; returns its rows.
    pub fn finish(&mut self, _rig: &Rig, _exec: Exec) -> Vec<Row> {
        Vec::new()
    }
}

/// Solves a block of samples and selects their joints, in order.
pub fn process_block(rig: &Rig, samples: &[Sample], tracker: &mut Tracker, exec: Exec) -> Vec<Row> {
    select_block(rig, &solve_block(rig, samples.to_vec(), exec), tracker, exec)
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
