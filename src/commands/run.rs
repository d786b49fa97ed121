//! `ulmd run`: count logs → trajectories, streaming in blocks; with `--out-dir`, a batch
//! of logs, one output each, solved in parallel.
//!
//! Rows leave as soon as they are decided: reading stops where the input would block (a
//! slow pipe), that block is solved at once and the outputs are flushed. On a file the
//! input never blocks, so the blocks, the bytes and the throughput are those of a batch.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use anyhow::{Result, anyhow};
use rayon::prelude::*;

use super::{say, usage};
use crate::cli::{FailOn, RunArgs};
use crate::error::InputError;
use crate::input::Source;
use crate::log;
use crate::output::{self, Guard, Output};
use crate::pipeline::{Exec, Selection, format_rows_to, solve_block_over};
use crate::rig::Rig;
use crate::select::{Start, Tracker};
use crate::stages::Sample;
use crate::table::Format;
use crate::trajectory::{FLAG_NAMES, Layout, Row, Status, Table, Units};

/// What every log of a run shares.
struct Job<'a> {
    args: &'a RunArgs,
    rig: Rig,
    start: Start,
    units: Units,
    format: Format,
    exec: Exec,
}

pub fn run(args: &RunArgs) -> Result<()> {
    let t0 = Instant::now();
    let mut rig = super::load_rig(&args.rig)?;
    if let Some(d) = args.delimiter {
        rig.log.delimiter = d;
    }
    if let Some(solver) = args.solver {
        rig.sensor.solver = solver;
    }
    rig.sensor.fit_sound_speed |= args.fit_sound_speed;
    let start = match args.start_joints {
        Some(j) => Start::Joints(j.map(f64::to_radians)),
        None => Start::Configuration(args.start),
    };
    let logs: Vec<Source> = if args.logs.is_empty() {
        vec![Source::Stdin]
    } else {
        args.logs.iter().map(Source::from_arg).collect()
    };
    if logs.iter().filter(|l| **l == Source::Stdin).count() > 1 {
        usage!("stdin (-) can be read only once");
    }
    let exec = if args.threads == Some(1) {
        Exec::Sequential
    } else {
        Exec::Parallel
    };
    let job = Job {
        args,
        rig,
        start,
        units: args.units.units(),
        format: args.format.into(),
        exec,
    };
    let pool = match args.threads {
        Some(n) if n > 1 => Some(rayon::ThreadPoolBuilder::new().num_threads(usize::from(n)).build()?),
        _ => None,
    };
    let go = || match &args.out_dir {
        Some(dir) => batch(&job, &logs, dir, t0),
        None => single(&job, &logs, t0),
    };
    match &pool {
        Some(p) => p.install(go),
        None => go(),
    }
}

