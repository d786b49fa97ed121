//! The forward model (docs/design.md §5): a joint trajectory → forward kinematics → exact ranges
//! from both arrays to the eight receivers → counts, with temperature drift, Gaussian count
//! noise and blocked receivers. It uses only [`crate::kinematics`] and the sensor model,
//! never the inverse stages, so comparing `run` with it tests the solver.

use std::f64::consts::TAU;
use std::fmt::Write as _;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::kinematics::{self, Configuration, Joints};
use crate::log::MAX_ENCODER_DEG;
use crate::rig::{LogColumns, RECEIVERS, Rig};
use crate::sensor;
use crate::trajectory::push_fixed;

/// One true sample: where the two arrays are, and the joints when the arm can be there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    pub time_s: f64,
    /// Wrist centre Q, base frame, metres.
    pub wrist_m: Vector3<f64>,
    /// Tool point P1, base frame, metres.
    pub tool_m: Vector3<f64>,
    /// The joints, radians; `None` where the point is out of the arm's reach.
    pub joints: Option<Joints>,
}

impl TruthSample {
    /// The pose of a joint vector.
    pub fn from_joints(rig: &Rig, time_s: f64, joints: Joints) -> TruthSample {
        let pose = kinematics::forward(&rig.robot, rig.tool_length_m, &joints);
        TruthSample {
            time_s,
            wrist_m: pose.wrist_m,
            tool_m: pose.tool_m,
            joints: Some(joints),
        }
    }
}

/// Receivers blocked over a time window (both arrays).
#[derive(Debug, Clone, PartialEq)]
pub struct Blockage {
    /// 0-based receiver indices.
    pub receivers: Vec<usize>,
    pub from_s: f64,
    pub to_s: f64,
}

impl std::str::FromStr for Blockage {
    type Err = String;
    /// `R1,R2,…@T0-T1`, receivers numbered 1–8, times in seconds.
    fn from_str(s: &str) -> Result<Blockage, String> {
        let err = || format!("expected receivers@from-to, e.g. 3,6,7@1.0-2.5, found {s:?}");
        let (rs, window) = s.split_once('@').ok_or_else(err)?;
        let (a, b) = window.split_once('-').ok_or_else(err)?;
        let from_s: f64 = a.trim().parse().map_err(|_| err())?;
        let to_s: f64 = b.trim().parse().map_err(|_| err())?;
        if !(from_s.is_finite() && to_s.is_finite()) {
            return Err(err());
        }
        if from_s > to_s {
            return Err(format!(
                "the window of {s:?} ends ({to_s} s) before it starts ({from_s} s)"
            ));
        }
        let receivers = rs
            .split(',')
            .map(|r| match r.trim().parse::<usize>() {
                Ok(k) if (1..=RECEIVERS).contains(&k) => Ok(k - 1),
                _ => Err(format!("receiver {r:?} is not one of 1..8 in {s:?}")),
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Blockage {
            receivers,
            from_s,
            to_s,
        })
    }
}

/// Settings of the count model.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub temp_c: f64,
    pub temp_drift_c_per_s: f64,
    /// Standard deviation of the Gaussian noise added to every count before rounding.
    pub noise_counts: f64,
    pub blockages: Vec<Blockage>,
    /// Write θ6 as an encoder column.
    pub theta6_column: bool,
    pub seed: u64,
    /// One receiver (0-based) whose ranges, both arrays, are this fraction long: a
    /// multipath echo.
    pub multipath: Option<(usize, f64)>,
    /// What the logged temperature is off the air's, °C (a thermometer's error).
    pub log_temp_error_c: f64,
}

/// `R:PCT`: receiver R (1–8) hears an echo PCT percent long, e.g. `5:3`.
pub fn parse_multipath(s: &str) -> Result<(usize, f64), String> {
    let err = || format!("expected receiver:percent, e.g. 5:3, found {s:?}");
    let (r, pct) = s.split_once(':').ok_or_else(err)?;
    let r: usize = r.trim().parse().map_err(|_| err())?;
    let pct: f64 = pct.trim().parse().map_err(|_| err())?;
    if !(1..=RECEIVERS).contains(&r) {
        return Err(format!("receiver {r} is not one of 1..8 in {s:?}"));
    }
    if !(pct.is_finite() && pct > -100.0 && pct <= 1000.0) {
        return Err(format!(
            "the percentage must be above -100 and at most 1000, found {pct}"
        ));
    }
    Ok((r - 1, pct / 100.0))
}

