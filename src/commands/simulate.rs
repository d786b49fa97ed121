//! `ulmd simulate`: a joint trajectory → the count log a rig would record. Streams: one
//! sample is made, written and forgotten at a time.

use std::fs::File;
use std::io::{BufReader, Write};
use std::path::Path;

use anyhow::{Context, Result, bail};

use super::usage;
use crate::cli::{Demo, SimulateArgs};
use crate::error::InputError;
use crate::log::{csv_reader, parse_finite, read_record, record_line};
use crate::output::Output;
use crate::simulate::{self, Blockage, CountModel, Settings, TruthSample};

/// More samples than any lab log: a guard against arguments that would never finish.
const MAX_SAMPLES: f64 = 1e9;

pub fn run(args: &SimulateArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0) {
        usage!("--rate-hz must be positive, found {}", args.rate_hz);
    }
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        usage!("--duration-s must be positive, found {}", args.duration_s);
    }
    if args.rate_hz * args.duration_s > MAX_SAMPLES {
        usage!("--rate-hz × --duration-s asks for more than {MAX_SAMPLES:e} samples");
    }
    if !(args.noise_counts.is_finite() && args.noise_counts >= 0.0) {
        usage!("--noise-counts must be zero or positive, found {}", args.noise_counts);
    }
    for (name, v) in [
        ("--temp-c", args.temp_c.unwrap_or(0.0)),
        ("--temp-drift-c-per-s", args.temp_drift_c_per_s),
    ] {
        if !v.is_finite() {
            usage!("{name} must be a finite number, found {v}");
        }
    }
    let mut blockages = Vec::new();
    for b in &args.blocks {
        match b.parse::<Blockage>() {
            Ok(b) => blockages.push(b),
            Err(e) => usage!("--block: {e}"),
        }
    }
    let settings = Settings {
        temp_c: args.temp_c.unwrap_or(rig.sensor.temperature_c),
        temp_drift_c_per_s: args.temp_drift_c_per_s,
        noise_counts: args.noise_counts,
        blockages,
        theta6_column: args.theta6_column,
        seed: args.seed,
    };

    let plan: Option<Vec<(f64, [f64; 6])>> = match &args.joints_csv {
        Some(path) => Some(read_joints(path)?),
        None => None,
    };
    let end_s = match &plan {
        Some(rows) => rows.last().map_or(0.0, |r| r.0),
        None => args.duration_s,
    };
    for t in [settings.temp_c, settings.temp_c + settings.temp_drift_c_per_s * end_s] {
        if !crate::sensor::TEMPERATURE_RANGE_C.contains(&t) {
            usage!("the temperature reaches {t:.2} °C, outside the model's -100 to 200 °C");
        }
    }
    let samples: Box<dyn Iterator<Item = TruthSample> + '_> = match &plan {
        Some(rows) if args.resample => {
            let rig = &rig;
            Box::new(resample(rows, args.rate_hz).map(move |(t, j)| TruthSample::from_joints(rig, t, j)))
        }
        Some(rows) => Box::new(rows.iter().map(|(t, j)| TruthSample::from_joints(&rig, *t, *j))),
        None => {
            let d = args.duration_s;
            let demo = args.demo.unwrap_or(Demo::Sweep);
            let rig = &rig;
            Box::new(simulate::times(args.rate_hz, d).map(move |t| match demo {
                Demo::Sweep => TruthSample::from_joints(rig, t, simulate::sweep(t, d)),
                Demo::WristCrossing => TruthSample::from_joints(rig, t, simulate::wrist_crossing(t, d)),
                Demo::Reach => simulate::reach(rig, t, d),
            }))
        }
    };

    let mut model = CountModel::new(&rig, &settings).map_err(anyhow::Error::msg)?;
    let mut out = match &args.output {
        Some(p) => Output::create(p)?,
        None => Output::stdout(),
    };
    let mut truth = match &args.truth {
        Some(p) => Some(Output::create(p)?),
        None => None,
    };
    out.write_all(simulate::log_header(&rig.log, settings.theta6_column).as_bytes())?;
    if let Some(t) = &mut truth {
        t.write_all(simulate::truth_header().as_bytes())?;
    }
    let mut line = String::with_capacity(256);
    for s in samples {
        line.clear();
        model.line(&mut line, &s);
        out.write_all(line.as_bytes()).context("cannot write the log")?;
        if let Some(t) = &mut truth {
            line.clear();
            simulate::truth_line(&rig, &mut line, &s);
            t.write_all(line.as_bytes()).context("cannot write the truth")?;
        }
    }
    if let Some(t) = truth {
        t.finish()?;
    }
    out.finish()
}

