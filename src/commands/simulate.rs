//! `ulmd simulate`: a joint trajectory → the count log a rig would record. Streams: one
//! sample is made, written and forgotten at a time.

use std::path::Path;

use anyhow::{Result, bail};

use super::usage;
use crate::cli::{Demo, SimulateArgs};
use crate::error::InputError;
use crate::input::{CsvInput, Source, parse_finite};
use crate::output::Output;
use crate::simulate::{self, Blockage, CountModel, Settings, TruthSample};

/// The demos' sample rate when --rate-hz is not given, Hz.
const DEFAULT_RATE_HZ: f64 = 20.0;

/// More samples than any lab log: a guard against arguments that would never finish.
const MAX_SAMPLES: f64 = 1e9;

pub fn run(args: &SimulateArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    // Nothing is written before every output is known not to be an input or another output.
    let mut guard = crate::output::Guard::new();
    for input in [&args.rig.rig, &args.joints_csv].into_iter().flatten() {
        guard.input(&Source::from_arg(input));
    }
    guard.output(args.output.as_deref().unwrap_or(Path::new("-")));
    if let Some(t) = &args.truth {
        guard.output(t);
    }
    guard.check()?;
    if args.rate_hz.is_some() && args.joints_csv.is_some() && !args.resample {
        usage!("--rate-hz with --joints-csv needs --resample (otherwise each row is one sample)");
    }
    let rate_hz = args.rate_hz.unwrap_or(DEFAULT_RATE_HZ);
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        usage!("--rate-hz must be positive, found {rate_hz}");
    }
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        usage!("--duration-s must be positive, found {}", args.duration_s);
    }
    if rate_hz * args.duration_s > MAX_SAMPLES {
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
        multipath: match &args.multipath {
            Some(m) => match simulate::parse_multipath(m) {
                Ok(m) => Some(m),
                Err(e) => usage!("--multipath: {e}"),
            },
            None => None,
        },
        log_temp_error_c: args.log_temp_error_c,
    };

    let plan: Option<Vec<(f64, [f64; 6])>> = match &args.joints_csv {
        Some(path) => Some(read_joints(path)?),
        None => None,
    };
    let end_s = match &plan {
        Some(rows) => rows.last().map_or(0.0, |r| r.0),
        None => args.duration_s,
    };
    if !args.log_temp_error_c.is_finite() {
        usage!(
            "--log-temp-error-c must be a finite number, found {}",
            args.log_temp_error_c
        );
    }
    let (start_c, end_c) = (settings.temp_c, settings.temp_c + settings.temp_drift_c_per_s * end_s);
    for t in [
        start_c,
        end_c,
        start_c + args.log_temp_error_c,
        end_c + args.log_temp_error_c,
    ] {
        if !crate::sensor::TEMPERATURE_RANGE_C.contains(&t) {
            usage!("the temperature reaches {t:.2} °C, outside the model's -100 to 200 °C");
        }
    }
    let samples: Box<dyn Iterator<Item = TruthSample> + '_> = match &plan {
        Some(rows) if args.resample => {
            let rig = &rig;
            Box::new(resample(rows, rate_hz).map(move |(t, j)| TruthSample::from_joints(rig, t, j)))
        }
        Some(rows) => Box::new(rows.iter().map(|(t, j)| TruthSample::from_joints(&rig, *t, *j))),
        None => {
            let d = args.duration_s;
            let demo = args.demo.unwrap_or(Demo::Sweep);
            let rig = &rig;
            Box::new(simulate::times(rate_hz, d).map(move |t| match demo {
                Demo::Sweep => TruthSample::from_joints(rig, t, simulate::sweep(t, d)),
                Demo::WristCrossing => TruthSample::from_joints(rig, t, simulate::wrist_crossing(t, d)),
                Demo::Reach => simulate::reach(rig, t, d),
            }))
        }
    };

    let mut model = CountModel::new(&rig, &settings).map_err(anyhow::Error::msg)?;
    let mut out = match &args.output {
        Some(p) => Output::create(p)?,
        None => Output::stdout()?,
    };
    let mut truth = match &args.truth {
        Some(p) => Some(Output::create(p)?),
        None => None,
    };
    out.put(simulate::log_header(&rig.log, settings.theta6_column).as_bytes())?;
    if let Some(t) = &mut truth {
        t.put(simulate::truth_header().as_bytes())?;
    }
    let mut line = String::with_capacity(256);
    for s in samples {
        line.clear();
        model.line(&mut line, &s);
        out.put(line.as_bytes())?;
        if let Some(t) = &mut truth {
            line.clear();
            simulate::truth_line(&rig, &mut line, &s);
            t.put(line.as_bytes())?;
        }
        // stdout's reader went away and there is no truth file to complete.
        if !out.alive() && truth.is_none() {
            return Ok(());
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
    let mut csv = CsvInput::open(&Source::from_arg(path), b',')?;
    let names = [
        "time_s",
        "theta1_deg",
        "theta2_deg",
        "theta3_deg",
        "theta4_deg",
        "theta5_deg",
        "theta6_deg",
    ];
    let header = csv.header(|| names.join(", "))?;
    let idx = header.require(csv.file(), &names, b',')?;
    let width = header.names.len();
    let mut rows: Vec<(f64, [f64; 6])> = Vec::new();
    while csv.next_record()? {
        let (file, line) = (csv.file().to_string(), csv.line());
        csv.check_width(&header.names, width, width)?;
        let mut v = [0.0; 7];
        for k in 0..7 {
            v[k] = parse_finite(csv.field(idx[k])).ok_or_else(|| InputError::Field {
                file: file.clone(),
                line,
                column: idx[k] + 1,
                name: names[k].to_string(),
                expected: if k == 0 {
                    "a time in seconds"
                } else {
                    "an angle in degrees"
                },
                found: csv.field_text(idx[k]),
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
        bail!("{}: no joint rows after the header", csv.file());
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