/// The central pose of the demos: right shoulder, elbow above, wrist noflip, well inside
/// the box and away from every singularity.
pub const DEMO_CENTRE_DEG: [f64; 6] = [20.0, 30.0, -140.0, 30.0, -45.0, 20.0];

fn deg(j: [f64; 6]) -> Joints {
    j.map(f64::to_radians)
}

/// The smooth sweep: every joint a sinusoid about [`DEMO_CENTRE_DEG`], incommensurate
/// periods, staying in right/above/noflip.
pub fn sweep(t_s: f64, duration_s: f64) -> Joints {
    let amp = [40.0, 25.0, 30.0, 50.0, 28.0, 60.0];
    let cycles = [1.0, 1.5, 0.75, 1.25, 2.0, 0.5];
    let phase = [0.0, 0.7, 1.9, 2.3, 0.4, 1.1];
    deg(std::array::from_fn(|k| {
        DEMO_CENTRE_DEG[k] + amp[k] * (TAU * cycles[k] * t_s / duration_s + phase[k]).sin()
    }))
}

/// The wrist crossing: θ5 from −20° to +20° at constant θ4, the arm moving slowly.
pub fn wrist_crossing(t_s: f64, duration_s: f64) -> Joints {
    let u = (t_s / duration_s).clamp(0.0, 1.0);
    let c = DEMO_CENTRE_DEG;
    deg([c[0] + 10.0 * u, c[1], c[2] + 10.0 * u, c[3], -20.0 + 40.0 * u, c[5]])
}

/// The stretch out of reach: θ3 opens the elbow to the stretched arm (k6 = 0), then the
/// wrist centre goes on radially to 12% beyond the reach and comes back, then the elbow
/// closes again. Beyond the reach there are no joints.
pub fn reach(rig: &Rig, t_s: f64, duration_s: f64) -> TruthSample {
    let r = &rig.robot;
    let u = (t_s / duration_s).clamp(0.0, 1.0);
    let c = DEMO_CENTRE_DEG;
    // Stretched: k6 = a3·S3 + d4·C3 = 0 on the "above" side.
    let stretched = r.a3_m.atan2(r.d4_m) - std::f64::consts::FRAC_PI_2;
    let j = |theta3: f64| [c[0], c[1], theta3, c[3], c[4], c[5]].map(f64::to_radians);
    let open = |v: f64| c[2] + (stretched.to_degrees() - c[2]) * v;
    if !(0.3..=0.7).contains(&u) {
        let v = if u < 0.3 { u / 0.3 } else { (1.0 - u) / 0.3 };
        return TruthSample::from_joints(rig, t_s, j(open(v)));
    }
    // Scale the in-plane position (X, pz) about the shoulder axis, keeping the d3 offset.
    let s = 1.0 + 0.12 * (1.0 - ((u - 0.5) / 0.2).abs());
    let at = TruthSample::from_joints(rig, t_s, j(open(1.0)));
    let t1 = c[0].to_radians();
    let offset = Vector3::new(r.d3_m * t1.sin(), -r.d3_m * t1.cos(), 0.0);
    let wrist_m = offset + (at.wrist_m - offset) * s;
    TruthSample {
        time_s: t_s,
        wrist_m,
        tool_m: wrist_m + (at.tool_m - at.wrist_m),
        joints: if s == 1.0 { at.joints } else { None },
    }
}

/// Sample times: `n = round(duration · rate)` samples from 0.
pub fn times(rate_hz: f64, duration_s: f64) -> impl Iterator<Item = f64> {
    let n = (duration_s * rate_hz).round() as u64;
    (0..n).map(move |k| k as f64 / rate_hz)
}