/// The logs one after another under one header, into stdout or the named outputs.
fn single(job: &Job, logs: &[Source], t0: Instant) -> Result<()> {
    let args = job.args;
    let to_stdout = args.output.is_none() && args.cartesian.is_none() && args.joints.is_none();
    let requested: Vec<(Table, PathBuf)> = [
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
    for l in logs {
        guard.input(l);
    }
    if let Some(r) = &args.rig.rig {
        guard.input(&Source::from_arg(r));
    }
    for (_, p) in &requested {
        guard.output(p);
    }
    guard.check()?;
    let mut sinks: Vec<(Layout, Output)> = Vec::new();
    for (table, p) in &requested {
        sinks.push((Layout::new(*table, job.units, job.format), Output::create(p)?));
    }
    let mut counts = Counts::default();
    let progress = Progress::new(args.quiet);
    let mut solve_all = || -> Result<()> {
        for (k, source) in logs.iter().enumerate() {
            let reader = log::open(source, &job.rig, args.no_header)?;
            // The header once the first log has opened, so a missing log writes nothing.
            if k == 0 {
                for (layout, out) in &mut sinks {
                    let mut h = Vec::new();
                    layout.header(&mut h);
                    out.put(&h)?;
                }
            }
            progress.start(reader.input_len());
            solve_log(job, reader, &mut sinks, &mut counts, &progress)?;
        }
        Ok(())
    };
    let solved = solve_all();
    progress.done();
    match solved {
        Err(e) if e.is::<ReaderGone>() => return Ok(()),
        Err(e) => return Err(e),
        Ok(()) => {}
    }
    for (_, out) in sinks {
        out.finish()?;
    }
    if !args.quiet {
        say(&format!("ulmd: {}\n", counts.summary(t0.elapsed().as_secs_f64())));
    }
    fail_on(args.fail_on, &counts)
}

/// One output per log in `dir` (the log's name, without `.gz`), the logs in parallel; a
/// log that fails is named and loses none of the others' outputs.
fn batch(job: &Job, logs: &[Source], dir: &Path, t0: Instant) -> Result<()> {
    let args = job.args;
    let mut outs = Vec::with_capacity(logs.len());
    for l in logs {
        let Source::File(p) = l else {
            usage!("--out-dir writes one output per log file; stdin (-) has no name");
        };
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let name = name.strip_suffix(".gz").unwrap_or(&name).to_string();
        if name.is_empty() {
            usage!("{} has no file name for its output", p.display());
        }
        let out = dir.join(name);
        if let Some(k) = outs.iter().position(|o| *o == out) {
            usage!(
                "{} and {} would both write {}: give logs with different names",
                logs[k].name(),
                l.name(),
                out.display()
            );
        }
        outs.push(out);
    }
    std::fs::create_dir_all(dir).map_err(|e| anyhow!("cannot create {}: {e}", dir.display()))?;
    let mut guard = Guard::new();
    for l in logs {
        guard.input(l);
    }
    if let Some(r) = &args.rig.rig {
        guard.input(&Source::from_arg(r));
    }
    for o in &outs {
        guard.output(o);
    }
    guard.check()?;
    // Files in parallel, each on one thread: the reference path, byte for byte the same
    // as a run of the log alone.
    let one_job = Job {
        args,
        rig: job.rig.clone(),
        start: job.start,
        units: job.units,
        format: job.format,
        exec: if logs.len() == 1 { job.exec } else { Exec::Sequential },
    };
    let progress = Progress::new(true);
    let results: Vec<Result<Counts>> = logs
        .par_iter()
        .zip(&outs)
        .with_max_len(1)
        .map(|(source, out)| {
            let reader = log::open(source, &one_job.rig, args.no_header)?;
            let layout = Layout::new(Table::Combined, one_job.units, one_job.format);
            let mut h = Vec::new();
            layout.header(&mut h);
            let mut sinks = vec![(layout, Output::create(out)?)];
            sinks[0].1.put(&h)?;
            let mut counts = Counts::default();
            solve_log(&one_job, reader, &mut sinks, &mut counts, &progress)?;
            for (_, o) in sinks {
                o.finish()?;
            }
            Ok(counts)
        })
        .collect();
    let mut total = Counts::default();
    let mut failed = 0;
    for ((source, out), result) in logs.iter().zip(&outs).zip(results) {
        match result {
            Ok(c) => {
                if !args.quiet {
                    say(&format!(
                        "ulmd: {} → {}: {}\n",
                        source.name(),
                        out.display(),
                        c.counts()
                    ));
                }
                total.merge(&c);
            }
            Err(e) => {
                failed += 1;
                say(&format!("ulmd: error: {e:#}\n"));
            }
        }
    }
    if !args.quiet {
        say(&format!(
            "ulmd: {} logs: {}\n",
            logs.len() - failed,
            total.summary(t0.elapsed().as_secs_f64())
        ));
    }
    if failed > 0 {
        return Err(anyhow!(
            "{failed} of {} logs failed; the others' outputs are complete",
            logs.len()
        ));
    }
    fail_on(args.fail_on, &total)
}

/// Exit 1 (after the outputs are whole) when a row has the status asked about, or worse.
fn fail_on(level: Option<FailOn>, c: &Counts) -> Result<()> {
    let bad = match level {
        None => 0,
        Some(FailOn::Flagged) => c.flagged + c.no_fix,
        Some(FailOn::NoFix) => c.no_fix,
    };
    if bad > 0 {
        let what = match level {
            Some(FailOn::NoFix) => "no_fix",
            _ => "flagged",
        };
        return Err(anyhow!(
            "--fail-on {what}: {} of {} rows flagged, {} no_fix",
            c.flagged,
            c.rows,
            c.no_fix
        ));
    }
    Ok(())
}

/// Blocks smaller than this are solved on the calling thread.
const SMALL_BLOCK: usize = 64;

/// Small blocks (a live pipe's few rows) run on the calling thread: handing them to the
/// pool and waiting for it would cost more than the work. Either gives the same rows.
fn exec_for(n: usize, exec: Exec) -> Exec {
    if n < SMALL_BLOCK { Exec::Sequential } else { exec }
}

/// A block read, or where reading failed.
enum Msg {
    /// Samples, whether reading stopped because the input would block, and the bytes
    /// read so far.
    Block(Vec<Sample>, bool, u64),
    Failed(InputError),
}

/// Solves one log into the sinks: parse → MU…FJU → selection → format → write.
fn solve_log(
    job: &Job,
    mut reader: log::LogReader<crate::input::Stream>,
    sinks: &mut [(Layout, Output)],
    counts: &mut Counts,
    progress: &Progress,
) -> Result<()> {
    let (rig, exec, block) = (&job.rig, job.exec, job.args.block_size);
    let mut selection = Selection::new(Tracker::with(rig, job.start, job.args.tracker, job.args.lag));
    // Writes decided rows, formatted by `exec`; `live`: hand them on now.
    let mut text = Vec::new();
    let mut emit = |rows: Vec<Row>, live: bool, exec: Exec| -> Result<()> {
        counts.add(&rows);
        progress.rows(counts.rows);
        for (layout, out) in sinks.iter_mut().filter(|(_, o)| o.alive()) {
            format_rows_to(&rows, layout, exec_for(rows.len(), exec), &mut text, |b| out.put(b))?;
            if live {
                out.flush()?;
            }
        }
        // stdout's reader went away and nothing else is written: stop quietly.
        if sinks.iter().all(|(_, o)| !o.alive()) {
            return Err(ReaderGone.into());
        }
        Ok(())
    };
    match exec {
        Exec::Sequential => {
            let mut samples = Vec::with_capacity(block);
            loop {
                match reader.read_available(&mut samples, block) {
                    Ok((0, _)) => break,
                    Ok((_, idle)) => {
                        // The buffer is kept (cleared) for the next block, not regrown.
                        let solved = solve_block_over(rig, &samples, exec, selection.take_spent());
                        samples.clear();
                        emit(selection.push_block(rig, solved, exec), idle, exec)?;
                    }
                    // The rows before a bad line are still written, then the error.
                    Err(e) => {
                        let solved = solve_block_over(rig, &samples, exec, selection.take_spent());
                        emit(selection.push_block(rig, solved, exec), false, exec)?;
                        emit(selection.finish(rig, exec), true, exec)?;
                        return Err(e.into());
                    }
                }
                progress.bytes(reader.bytes_read());
            }
        }
        Exec::Parallel => {
            // Parsing runs on its own thread, a block or two ahead of the solver.
            let (tx, rx) = mpsc::sync_channel::<Msg>(2);
            std::thread::spawn(move || {
                loop {
                    let mut samples = Vec::with_capacity(block);
                    let result = reader.read_available(&mut samples, block);
                    let idle = matches!(result, Ok((_, true)));
                    // The rows before a bad line go first, then the error.
                    let bytes = reader.bytes_read();
                    if !samples.is_empty() && tx.send(Msg::Block(samples, idle, bytes)).is_err() {
                        break;
                    }
                    match result {
                        Ok((0, _)) => break,
                        Ok(_) => {}
                        Err(e) => {
                            let _ = tx.send(Msg::Failed(e));
                            break;
                        }
                    }
                }
            });
            // A two-stage pipeline: block k+1 is solved while block k is selected and
            // written, so the sequential selection does not leave cores idle. The writing
            // half runs on one thread (selection, rows and text; on two cores it costs
            // about what solving does), the solving half on the rest of the pool: handing
            // the writer's small steps to the pool woke idle threads some fifty times a
            // block. A block cut short because the input would block is not held back for
            // the next one.
            let mut pending = None;
            for msg in rx {
                let (samples, idle) = match msg {
                    Msg::Block(s, idle, bytes) => {
                        progress.bytes(bytes);
                        (s, idle)
                    }
                    Msg::Failed(e) => {
                        // What was solved before the bad line is still written.
                        if let Some(p) = pending.take() {
                            emit(selection.push_block(rig, p, exec), false, exec)?;
                        }
                        emit(selection.finish(rig, exec), true, exec)?;
                        return Err(e.into());
                    }
                };
                let prev = pending.take();
                // A few samples of a live pipe are solved here and now: waking the pool
                // would cost more than the work.
                let next = if samples.len() < SMALL_BLOCK {
                    if let Some(p) = prev {
                        emit(selection.push_block(rig, p, exec), false, exec)?;
                    }
                    solve_block_over(rig, &samples, Exec::Sequential, selection.take_spent())
                } else {
                    // The block the writer frees now goes to the one after.
                    let spent = selection.take_spent();
                    let (next, written) = rayon::join(
                        move || solve_block_over(rig, &samples, exec, spent),
                        || {
                            prev.map_or(Ok(()), |p| {
                                emit(selection.push_block(rig, p, Exec::Sequential), false, Exec::Sequential)
                            })
                        },
                    );
                    written?;
                    next
                };
                if idle {
                    let ex = exec_for(next.len(), exec);
                    emit(selection.push_block(rig, next, ex), true, ex)?;
                } else {
                    pending = Some(next);
                }
            }
            if let Some(p) = pending {
                emit(selection.push_block(rig, p, exec), false, exec)?;
            }
        }
    }
    emit(selection.finish(rig, exec), true, exec)
}

/// The only output was stdout and its reader went away: not a failure.
#[derive(Debug, thiserror::Error)]
#[error("stdout closed")]
struct ReaderGone;

/// Rows by status and flag.
#[derive(Debug, Clone, Default)]
struct Counts {
    rows: u64,
    ok: u64,
    flagged: u64,
    no_fix: u64,
    flags: [u64; FLAG_NAMES.len()],
}

impl Counts {
    fn add(&mut self, rows: &[Row]) {
        for r in rows {
            self.rows += 1;
            match r.status {
                Status::Ok => self.ok += 1,
                Status::Flagged => self.flagged += 1,
                Status::NoFix => self.no_fix += 1,
            }
            for k in r.flags.indices() {
                self.flags[k] += 1;
            }
        }
    }

    fn merge(&mut self, other: &Counts) {
        self.rows += other.rows;
        self.ok += other.ok;
        self.flagged += other.flagged;
        self.no_fix += other.no_fix;
        for (a, b) in self.flags.iter_mut().zip(other.flags) {
            *a += b;
        }
    }

    /// `N rows: a ok, b flagged, c no_fix; flags: x n, y m` (the three most frequent,
    /// leaving out theta6_assumed, which every row without an encoder has).
    fn counts(&self) -> String {
        let mut s = format!(
            "{} rows: {} ok, {} flagged, {} no_fix",
            self.rows, self.ok, self.flagged, self.no_fix
        );
        let mut frequent: Vec<(u64, &str)> = self
            .flags
            .iter()
            .zip(FLAG_NAMES)
            .filter(|(n, name)| **n > 0 && *name != "theta6_assumed")
            .map(|(n, name)| (*n, name))
            .collect();
        frequent.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(b.1)));
        if !frequent.is_empty() {
            let list: Vec<String> = frequent.iter().take(3).map(|(n, f)| format!("{f} {n}")).collect();
            s += &format!("; flags: {}", list.join(", "));
        }
        s
    }

    fn summary(&self, elapsed_s: f64) -> String {
        let rate = if elapsed_s > 0.0 {
            self.rows as f64 / elapsed_s
        } else {
            0.0
        };
        format!("{}; {elapsed_s:.2} s, {} rows/s", self.counts(), si(rate))
    }
}

