//! `ulmd bench --live`: the latency of a live pipe — a
//! feeder writes a simulated log into `ulmd run` row by row at a fixed rate, a reader
//! timestamps each output row as it arrives; the latency of a row is the time from its
//! last byte entering `run`'s stdin to its output row leaving `run`'s stdout.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use crate::cli::BenchArgs;
use crate::commands::usage;
use crate::rig::Rig;

/// Rows fed without `--rows`.
const DEFAULT_ROWS: usize = 2000;
/// Feed rate without `--rate-hz`.
const DEFAULT_RATE_HZ: f64 = 1000.0;

/// Latency percentiles, microseconds, of a sorted sample.
fn percentile(sorted_us: &[f64], p: f64) -> f64 {
    let k = ((sorted_us.len() - 1) as f64 * p).round() as usize;
    sorted_us[k]
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let rate_hz = args.rate_hz.unwrap_or(DEFAULT_RATE_HZ);
    let rows = args.rows.unwrap_or(DEFAULT_ROWS);
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1e6) {
        usage!("--rate-hz must be from 0 to 1e6, found {rate_hz}");
    }
    if rows < 2 {
        usage!("--rows must be at least 2");
    }
    // The log: the sweep demo at the feed rate, with a little count noise.
    let (header, lines) = super::simulated_log(&Rig::default(), rows, rate_hz, 0.5)?;
    let exe = std::env::current_exe().context("cannot find the ulmd executable")?;
    let mut cmd = Command::new(exe);
    cmd.arg("run").args(&args.run_args);
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("cannot start ulmd run")?;
    let mut stdin = child.stdin.take().context("no stdin")?;
    let stdout = child.stdout.take().context("no stdout")?;
    let n = lines.len();
    let reader = std::thread::spawn(move || -> Vec<Instant> {
        let mut r = BufReader::new(stdout);
        let mut got = Vec::with_capacity(n);
        let mut line = String::new();
        // The header first.
        let _ = r.read_line(&mut line);
        loop {
            line.clear();
            match r.read_line(&mut line) {
                Ok(0) | Err(_) => break,
                Ok(_) => got.push(Instant::now()),
            }
        }
        got
    });
    stdin.write_all(header.as_bytes())?;
    stdin.flush()?;
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let t0 = Instant::now() + Duration::from_millis(50);
    let mut sent = Vec::with_capacity(n);
    for (k, line) in lines.iter().enumerate() {
        let due = t0 + period.mul_f64(k as f64);
        // Sleep most of the way, spin the rest: a 1 kHz feed needs better than a
        // scheduler tick.
        loop {
            let now = Instant::now();
            if now >= due {
                break;
            }
            let left = due - now;
            if left > Duration::from_micros(300) {
                std::thread::sleep(left - Duration::from_micros(200));
            } else {
                std::hint::spin_loop();
            }
        }
        // Stamped just before the write: its last byte enters the pipe within the call.
        sent.push(Instant::now());
        stdin.write_all(line.as_bytes())?;
        stdin.flush()?;
    }
    drop(stdin);
    let got = reader.join().map_err(|_| anyhow::anyhow!("the reader thread failed"))?;
    let status = child.wait()?;
    if !status.success() {
        bail!("ulmd run failed: {status}");
    }
    if got.len() != sent.len() {
        bail!("ulmd run wrote {} rows for {} samples", got.len(), sent.len());
    }
    let mut us: Vec<f64> = got
        .iter()
        .zip(&sent)
        .map(|(g, s)| g.saturating_duration_since(*s).as_secs_f64() * 1e6)
        .collect();
    us.sort_by(f64::total_cmp);
    let text = format!(
        "live pipe: {} rows at {} Hz into `ulmd run {}`\nlatency (last byte in → row out): median {:.0} µs, p90 {:.0} µs, p99 {:.0} µs, max {:.0} µs\n",
        n,
        rate_hz,
        args.run_args.join(" "),
        percentile(&us, 0.5),
        percentile(&us, 0.9),
        percentile(&us, 0.99),
        us[us.len() - 1],
    );
    crate::commands::print(text.as_bytes())
}
