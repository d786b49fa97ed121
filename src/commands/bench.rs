//! `ulmd bench`: measurements of this machine.
//! - without `--live`: the stage table ([`table`]), ns a sample for each step of `run`
//!   beside the paper's T800 figures, and `run`'s rows/s on one and on all threads;
//! - `--live`: the latency of a live pipe ([`live`]).

mod live;
mod table;

use anyhow::Result;

use crate::cli::BenchArgs;
use crate::rig::Rig;
use crate::simulate::{self, CountModel, Settings, TruthSample};

pub fn run(args: &BenchArgs) -> Result<()> {
    if args.live { live::run(args) } else { table::run(args) }
}

/// The log both measurements feed: the sweep demo at `rate_hz` with `noise_counts` of
/// Gaussian count noise (seed 1), as header and lines.
fn simulated_log(rig: &Rig, rows: usize, rate_hz: f64, noise_counts: f64) -> Result<(String, Vec<String>)> {
    let settings = Settings {
        temp_c: rig.sensor.temperature_c,
        temp_drift_c_per_s: 0.0,
        noise_counts,
        blockages: Vec::new(),
        theta6_column: false,
        seed: 1,
        multipath: None,
        log_temp_error_c: 0.0,
    };
    let duration_s = rows as f64 / rate_hz;
    let mut model = CountModel::new(rig, &settings).map_err(anyhow::Error::msg)?;
    let header = simulate::log_header(&rig.log, false);
    let mut lines = Vec::with_capacity(rows);
    for t in simulate::times(rate_hz, duration_s).take(rows) {
        let mut line = String::new();
        model.line(
            &mut line,
            &TruthSample::from_joints(rig, t, simulate::sweep(t, duration_s)),
        );
        lines.push(line);
    }
    Ok((header, lines))
}
