//! Running the stages over blocks of samples: the sequential reference path and the
//! parallel one (rayon standing in for the paper's transputer network) over the same pure
//! per-sample function, then the one sequential step, selection, which streams: each
//! sample goes in as it comes, each row comes out as soon as its selection is decided.
//! Decisions depend only on the sequence of samples, so the output is byte-identical for
//! any thread count and block size.

use std::collections::VecDeque;

use rayon::prelude::*;

use crate::rig::Rig;
use crate::select::{self, Observation, Outcome, Tracker};
use crate::stages::{self, Sample};
use crate::trajectory::{Layout, Measured, Row};

/// How a block is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exec {
    /// One sample after another on this thread: the reference.
    Sequential,
    /// Samples spread over the rayon pool.
    Parallel,
}

/// The default number of samples per block: enough to keep every core busy (a block is
/// a few milliseconds of work, the pool's overhead microseconds; each block ends on a
/// barrier where a core may wait for the other's last task, so fewer blocks waste less:
/// on two threads 4096 ran 5.5% faster than 2048 with `--solver paper`, 3.3% with the
/// default solver), few enough that memory stays bounded whatever the log size (peak RSS
/// at 10 M rows 42 MiB at 4096, 36 at 2048, since selection hands its spent observation
/// blocks back to be written over). `run` holds up to about five blocks (two queued by
/// the reader, one solving, one selecting and writing), plus the samples waiting for the
/// smoother's lag.
pub const DEFAULT_BLOCK: usize = 4096;

/// A block of samples whose five stages have run but whose joints are not yet selected:
/// what selection needs of each sample ([`select::observe`]) and what its row takes from
/// the stages ([`Measured`]). The stages' whole output is not kept.
#[derive(Debug)]
pub struct SolvedBlock {
    pub observations: Vec<Observation>,
    pub measured: Vec<Measured>,
}

impl SolvedBlock {
    pub fn len(&self) -> usize {
        self.measured.len()
    }

    pub fn is_empty(&self) -> bool {
        self.measured.is_empty()
    }
}

/// MU → AU → IJU → RU → FJU and the candidates for every sample of a block (pure: any
/// order, any thread).
pub fn solve_block(rig: &Rig, samples: &[Sample], exec: Exec) -> SolvedBlock {
    solve_block_over(rig, samples, exec, Vec::new())
}

/// [`solve_block`], the observations written over those of `spent` (a block selection no
/// longer needs, [`Selection::take_spent`]): its memory reused, not a new block's
/// allocated, filled with defaults and its pages first touched, a block at a time.
pub fn solve_block_over(rig: &Rig, samples: &[Sample], exec: Exec, spent: Vec<Observation>) -> SolvedBlock {
    // Each observation is written where it is kept, on both paths (one returned and
    // unzipped is copied twice on the way, some 740 bytes), over what the slot held
    // (`observe_into` writes every field a reader reads): the spent block's, then one
    // default copied into each slot past them.
    let mut observations = spent;
    observations.truncate(samples.len());
    observations.resize(samples.len(), Observation::default());
    // One sample's stages solved in place, the same place for a thread's samples.
    let one = |solved: &mut stages::Solved, (s, obs): (&Sample, &mut Observation)| {
        stages::solve_into(rig, s, solved);
        select::observe_into(rig, s, solved, obs);
        Measured::new(rig, s, solved, &obs.reliability)
    };
    let measured = match exec {
        Exec::Sequential => {
            let mut solved = stages::Solved::default();
            samples
                .iter()
                .zip(&mut observations)
                .map(|pair| one(&mut solved, pair))
                .collect()
        }
        Exec::Parallel => samples
            .par_iter()
            .zip(observations.par_iter_mut())
            .with_min_len(64)
            .map_init(stages::Solved::default, one)
            .collect(),
    };
    SolvedBlock { observations, measured }
}

/// Selection over one log: solved blocks in, decided rows out, in sample order. The
/// samples whose selection waits for later ones are held here (bounded by the tracker's
/// lag).
#[derive(Debug)]
pub struct Selection {
    tracker: Tracker,
    /// The measured parts of the samples not yet made into rows: the blocks' vectors as
    /// they came (not moved into one queue), the first `done` of the front one already
    /// made into rows.
    waiting: VecDeque<Vec<Measured>>,
    done: usize,
    outcomes: Vec<Outcome>,
    /// A block of observations the tracker no longer needs.
    spent: Option<Vec<Observation>>,
}

