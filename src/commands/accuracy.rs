//! `ulmd accuracy`: the wrist-point error each AU solver achieves on a rig, by a seeded
//! Monte Carlo over points in the arm's reach ([`crate::accuracy`]), as a Markdown table.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Result;

use super::usage;
use crate::accuracy::{ISSUE_CONDITIONS, METHODS, run_condition};
use crate::cli::AccuracyArgs;

/// Most points a cell may have: beyond it a run takes hours, not minutes.
const MAX_POINTS: usize = 10_000_000;

pub fn run(args: &AccuracyArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    if !(1..=MAX_POINTS).contains(&args.points) {
        usage!("--points must be from 1 to {MAX_POINTS}, found {}", args.points);
    }
    if !(args.noise_counts.is_finite() && (0.0..=1000.0).contains(&args.noise_counts)) {
        usage!("--noise-counts must be from 0 to 1000, found {}", args.noise_counts);
    }
    let total = ISSUE_CONDITIONS.len() * METHODS.len() * args.points;
    // A progress line on a terminal only, so that a redirected stderr stays clean.
    let show = std::io::stderr().is_terminal() && total >= 20_000;
    let done = AtomicUsize::new(0);
    let shown = AtomicUsize::new(0);
    let progress = || {
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        let pct = n * 100 / total;
        if show && pct > shown.load(Ordering::Relaxed) && shown.swap(pct, Ordering::Relaxed) < pct {
            let bar = "#".repeat(pct / 4);
            eprint!("\raccuracy [{bar:<25}] {pct:>3}%");
        }
    };
    let mut out = String::new();
    out += &format!(
        "ulmd accuracy: wrist-point error, mm, rms / 95th percentile, {} points a cell in the arm's reach, \
         σ = {} count{}, seed {}\n\n",
        args.points,
        args.noise_counts,
        if args.noise_counts == 1.0 { "" } else { "s" },
        args.seed
    );
    out += "| condition |";
    for m in METHODS {
        out += &format!(" {} |", m.label());
    }
    out += "\n|---|";
    out += &"---|".repeat(METHODS.len());
    out += "\n";
    let mut notes = Vec::new();
    for (k, c) in ISSUE_CONDITIONS.iter().enumerate() {
        let cells = run_condition(
            &rig,
            *c,
            &METHODS,
            args.points,
            args.noise_counts,
            args.seed.wrapping_add(k as u64),
            &progress,
        )
        .map_err(anyhow::Error::msg)?;
        out += &format!("| {} |", c.label());
        for (m, r) in METHODS.iter().zip(&cells) {
            out += &format!(" {:.2} / {:.2}", r.rms_m * 1000.0, r.p95_m * 1000.0);
            if r.fixed < r.points {
                out += &format!(
                    " ({:.1}% no fix)",
                    100.0 * (r.points - r.fixed) as f64 / r.points as f64
                );
            }
            out += " |";
            if m.solver == crate::rig::Solver::Robust {
                let mut note = format!(
                    "{}, {}: a wrist receiver rejected in {:.1}% of the rows",
                    c.label(),
                    m.label(),
                    r.rejected * 100.0
                );
                if let Some(named) = r.named {
                    note += &format!(", the planted one in {:.1}%", named * 100.0);
                }
                notes.push(note);
            }
        }
        out += "\n";
    }
    if show {
        eprintln!();
    }
    if !notes.is_empty() {
        out += "\n";
        for n in notes {
            out += &n;
            out += "\n";
        }
    }
    let mut stdout = std::io::stdout().lock();
    stdout.write_all(out.as_bytes())?;
    stdout.flush()?;
    Ok(())
}
