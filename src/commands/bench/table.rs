//! `ulmd bench`: a stage table like the paper's Table 8. A simulated log is run through
//! each step of `ulmd run` on its own, one thread, every sample, the step's inputs made
//! by the steps before it; each step is timed over the whole log several times and the
//! median taken. Then the whole `ulmd run` is timed as a child process on the same log
//! (written to a temporary file, output to /dev/null), on one thread and on all.

use std::hint::black_box;
use std::io::Write;
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::cli::BenchArgs;
use crate::commands::usage;
use crate::log::LogReader;
use crate::rig::Rig;
use crate::select::{self, Outcome, Tracker};
use crate::stages::{self, Sample, Solved};
use crate::table::Format;
use crate::trajectory::{Layout, Row, Table, Units};

/// Samples without `--rows`.
const DEFAULT_ROWS: usize = 200_000;
/// The simulated sample rate without `--rate-hz`.
const DEFAULT_RATE_HZ: f64 = 20_000.0;
/// Count noise of the simulated log, counts (σ).
const NOISE_COUNTS: f64 = 1.0;

/// The paper's Table 8 (§10.2): each stage's time on a T800 with its communications,
/// microseconds a sample. MU is one corner's unit (eight run side by side).
const PAPER_US: [(&str, f64); 5] = [
    ("MU", 103.32),
    ("AU", 117.72),
    ("IJU", 229.55),
    ("RU", 100.90),
    ("FJU", 64.10),
];

/// The paper's pipeline period: one sample every 0.230 ms (§10.2).
const PAPER_PERIOD_MS: f64 = 0.230;

pub fn run(args: &BenchArgs) -> Result<()> {
    let rows = args.rows.unwrap_or(DEFAULT_ROWS);
    let rate_hz = args.rate_hz.unwrap_or(DEFAULT_RATE_HZ);
    if !(1000..=100_000_000).contains(&rows) {
        usage!("--rows must be from 1000 to 100000000, found {rows}");
    }
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1e6) {
        usage!("--rate-hz must be from 0 to 1e6, found {rate_hz}");
    }
    if args.repeat == 0 {
        usage!("--repeat must be at least 1");
    }
    let mut rig = Rig::default();
    if let Some(solver) = args.solver {
        rig.sensor.solver = solver;
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    let (header, lines) = super::simulated_log(&rig, rows, rate_hz, NOISE_COUNTS)?;
    let mut log = header.into_bytes();
    for l in &lines {
        log.extend_from_slice(l.as_bytes());
    }
    drop(lines);

    let steps = time_steps(&rig, &log, args.repeat)?;
    let mut file = tempfile::Builder::new()
        .prefix(".ulmd-bench-")
        .suffix(".csv")
        .tempfile()
        .context("cannot create the temporary log")?;
    file.write_all(&log).context("cannot write the temporary log")?;
    file.flush()?;
    let mut counts = vec![1];
    if threads > 1 {
        counts.push(threads);
    }
    let mut whole = Vec::new();
    for &t in &counts {
        whole.push((t, time_run(file.path(), &rig, t, args.repeat)?));
    }
    crate::commands::print(report(&rig, rows, rate_hz, args.repeat, &steps, &whole).as_bytes())
}

/// Median of `repeat` timings of `work` over `n` samples, ns a sample.
fn ns_per_sample(repeat: usize, n: usize, mut work: impl FnMut()) -> f64 {
    let mut ns: Vec<f64> = (0..repeat)
        .map(|_| {
            let t0 = Instant::now();
            work();
            t0.elapsed().as_secs_f64() * 1e9 / n as f64
        })
        .collect();
    ns.sort_by(f64::total_cmp);
    ns[ns.len() / 2]
}

