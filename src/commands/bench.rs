//! `ulmd bench`: measurements of this machine. `--live`: the latency of a live pipe — a
//! feeder writes a simulated log into `ulmd run` row by row at a fixed rate, a reader
//! timestamps each output row as it arrives; the latency of a row is the time from its
//! last byte entering `run`'s stdin to its output row leaving `run`'s stdout.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use super::usage;
use crate::cli::BenchArgs;
use crate::rig::Rig;
use crate::simulate::{self, CountModel, Settings, TruthSample};

pub fn run(args: &BenchArgs) -> Result<()> {
    if !args.live {
        usage!("say what to measure: --live (the latency of a live pipe)");
    }
    live(args)
}

/// Latency percentiles, microseconds, of a sorted sample.
fn percentile(sorted_us: &[f64], p: f64) -> f64 {
    let k = ((sorted_us.len() - 1) as f64 * p).round() as usize;
    sorted_us[k]
}

fn live(args: &BenchArgs) -> Result<()> {
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0 && args.rate_hz <= 1e6) {
        usage!("--rate-hz must be from 0 to 1e6, found {}", args.rate_hz);
    }
    if args.rows < 2 {
        usage!("--rows must be at least 2");
    }
    // The log: the sweep demo at the feed rate, with a little count noise.
    let rig = Rig::default();
    let settings = Settings {
        temp_c: rig.sensor.temperature_c,
        temp_drift_c_per_s: 0.0,
        noise_counts: 0.5,
        blockages: Vec::new(),
        theta6_column: false,
        seed: 1,
        multipath: None,
        log_temp_error_c: 0.0,
    };
    let duration_s = args.rows as f64 / args.rate_hz;
    let mut model = CountModel::new(&rig, &settings).map_err(anyhow::Error::msg)?;
    let header = simulate::log_header(&rig.log, false);
    let mut lines = Vec::with_capacity(args.rows);
    for t in simulate::times(args.rate_hz, duration_s).take(args.rows) {
        let mut line = String::new();
        model.line(
            &mut line,
            &TruthSample::from_joints(&rig, t, simulate::sweep(t, duration_s)),
        );
        lines.push(line);
    }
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
    let period = Duration::from_secs_f64(1.0 / args.rate_hz);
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
        args.rate_hz,
        args.run_args.join(" "),
        percentile(&us, 0.5),
        percentile(&us, 0.9),
        percentile(&us, 0.99),
        us[us.len() - 1],
    );
    super::print(text.as_bytes())
}
