//! No heap allocation per row in the steady state (issue 10): the library's path of
//! `ulmd run --threads 1` (solve a block, select it, format its rows into a reused
//! buffer) over a simulated log, with every allocation of this thread counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use ulmd::pipeline::{Exec, Selection, format_rows_to, solve_block_over};
use ulmd::rig::Rig;
use ulmd::select::smooth::DEFAULT_LAG_S;
use ulmd::select::{Start, Tracker, TrackerKind};
use ulmd::simulate::sweep;
use ulmd::table::Format;
use ulmd::trajectory::{Layout as RowLayout, Table, Units};

use crate::tracking_eval::{sampled, samples};

/// The system allocator, counting the allocations (and reallocations) of each thread:
/// the other tests of this binary run on their own threads and do not show in this
/// test's count.
struct Counting;

thread_local! {
    // A `const` initialiser of a type without `Drop`: the slot needs no lazy
    // initialisation and no destructor registration, so reading it from inside the
    // allocator never allocates.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: during thread teardown the slot may be gone; such allocations are not
    // this test's.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so
// `System`'s guarantees are this allocator's; counting touches only a thread-local
// `Cell`, which neither allocates nor unwinds.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract for `alloc` is `System::alloc`'s.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: `ptr` and `layout` came from this allocator, i.e. from `System`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` and `layout` came from this allocator, i.e. from `System`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// `run`'s block size.
const BLOCK: usize = ulmd::pipeline::DEFAULT_BLOCK;

/// Allowed per block once the tracker's window is full: the block's few vectors
/// (observations, rows), not one per row.
const STEADY_PER_BLOCK: u64 = 16;

#[test]
fn the_steady_state_allocates_per_block_not_per_row() {
    let rig = Rig::default();
    let blocks = 8;
    let rate_hz = 1000.0;
    let duration_s = (blocks * BLOCK) as f64 / rate_hz;
    let traj = sampled(&|t| sweep(t, duration_s), rate_hz, duration_s);
    let all = samples(&rig, &traj, 1.0, 10, &|_, _| {});
    assert!(all.len() >= blocks * BLOCK, "{}", all.len());
    for kind in [TrackerKind::Smooth, TrackerKind::Nearest] {
        // The blocks as the reader hands them over (their vectors are made before
        // counting).
        let mut input: Vec<_> = all.chunks(BLOCK).take(blocks).map(<[_]>::to_vec).collect();
        input.reverse();
        let tracker = Tracker::with(&rig, Start::Joints(traj[0].1), kind, DEFAULT_LAG_S);
        let mut selection = Selection::new(tracker);
        let layouts = [Format::Csv, Format::Jsonl].map(|f| RowLayout::new(Table::Combined, Units::default(), f));
        let mut text = Vec::new();
        let (mut rows_out, mut bytes_out) = (0, 0);
        let mut per_block = Vec::new();
        while let Some(block) = input.pop() {
            let before = allocations();
            // As `run` does: over the observations of a block selection is done with.
            let solved = solve_block_over(&rig, &block, Exec::Sequential, selection.take_spent());
            let rows = selection.push_block(&rig, solved, Exec::Sequential);
            for layout in &layouts {
                let _ = format_rows_to(&rows, layout, Exec::Sequential, &mut text, |b| {
                    bytes_out += b.len();
                    Ok::<(), std::convert::Infallible>(())
                });
            }
            rows_out += rows.len();
            drop(rows);
            per_block.push(allocations() - before);
        }
        // The smoother holds rows back for its lag, but the blocks kept coming: most rows
        // were decided and formatted.
        assert!(rows_out >= (blocks - 2) * BLOCK, "{kind:?}: {rows_out} rows");
        assert!(bytes_out > 100 * rows_out, "{kind:?}: {bytes_out} bytes");
        // The first blocks fill the smoother's window and grow the reused buffers.
        for (k, &n) in per_block.iter().enumerate().skip(2) {
            assert!(
                n <= STEADY_PER_BLOCK,
                "{kind:?}: block {k} made {n} allocations for {BLOCK} rows (all blocks: {per_block:?})"
            );
        }
    }
}
