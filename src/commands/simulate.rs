//! `ulmd simulate`: a joint trajectory → the count log a rig would record.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::cli::{Demo, SimulateArgs};
use crate::log::parse_finite;
use crate::output::Output;
use crate::rig::Rig;
use crate::simulate::{self, Blockage, CountModel, Settings, TruthSample};

pub fn run(args: &SimulateArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0) {
        bail!("--rate-hz must be positive, found {}", args.rate_hz);
    }
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        bail!("--duration-s must be positive, found {}", args.duration_s);
    }
    if !(args.noise_counts.is_finite() && args.noise_counts >= 0.0) {
        bail!("--noise-counts must be zero or positive, found {}", args.noise_counts);
    }
    let blockages = args
        .blocks
        .iter()
        .map(|b| b.parse::<Blockage>().map_err(anyhow::Error::msg))
        .collect::<Result<Vec<_>>>()
        .context("--block")?;
    let settings = Settings {
        temp_c: args.temp_c.unwrap_or(rig.sensor.temperature_c),
        temp_drift_c_per_s: args.temp_drift_c_per_s,
        noise_counts: args.noise_counts,
        blockages,
        theta6_column: args.theta6_column,
        seed: args.seed,
    };
    let truth: Vec<TruthSample> = match &args.joints_csv {
        Some(path) => read_joints(&rig, path, args.resample.then_some(args.rate_hz))?,
        None => {
            let d = args.duration_s;
            simulate::times(args.rate_hz, d)
                .map(|t| match args.demo.unwrap_or(Demo::Sweep) {
                    Demo::Sweep => TruthSample::from_joints(&rig, t, simulate::sweep(t, d)),
                    Demo::WristCrossing => TruthSample::from_joints(&rig, t, simulate::wrist_crossing(t, d)),
                    Demo::Reach => simulate::reach(&rig, t, d),
                })
                .collect()
        }
    };
    let end_temp = settings.temp_c + settings.temp_drift_c_per_s * truth.last().map_or(0.0, |t| t.time_s);
    for t in [settings.temp_c, end_temp] {
        if !crate::sensor::TEMPERATURE_RANGE_C.contains(&t) {
            bail!("the temperature reaches {t:.2} °C, outside the model's -100 to 200 °C");
        }
    }
    let mut model = CountModel::new(&rig, &settings).map_err(anyhow::Error::msg)?;
    let mut log = String::with_capacity(truth.len() * 100);
    log.push_str(&simulate::log_header(settings.theta6_column));
    for t in &truth {
        model.line(&mut log, t);
    }
    let mut out = match &args.output {
        Some(p) => Output::create(p)?,
        None => Output::stdout(),
    };
    if let Some(p) = &args.truth {
        let mut s = String::with_capacity(truth.len() * 120);
        s.push_str(simulate::truth_header());
        for t in &truth {
            simulate::truth_line(&rig, &mut s, t);
        }
        let mut f = Output::create(p)?;
        f.write_all(s.as_bytes())?;
        f.finish()?;
    }
    out.write_all(log.as_bytes()).context("cannot write the log")?;
    out.finish()
}

/// A joints CSV (`time_s, theta1_deg … theta6_deg`), one sample per row, or resampled at
/// `rate_hz` by linear interpolation.
fn read_joints(rig: &Rig, path: &Path, rate_hz: Option<f64>) -> Result<Vec<TruthSample>> {
    let file = path.display().to_string();
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("cannot read {file}"))?;
    let headers = rdr
        .headers()
        .with_context(|| format!("{file}: cannot read the header"))?
        .clone();
    let names = [
        "time_s",
        "theta1_deg",
        "theta2_deg",
        "theta3_deg",
        "theta4_deg",
        "theta5_deg",
        "theta6_deg",
    ];
    let mut idx = [0usize; 7];
    for (k, n) in names.iter().enumerate() {
        idx[k] = headers
            .iter()
            .position(|h| h == *n)
            .with_context(|| format!("{file}:1: missing required column {n}"))?;
    }
    let mut rows: Vec<(f64, [f64; 6])> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.with_context(|| format!("{file}: malformed CSV"))?;
        let line = rec.position().map_or(0, |p| p.line());
        let mut v = [0.0; 7];
        for k in 0..7 {
            let field = rec.get(idx[k]).unwrap_or("");
            v[k] = parse_finite(field.as_bytes()).with_context(|| {
                format!(
                    "{file}:{line}:{}: column {:?}: expected a number, found {field:?}",
                    idx[k] + 1,
                    names[k]
                )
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
    let Some(rate) = rate_hz else {
        return Ok(rows
            .iter()
            .map(|(t, j)| TruthSample::from_joints(rig, *t, *j))
            .collect());
    };
    let (t0, t_end) = (rows[0].0, rows[rows.len() - 1].0);
    let mut out = Vec::new();
    let mut seg = 0;
    for k in 0.. {
        let t = t0 + k as f64 / rate;
        if t > t_end + 1e-9 {
            break;
        }
        while seg + 1 < rows.len() - 1 && rows[seg + 1].0 <= t {
            seg += 1;
        }
        let (ta, ja) = rows[seg];
        let (tb, jb) = rows[(seg + 1).min(rows.len() - 1)];
        let u = if tb > ta {
            ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let j = std::array::from_fn(|i| ja[i] + (jb[i] - ja[i]) * u);
        out.push(TruthSample::from_joints(rig, t, j));
    }
    Ok(out)
}