/// 1234567 → "1.23M".
fn si(x: f64) -> String {
    if x >= 1e6 {
        format!("{:.2}M", x / 1e6)
    } else if x >= 1e3 {
        format!("{:.1}k", x / 1e3)
    } else {
        format!("{x:.0}")
    }
}

/// A progress bar on stderr, only when stderr is a terminal (and not `--quiet`).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    t0: Instant,
}

impl Progress {
    fn new(quiet: bool) -> Progress {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::hidden();
            b.set_draw_target(indicatif::ProgressDrawTarget::stderr_with_hz(4));
            b
        });
        Progress {
            bar,
            t0: Instant::now(),
        }
    }

    /// A new log: a bar with a percentage when its length is known, else a spinner.
    fn start(&self, len: Option<u64>) {
        let Some(b) = &self.bar else { return };
        let style = match len {
            Some(n) => {
                b.set_length(n);
                indicatif::ProgressStyle::with_template("{bar:30} {percent:>3}% {msg}")
            }
            None => indicatif::ProgressStyle::with_template("{spinner} {msg}"),
        };
        if let Ok(s) = style {
            b.set_style(s);
        }
        b.set_position(0);
    }

    fn bytes(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.set_position(n);
        }
    }

    fn rows(&self, n: u64) {
        if let Some(b) = &self.bar {
            let t = self.t0.elapsed().as_secs_f64();
            b.set_message(format!(
                "{n} rows, {} rows/s",
                si(if t > 0.0 { n as f64 / t } else { 0.0 })
            ));
        }
    }

    fn done(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
