//! `ulmd accuracy`: a seeded Monte Carlo of the wrist-point error of each AU
//! solver under the conditions a lab meets — Gaussian count noise, the arm shadowing
//! receivers 3, 6 and 7 (Figure 19), one receiver's range long by multipath, and a wrong
//! logged temperature. The counts come from the forward model (forward kinematics →
//! exact ranges → counts, as [`crate::simulate`] does), never from the inverse stages;
//! the error is the distance of the AU's Q from the true wrist centre.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use crate::kinematics;
use crate::rig::{RECEIVERS, Rig, Solver};
use crate::sensor::{self, Counts};
use crate::stages::{self, Sample};

/// What goes wrong in a cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Condition {
    /// Gaussian count noise only.
    Gaussian,
    /// Receivers (0-based) that hear nothing.
    Shadowed(&'static [usize]),
    /// One receiver, drawn per point, reads both arrays' ranges this fraction long.
    Outlier { fraction: f64 },
    /// The air is `error_c` warmer than the log says.
    TemperatureError { error_c: f64 },
}

impl Condition {
    pub fn label(&self) -> String {
        match self {
            Condition::Gaussian => "Gaussian noise only".to_string(),
            Condition::Shadowed(r) => format!(
                "receivers {} shadowed",
                r.iter().map(|k| (k + 1).to_string()).collect::<Vec<_>>().join(", ")
            ),
            Condition::Outlier { fraction } => format!("one receiver {:.0}% long (multipath)", fraction * 100.0),
            Condition::TemperatureError { error_c } => format!("air {error_c:+} °C off the log"),
        }
    }
}

/// The conditions of the README's accuracy table, in its order.
pub const ISSUE_CONDITIONS: [Condition; 5] = [
    Condition::Gaussian,
    Condition::Outlier { fraction: 0.03 },
    Condition::Outlier { fraction: 0.10 },
    Condition::TemperatureError { error_c: 5.0 },
    Condition::Shadowed(&[2, 5, 6]),
];

/// A way of running the AU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Method {
    pub solver: Solver,
    pub fit_sound_speed: bool,
}

impl Method {
    pub fn label(&self) -> String {
        match (self.solver, self.fit_sound_speed) {
            (s, false) => s.as_str().to_string(),
            (s, true) => format!("{} + fitted speed", s.as_str()),
        }
    }
}

/// The methods of the table: the paper's, least squares, robust, robust with the speed fitted.
pub const METHODS: [Method; 4] = [
    Method {
        solver: Solver::Paper,
        fit_sound_speed: false,
    },
    Method {
        solver: Solver::Lsq,
        fit_sound_speed: false,
    },
    Method {
        solver: Solver::Robust,
        fit_sound_speed: false,
    },
    Method {
        solver: Solver::Robust,
        fit_sound_speed: true,
    },
];

/// How far inside the receiver box both arrays must be, metres: transducers on the walls
/// are not where an arm works.
pub const BOX_MARGIN_M: f64 = 0.05;

/// The logged temperature of every point, °C (the rig's default air).
pub const LOGGED_TEMP_C: f64 = 20.0;

/// One cell's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellResult {
    /// Points with a wrist fix.
    pub fixed: usize,
    pub points: usize,
    /// RMS and 95th-percentile wrist-point error over the fixed points, metres.
    pub rms_m: f64,
    pub p95_m: f64,
    /// With an outlier: the fraction of fixed points whose wrist fit rejected exactly the
    /// planted receiver.
    pub named: Option<f64>,
    /// The fraction of fixed points whose wrist fit rejected any receiver.
    pub rejected: f64,
}

/// A sampled true pose: wrist and tool points in the base frame.
#[derive(Debug, Clone, Copy)]
struct Point {
    wrist_m: nalgebra::Vector3<f64>,
    tool_m: nalgebra::Vector3<f64>,
}

fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// `n` poses with uniformly drawn joints inside the limits whose wrist and tool points are
/// inside the box by [`BOX_MARGIN_M`]. `None` if the rig's arm hardly ever fits its box.
fn points(rig: &Rig, n: usize, seed: u64) -> Option<Vec<Point>> {
    let mut rng = rng_for(seed, 0);
    let lo = rig
        .geometry
        .positions_m
        .iter()
        .fold(nalgebra::Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
    let hi = rig
        .geometry
        .positions_m
        .iter()
        .fold(nalgebra::Vector3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
    let inside = |p: &nalgebra::Vector3<f64>| {
        let e = p + rig.base_origin_m;
        (0..3).all(|k| e[k] > lo[k] + BOX_MARGIN_M && e[k] < hi[k] - BOX_MARGIN_M)
    };
    let mut out = Vec::with_capacity(n);
    let mut tries = 0usize;
    while out.len() < n {
        tries += 1;
        if tries > 1000 * n.max(1) {
            return None;
        }
        let joints: [f64; 6] = std::array::from_fn(|k| {
            let [a, b] = rig.robot.limits_rad[k];
            rng.random_range(a..b)
        });
        let pose = kinematics::forward(&rig.robot, rig.tool_length_m, &joints);
        if inside(&pose.wrist_m) && inside(&pose.tool_m) {
            out.push(Point {
                wrist_m: pose.wrist_m,
                tool_m: pose.tool_m,
            });
        }
    }
    Some(out)
}

/// The counts of one array at `p_base_m` under `condition` (air at `air_c`), with noise.
fn counts(
    rig: &Rig,
    p_base_m: &nalgebra::Vector3<f64>,
    speed_mps: f64,
    condition: Condition,
    outlier: usize,
    noise: Option<&Normal<f64>>,
    rng: &mut ChaCha8Rng,
) -> Counts {
    let p_env = p_base_m + rig.base_origin_m;
    let max = rig.sensor.max_count;
    Counts(std::array::from_fn(|k| {
        let mut range = (p_env - rig.geometry.positions_m[k]).norm();
        if let Condition::Outlier { fraction } = condition
            && k == outlier
        {
            range *= 1.0 + fraction;
        }
        let mut n = sensor::count_for_range_at(&rig.sensor, speed_mps, range);
        // Every receiver draws its noise, shadowed or not, so conditions share the draws.
        if let Some(d) = noise {
            n += d.sample(rng);
        }
        match condition {
            Condition::Shadowed(r) if r.contains(&k) => 0,
            _ if n >= f64::from(max) => max,
            _ => n.round().max(1.0) as u32,
        }
    }))
}

/// Runs one condition for every method over the same points and the same noise (common
/// random numbers: the methods differ only by their method). `progress` is called once per
/// point and method.
pub fn run_condition(
    rig: &Rig,
    condition: Condition,
    methods: &[Method],
    n_points: usize,
    noise_counts: f64,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<CellResult>, String> {
    let pts = points(rig, n_points, seed).ok_or("the arm's reach hardly meets the receiver box: no points to test")?;
    let noise = if noise_counts > 0.0 {
        Some(Normal::new(0.0, noise_counts).map_err(|e| format!("noise: {e}"))?)
    } else {
        None
    };
    let air_c = match condition {
        Condition::TemperatureError { error_c } => LOGGED_TEMP_C + error_c,
        _ => LOGGED_TEMP_C,
    };
    if !sensor::TEMPERATURE_RANGE_C.contains(&air_c) {
        return Err(format!("an air temperature of {air_c} °C is outside the model"));
    }
    let speed_mps = rig.sensor.speed_mps(air_c, None);
    // Samples and their planted receiver, once for all methods.
    let samples: Vec<(Sample, usize)> = pts
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let mut rng = rng_for(seed, 1 + i as u64);
            let outlier = rng.random_range(0..RECEIVERS);
            let wrist = counts(rig, &p.wrist_m, speed_mps, condition, outlier, noise.as_ref(), &mut rng);
            let tool = counts(rig, &p.tool_m, speed_mps, condition, outlier, noise.as_ref(), &mut rng);
            let sample = Sample {
                time_s: i as f64,
                temp_c: LOGGED_TEMP_C,
                wrist,
                tool,
                theta6_rad: None,
                rh_pct: None,
            };
            (sample, outlier)
        })
        .collect();
    let mut results = Vec::with_capacity(methods.len());
    for m in methods {
        let mut r = rig.clone();
        r.sensor.solver = m.solver;
        r.sensor.fit_sound_speed = m.fit_sound_speed;
        let outcomes: Vec<Option<(f64, bool, bool)>> = samples
            .par_iter()
            .zip(pts.par_iter())
            .with_min_len(64)
            .map(|((s, outlier), p)| {
                progress();
                let av = stages::locate(&r, s).averaged;
                av.wrist.fix.map(|f| {
                    let named = av.wrist.rejected_receivers == crate::stages::average::ReceiverSet(1 << outlier);
                    (
                        (f.base_m - p.wrist_m).norm(),
                        named,
                        !av.wrist.rejected_receivers.is_empty(),
                    )
                })
            })
            .collect();
        let mut errors: Vec<f64> = outcomes.iter().flatten().map(|(e, _, _)| *e).collect();
        let named = outcomes.iter().flatten().filter(|(_, n, _)| *n).count();
        let rejected = outcomes.iter().flatten().filter(|(_, _, r)| *r).count();
        errors.sort_by(f64::total_cmp);
        let fixed = errors.len();
        let (rms_m, p95_m) = if fixed == 0 {
            (0.0, 0.0)
        } else {
            let rms = (errors.iter().map(|e| e * e).sum::<f64>() / fixed as f64).sqrt();
            // The nearest-rank 95th percentile.
            let rank = ((0.95 * fixed as f64).ceil() as usize).clamp(1, fixed);
            (rms, errors[rank - 1])
        };
        results.push(CellResult {
            fixed,
            points: n_points,
            rms_m,
            p95_m,
            named: matches!(condition, Condition::Outlier { .. })
                .then(|| if fixed == 0 { 0.0 } else { named as f64 / fixed as f64 }),
            rejected: if fixed == 0 {
                0.0
            } else {
                rejected as f64 / fixed as f64
            },
        });
    }
    Ok(results)
}