/// A joints CSV (`time_s, theta1_deg … theta6_deg`, any column order, more columns
/// ignored): (time, joints in radians) per row, times increasing.
fn read_joints(path: &Path) -> Result<Vec<(f64, [f64; 6])>> {
    let file = path.display().to_string();
    let f = File::open(path).map_err(|source| InputError::Io {
        file: file.clone(),
        source,
    })?;
    let mut rdr = csv_reader(BufReader::new(f), b',');
    let mut rec = csv::ByteRecord::new();
    if !read_record(&mut rdr, &mut rec, &file)? {
        bail!("{file}: the file is empty; expected a header with time_s, theta1_deg … theta6_deg");
    }
    let header: Vec<String> = rec.iter().map(|h| String::from_utf8_lossy(h).into_owned()).collect();
    let names = [
        "time_s",
        "theta1_deg",
        "theta2_deg",
        "theta3_deg",
        "theta4_deg",
        "theta5_deg",
        "theta6_deg",
    ];
    let missing: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| !header.iter().any(|h| h == n))
        .collect();
    if !missing.is_empty() {
        return Err(InputError::MissingColumns {
            file,
            columns: missing.iter().map(|s| s.to_string()).collect(),
        }
        .into());
    }
    let idx: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == n).unwrap_or(0))
        .collect();
    let mut rows: Vec<(f64, [f64; 6])> = Vec::new();
    while read_record(&mut rdr, &mut rec, &file)? {
        let line = record_line(&mut rdr, &rec);
        if rec.len() != header.len() {
            return Err(InputError::ShortRow {
                file,
                line,
                column: rec.len().min(header.len()) + 1,
                name: header.get(rec.len()).cloned().unwrap_or_default(),
                found: rec.len(),
                expected: header.len(),
            }
            .into());
        }
        let mut v = [0.0; 7];
        for k in 0..7 {
            v[k] = parse_finite(&rec[idx[k]]).ok_or_else(|| InputError::Field {
                file: file.clone(),
                line,
                column: idx[k] + 1,
                name: names[k].to_string(),
                expected: if k == 0 {
                    "a time in seconds"
                } else {
                    "an angle in degrees"
                },
                found: String::from_utf8_lossy(&rec[idx[k]]).into_owned(),
            })?;
        }
        if let Some(&(t_prev, _)) = rows.last()
            && v[0] <= t_prev
        {
            bail!(
                "{file}:{line}:{}: time_s must increase, found {} after {t_prev}",
                idx[0] + 1,
                v[0]
            );
        }
        rows.push((v[0], [v[1], v[2], v[3], v[4], v[5], v[6]].map(f64::to_radians)));
    }
    if rows.is_empty() {
        bail!("{file}: no joint rows");
    }
    Ok(rows)
}

/// Samples at `rate_hz` from the first time to the last, joints interpolated linearly.
fn resample(rows: &[(f64, [f64; 6])], rate_hz: f64) -> impl Iterator<Item = (f64, [f64; 6])> + '_ {
    let (t0, t_end) = (rows[0].0, rows[rows.len() - 1].0);
    let mut seg = 0;
    (0u64..)
        .map(move |k| t0 + k as f64 / rate_hz)
        .take_while(move |&t| t <= t_end + 1e-9)
        .map(move |t| {
            while seg + 2 < rows.len() && rows[seg + 1].0 <= t {
                seg += 1;
            }
            let (ta, ja) = rows[seg];
            let (tb, jb) = rows[(seg + 1).min(rows.len() - 1)];
            let u = if tb > ta {
                ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (t, std::array::from_fn(|i| ja[i] + (jb[i] - ja[i]) * u))
        })
}