/// The count log's header, in the rig's column names and delimiter (the `[log]` table),
/// so that `run` with the same rig reads it back.
pub fn log_header(columns: &LogColumns, theta6_column: bool) -> String {
    let d = char::from(columns.delimiter);
    let mut names: Vec<&str> = vec![&columns.time_s, &columns.temp_c];
    names.extend(columns.wrist.iter().map(String::as_str));
    names.extend(columns.tool.iter().map(String::as_str));
    if theta6_column {
        names.push(&columns.theta6_deg);
    }
    let mut h = String::new();
    for (k, n) in names.iter().enumerate() {
        if k > 0 {
            h.push(d);
        }
        push_field(&mut h, n, columns.delimiter);
    }
    h.push('\n');
    h
}

/// Appends a CSV field, quoted when it holds the delimiter or a quote (doubling quotes),
/// as the log reader expects.
fn push_field(out: &mut String, field: &str, delimiter: u8) {
    if field.bytes().any(|b| b == delimiter || b == b'"') {
        out.push('"');
        out.push_str(&field.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(field);
    }
}

/// θ6 as an encoder would report it and `run` accepts it: moved by whole turns into the
/// rig's θ6 limits when it can be, else into (−180°, 180°]; never beyond
/// ±[`MAX_ENCODER_DEG`] (a joints CSV may say 730°, the same angle as 10°).
pub fn encoder_theta6_deg(rig: &Rig, theta6_rad: f64) -> f64 {
    let [lo, hi] = rig.robot.limits_rad[5].map(f64::to_degrees);
    let deg = theta6_rad.to_degrees();
    let turns_to_lo = ((lo - deg) / 360.0).ceil();
    let moved = deg + 360.0 * turns_to_lo;
    if moved <= hi && moved.abs() <= MAX_ENCODER_DEG {
        moved
    } else {
        crate::stages::arm::wrap_pi(theta6_rad).to_degrees()
    }
}

/// Turns true samples into count-log lines.
pub struct CountModel<'a> {
    rig: &'a Rig,
    settings: &'a Settings,
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
}

impl<'a> CountModel<'a> {
    pub fn new(rig: &'a Rig, settings: &'a Settings) -> Result<CountModel<'a>, String> {
        let noise = if settings.noise_counts > 0.0 {
            Some(Normal::new(0.0, settings.noise_counts).map_err(|e| format!("noise: {e}"))?)
        } else {
            None
        };
        Ok(CountModel {
            rig,
            settings,
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            noise,
        })
    }

    /// The temperature written for (and used at) time `t_s`, rounded as written.
    pub fn temp_c(&self, t_s: f64) -> f64 {
        let t = self.settings.temp_c + self.settings.temp_drift_c_per_s * t_s;
        (t * 1000.0).round() / 1000.0
    }

    /// Counts of one array at point `p_base_m`; blocked receivers read 0.
    fn counts(&mut self, p_base_m: &Vector3<f64>, temp_c: f64, blocked: &[bool; RECEIVERS]) -> [u32; RECEIVERS] {
        let p_env = p_base_m + self.rig.base_origin_m;
        let max = self.rig.sensor.max_count;
        std::array::from_fn(|k| {
            let mut range = (p_env - self.rig.geometry.positions_m[k]).norm();
            if let Some((r, fraction)) = self.settings.multipath
                && r == k
            {
                range *= 1.0 + fraction;
            }
            let mut n = sensor::count_for_range(&self.rig.sensor, temp_c, range);
            // Draw for every receiver, blocked or not, so a blockage does not shift the
            // noise of the others.
            if let Some(d) = &self.noise {
                n += d.sample(&mut self.rng);
            }
            if blocked[k] {
                0
            } else if n >= f64::from(max) {
                max
            } else {
                n.round().max(1.0) as u32
            }
        })
    }

    /// Appends the log line of one true sample.
    pub fn line(&mut self, out: &mut String, truth: &TruthSample) {
        let temp_c = self.temp_c(truth.time_s);
        let mut blocked = [false; RECEIVERS];
        for b in &self.settings.blockages {
            if truth.time_s >= b.from_s && truth.time_s <= b.to_s {
                for &k in &b.receivers {
                    blocked[k] = true;
                }
            }
        }
        let wrist = self.counts(&truth.wrist_m, temp_c, &blocked);
        let tool = self.counts(&truth.tool_m, temp_c, &blocked);
        let delimiter = self.rig.log.delimiter;
        let d = char::from(delimiter);
        let number = |out: &mut String, v: f64, decimals: usize| {
            let mut b = Vec::new();
            push_fixed(&mut b, v, decimals);
            push_field(out, std::str::from_utf8(&b).unwrap_or_default(), delimiter);
        };
        number(out, truth.time_s, 6);
        out.push(d);
        let logged_c = ((temp_c + self.settings.log_temp_error_c) * 1000.0).round() / 1000.0;
        number(out, logged_c, 3);
        for n in wrist.iter().chain(tool.iter()) {
            let _ = write!(out, "{d}{n}");
        }
        if self.settings.theta6_column {
            out.push(d);
            if let Some(j) = truth.joints {
                number(out, encoder_theta6_deg(self.rig, j[5]), 4);
            }
        }
        out.push('\n');
    }
}