/// One step's name and its median ns a sample.
type Step = (&'static str, f64);

/// Each step of `run` on its own over the whole log, one thread.
fn time_steps(rig: &Rig, log: &[u8], repeat: usize) -> Result<Vec<Step>> {
    let mut steps = Vec::new();
    let parse = || -> Result<Vec<Sample>> {
        let mut reader = LogReader::new(log, "bench log".into(), rig, false)?;
        let mut samples = Vec::new();
        while reader.read_block(&mut samples, 4096)? > 0 {}
        Ok(samples)
    };
    let samples = parse()?;
    let n = samples.len();
    if n == 0 {
        bail!("the simulated log has no samples");
    }
    steps.push(("parse", ns_per_sample(repeat, n, || drop(black_box(parse())))));

    // Each stage as `stages::solve` runs it, MU → AU → IJU → RU → FJU, timed on its own
    // over the previous stage's outputs.
    let measured: Vec<_> = samples.iter().map(|s| stages::mu(rig, s)).collect();
    let averaged: Vec<_> = measured.iter().map(|m| stages::au(rig, m)).collect();
    let arms: Vec<_> = averaged.iter().map(|a| stages::iju(rig, a)).collect();
    let orientations: Vec<_> = (0..n).map(|k| stages::ru(rig, &averaged[k], &arms[k])).collect();
    let timed: [(&str, &dyn Fn(usize)); 5] = [
        // Counts → ranges (eqns 1–2) and the eight corners' triples (eqns 3–5).
        ("MU", &|k| _ = black_box(stages::mu(rig, black_box(&samples[k])))),
        // Eqn 7 and the solver's refinement.
        ("AU", &|k| _ = black_box(stages::au(rig, black_box(&measured[k])))),
        // θ1–θ3, four configurations (eqns 48–58).
        ("IJU", &|k| _ = black_box(stages::iju(rig, black_box(&averaged[k])))),
        // R_T6 per configuration from Q, P1 and the frozen-wrist point P2.
        ("RU", &|k| {
            _ = black_box(stages::ru(rig, black_box(&averaged[k]), &arms[k]))
        }),
        // θ4–θ6, both wrist configurations (eqns 60–73).
        ("FJU", &|k| {
            _ = black_box(stages::fju(black_box(&arms[k]), &orientations[k]))
        }),
    ];
    for (name, work) in timed {
        steps.push((name, ns_per_sample(repeat, n, || (0..n).for_each(work))));
    }

    let solved: Vec<Solved> = measured
        .into_iter()
        .enumerate()
        .map(|(k, m)| Solved {
            sound_speed_mps: m.sound_speed_mps,
            wrist_ranges: m.wrist_ranges,
            tool_ranges: m.tool_ranges,
            corners: m.corners,
            averaged: averaged[k],
            arm: arms[k].map(|r| r.map(|(arms, _)| arms)),
            orientations: orientations[k],
            wrists: stages::fju(&arms[k], &orientations[k]),
        })
        .collect();

    // Selection: the candidates of each sample and the tracker, in sample order.
    let select = || {
        let mut tracker = Tracker::new(rig, select::Start::default());
        let mut outcomes = Vec::with_capacity(n);
        for (s, sol) in samples.iter().zip(&solved) {
            tracker.push(&select::observe(rig, s, sol), &mut outcomes);
        }
        tracker.finish(&mut outcomes);
        outcomes
    };
    steps.push(("selection", ns_per_sample(repeat, n, || drop(black_box(select())))));
    let outcomes: Vec<Outcome> = select();

    // Format: the row (with forward kinematics for the orientation) and its CSV line.
    let layout = Layout::new(Table::Combined, Units::default(), Format::Csv);
    let mut out = Vec::with_capacity(1 << 20);
    steps.push((
        "format",
        ns_per_sample(repeat, n, || {
            for ((s, sol), o) in samples.iter().zip(&solved).zip(&outcomes) {
                let row = Row::new(rig, s, sol, o);
                layout.row(&mut out, &row);
                if out.len() > 1 << 20 {
                    black_box(&out);
                    out.clear();
                }
            }
        }),
    ));
    Ok(steps)
}

/// `ulmd run` as a child on `path`, output to /dev/null: the median rows a second.
fn time_run(path: &std::path::Path, rig: &Rig, threads: usize, repeat: usize) -> Result<(f64, f64)> {
    let exe = std::env::current_exe().context("cannot find the ulmd executable")?;
    let rows = std::fs::read(path)?
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        .saturating_sub(1);
    let mut secs = Vec::new();
    for _ in 0..repeat {
        let t0 = Instant::now();
        let status = Command::new(&exe)
            .args(["run", "-q", "--solver", rig.sensor.solver.as_str(), "--threads"])
            .arg(threads.to_string())
            .arg(path)
            .args(["-o", "/dev/null"])
            .stdin(Stdio::null())
            .status()
            .context("cannot start ulmd run")?;
        if !status.success() {
            bail!("ulmd run failed: {status}");
        }
        secs.push(t0.elapsed().as_secs_f64());
    }
    secs.sort_by(f64::total_cmp);
    let (median, spread) = (secs[secs.len() / 2], secs[secs.len() - 1] - secs[0]);
    Ok((rows as f64 / median, spread / median))
}

/// The table and the throughput lines.
fn report(
    rig: &Rig,
    rows: usize,
    rate_hz: f64,
    repeat: usize,
    steps: &[Step],
    whole: &[(usize, (f64, f64))],
) -> String {
    let mut s = format!(
        "ulmd bench: {rows} samples of the sweep demo at {rate_hz} Hz, σ = {NOISE_COUNTS} count of noise; \
         solver {}, tracker smooth (lag 1 s); medians of {repeat} runs, one thread\n\n",
        rig.sensor.solver.as_str()
    );
    s.push_str("| step      | this machine, ns a sample | paper (T800), µs a sample |\n");
    s.push_str("|-----------|--------------------------:|--------------------------:|\n");
    let mut total = 0.0;
    for (name, ns) in steps {
        total += ns;
        let paper = PAPER_US
            .iter()
            .find(|(p, _)| p == name)
            .map_or("—".to_string(), |(_, us)| format!("{us:.2}"));
        s.push_str(&format!("| {name:<9} | {ns:>25.0} | {paper:>25} |\n"));
    }
    s.push_str(&format!(
        "| total     | {total:>25.0} | {:>25} |\n",
        format!("period {:.0}", PAPER_PERIOD_MS * 1000.0)
    ));
    s.push_str(
        "\nMU here is all eight corners and both arrays (the paper: one corner's unit, eight side by side); \
         the paper's period is its slowest stage, the five stages pipelined on 12 T800s.\n\n",
    );
    for (threads, (rows_per_s, spread)) in whole {
        s.push_str(&format!(
            "ulmd run, {threads} thread{}: {:.0} rows/s ({:.0} ns a row; spread {:.0}% of the median)\n",
            if *threads == 1 { "" } else { "s" },
            rows_per_s,
            1e9 / rows_per_s,
            spread * 100.0
        ));
    }
    s.push_str(&format!(
        "the paper: one sample every {PAPER_PERIOD_MS} ms, {:.0} samples/s\n",
        1.0 / (PAPER_PERIOD_MS * 1e-3)
    ));
    s
}