impl Selection {
    pub fn new(tracker: Tracker) -> Selection {
        Selection {
            tracker,
            waiting: VecDeque::new(),
            done: 0,
            outcomes: Vec::new(),
            spent: None,
        }
    }

    /// Feeds a block to the tracker; returns the rows decided so far (possibly from
    /// earlier blocks, possibly none).
    pub fn push_block(&mut self, rig: &Rig, block: SolvedBlock, exec: Exec) -> Vec<Row> {
        let SolvedBlock { observations, measured } = block;
        if !measured.is_empty() {
            self.waiting.push_back(measured);
        }
        if let Some(spent) = self.tracker.push_block(observations, &mut self.outcomes) {
            self.spent = Some(spent);
        }
        self.rows(rig, exec)
    }

    /// A block of observations selection no longer needs (empty if none): its memory, for
    /// [`solve_block_over`].
    pub fn take_spent(&mut self) -> Vec<Observation> {
        self.spent.take().unwrap_or_default()
    }

    /// Decides the rest of the log; returns its rows.
    pub fn finish(&mut self, rig: &Rig, exec: Exec) -> Vec<Row> {
        self.tracker.finish(&mut self.outcomes);
        self.rows(rig, exec)
    }

    /// The rows of the decided outcomes (forward kinematics for the orientation), which
    /// are independent again.
    fn rows(&mut self, rig: &Rig, exec: Exec) -> Vec<Row> {
        let mut rows = Vec::with_capacity(self.outcomes.len());
        let mut outcomes = &self.outcomes[..];
        while let Some(block) = self.waiting.front() {
            let measured = &block[self.done..];
            let n = measured.len().min(outcomes.len());
            if n == 0 {
                break;
            }
            push_rows(&mut rows, rig, &measured[..n], &outcomes[..n], exec);
            outcomes = &outcomes[n..];
            self.done += n;
            if self.done == block.len() {
                self.waiting.pop_front();
                self.done = 0;
            }
        }
        self.outcomes.drain(..rows.len());
        rows
    }
}

/// Appends the rows of decided samples (forward kinematics for the orientation),
/// independent again, to `rows`.
fn push_rows(rows: &mut Vec<Row>, rig: &Rig, measured: &[Measured], outcomes: &[Outcome], exec: Exec) {
    let row = |(m, o): (&Measured, &Outcome)| m.select(rig, o);
    match exec {
        Exec::Sequential => rows.extend(measured.iter().zip(outcomes).map(row)),
        Exec::Parallel => rows.par_extend(measured.par_iter().zip(outcomes).with_min_len(64).map(row)),
    }
}

/// Solves and selects a whole log's samples (in one block) with `tracker`.
pub fn process_log(rig: &Rig, samples: &[Sample], tracker: Tracker, exec: Exec) -> Vec<Row> {
    let mut sel = Selection::new(tracker);
    let mut rows = sel.push_block(rig, solve_block(rig, samples, exec), exec);
    rows.extend(sel.finish(rig, exec));
    rows
}

/// Formats rows as lines of a table laid out by `layout`.
pub fn format_rows(rows: &[Row], layout: &Layout, exec: Exec) -> Vec<u8> {
    let mut out = Vec::new();
    let _ = format_rows_to(rows, layout, exec, &mut Vec::new(), |b| {
        out.extend_from_slice(b);
        Ok::<(), std::convert::Infallible>(())
    });
    out
}

/// Formats rows as lines of a table laid out by `layout`, handing the bytes to `put` in
/// order: the sequential path in one piece formatted into `buf` (kept for the next
/// block), the parallel one a chunk of rows at a time, so the block is never copied
/// whole.
pub fn format_rows_to<E>(
    rows: &[Row],
    layout: &Layout,
    exec: Exec,
    buf: &mut Vec<u8>,
    mut put: impl FnMut(&[u8]) -> Result<(), E>,
) -> Result<(), E> {
    let one = |chunk: &[Row], out: &mut Vec<u8>| {
        out.reserve(chunk.len() * 256);
        layout.rows(out, chunk);
    };
    match exec {
        Exec::Sequential => {
            buf.clear();
            one(rows, buf);
            put(buf)
        }
        Exec::Parallel => {
            let chunks: Vec<Vec<u8>> = rows
                .par_chunks(512)
                .map(|c| {
                    let mut out = Vec::new();
                    one(c, &mut out);
                    out
                })
                .collect();
            chunks.iter().try_for_each(|c| put(c))
        }
    }
}