/// The truth file's header.
pub fn truth_header() -> &'static str {
    "time_s,wrist_x_m,wrist_y_m,wrist_z_m,tool_x_m,tool_y_m,tool_z_m,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,shoulder,elbow,wrist,reachable\n"
}

/// Appends the truth line of one sample.
pub fn truth_line(rig: &Rig, out: &mut String, truth: &TruthSample) {
    let mut b = Vec::new();
    push_fixed(&mut b, truth.time_s, 6);
    for p in [truth.wrist_m, truth.tool_m] {
        for k in 0..3 {
            b.push(b',');
            push_fixed(&mut b, p[k], 6);
        }
    }
    match truth.joints {
        Some(j) => {
            for t in j {
                b.push(b',');
                push_fixed(&mut b, t.to_degrees(), 4);
            }
            let c: Configuration = kinematics::configuration_of(&rig.robot, &j);
            let _ = std::io::Write::write_fmt(&mut b, format_args!(",{},{},{},true\n", c.shoulder, c.elbow, c.wrist));
        }
        None => b.extend_from_slice(b",,,,,,,,,,false\n"),
    }
    out.push_str(std::str::from_utf8(&b).unwrap_or_default());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blockage_syntax() {
        let b: Blockage = "3,6,7@1.0-2.5".parse().unwrap();
        assert_eq!(b.receivers, vec![2, 5, 6]);
        assert_eq!((b.from_s, b.to_s), (1.0, 2.5));
        assert!("9@0-1".parse::<Blockage>().is_err());
        assert!("3@2-1".parse::<Blockage>().is_err());
    }

    #[test]
    fn demos_stay_in_their_configuration_and_limits() {
        let rig = Rig::default();
        for t in times(100.0, 5.0) {
            let j = sweep(t, 5.0);
            let c = kinematics::configuration_of(&rig.robot, &j);
            assert_eq!(c.to_string(), "right,above,noflip", "at {t}");
            for (k, (&x, [lo, hi])) in j.iter().zip(rig.robot.limits_rad).enumerate() {
                assert!(x > lo && x < hi, "joint {} at {t}", k + 1);
            }
            // Both arrays inside the receiver box.
            let p = TruthSample::from_joints(&rig, t, j);
            for q in [p.wrist_m, p.tool_m] {
                let e = q + rig.base_origin_m;
                assert!(e.iter().all(|&x| x > 0.05 && x < 1.95), "{e}");
            }
        }
    }

    #[test]
    fn reach_demo_leaves_the_reach() {
        let rig = Rig::default();
        let r = &rig.robot;
        let reach = r.a2_m + r.a3_m.hypot(r.d4_m);
        let far = reach_dist(&rig, &super::reach(&rig, 2.5, 5.0));
        assert!((far - 1.12 * reach).abs() < 1e-9, "{far} vs {reach}");
        let stretched = reach_dist(&rig, &super::reach(&rig, 1.5, 5.0));
        assert!((stretched - reach).abs() < 1e-9);
    }

    fn reach_dist(rig: &Rig, t: &TruthSample) -> f64 {
        let d3 = rig.robot.d3_m;
        let q = t.wrist_m;
        (q.x * q.x + q.y * q.y - d3 * d3 + q.z * q.z).sqrt()
    }
}
