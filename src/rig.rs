//! The rig: receiver positions, base origin, sensor, tool, arm and thresholds (docs/design.md §1).
//!
//! A rig file is TOML; it may give any subset of the keys of the built-in default
//! ([`DEFAULT_RIG_TOML`], printed by `ulmd rig`). Unknown keys and impossible rigs are
//! refused with the key named. From the receiver positions the rig derives the box
//! structure: which receivers are edge neighbours, and the 24 receiver triples the MUs use.

use std::path::Path;

use nalgebra::Vector3;
use serde::Deserialize;

use crate::error::RigError;

/// The built-in rig file, exactly as `ulmd rig` prints it.
pub const DEFAULT_RIG_TOML: &str = include_str!("default_rig.toml");

/// Number of receivers: one at each corner of the box.
pub const RECEIVERS: usize = 8;
/// Number of receiver triples: three per corner (the corner and two of its edge neighbours).
pub const TRIPLES: usize = 24;

/// How the speed of sound is obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SoundSpeed {
    /// Eqn 2: c = 331.4 · √(T_K / 273), T_K = temp_c + 273.15.
    Paper,
    /// A fixed speed, m/s, whatever the temperature.
    Fixed(f64),
}

/// Counter and speed-of-sound model (docs/design.md §1 `[sensor]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    pub clock_hz: f64,
    pub latency_counts: f64,
    pub max_count: u32,
    pub sound_speed: SoundSpeed,
    pub temperature_c: f64,
}

/// The PUMA-like arm in the convention of docs/equations.md §1 (eqns 11–31 as printed).
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    pub a2_m: f64,
    pub a3_m: f64,
    pub d3_m: f64,
    pub d4_m: f64,
    /// Joint limits θ1…θ6, radians, `[low, high]`.
    pub limits_rad: [[f64; 2]; 6],
}

/// Singularity and consistency thresholds (docs/equations.md §5).
#[derive(Debug, Clone, PartialEq)]
pub struct Thresholds {
    /// |k2| below this: shoulder singular.
    pub shoulder_m: f64,
    /// |k6| below this: elbow singular.
    pub elbow_m: f64,
    /// |S5| below this: wrist singular, θ4 holds its previous value.
    pub wrist_sin: f64,
    /// How far ranges may disagree before a triple is rejected.
    pub range_tolerance_m: f64,
}

/// Column names of a count log (the `[log]` table).
#[derive(Debug, Clone, PartialEq)]
pub struct LogColumns {
    pub wrist: [String; RECEIVERS],
    pub tool: [String; RECEIVERS],
    pub time_s: String,
    pub temp_c: String,
    pub theta6_deg: String,
    pub delimiter: u8,
}

/// One receiver triple: a corner receiver and two of its edge neighbours, with the frame
/// in which the three-sphere intersection is closed-form (eqns 3–5 generalised).
#[derive(Debug, Clone, PartialEq)]
pub struct Triple {
    /// Receiver indices (0-based): the corner, then the two neighbours.
    pub receivers: [usize; 3],
    /// Position of the corner receiver, environment frame, metres.
    pub origin_m: Vector3<f64>,
    /// Unit vector from the corner towards the first neighbour.
    pub ex: Vector3<f64>,
    /// Unit vector in the triple's plane, perpendicular to `ex`.
    pub ey: Vector3<f64>,
    /// Unit normal of the plane, pointing into the box (the root we take).
    pub ez: Vector3<f64>,
    /// Distance corner → first neighbour.
    pub d_m: f64,
    /// Second neighbour in the (ex, ey) frame.
    pub i_m: f64,
    pub j_m: f64,
    /// d², i² + j², 1 / (2d), 1 / (2j): the constant parts of eqns 3–4, computed once.
    pub d2_m2: f64,
    pub ij2_m2: f64,
    pub inv_2d_per_m: f64,
    pub inv_2j_per_m: f64,
}

/// The box structure derived from the receiver positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    pub positions_m: [Vector3<f64>; RECEIVERS],
    /// Edge neighbours of each receiver, ordered by axis (x, y, z).
    pub neighbours: [[usize; 3]; RECEIVERS],
    /// The triples of each corner: `triples[corner]`, three each, 24 in all.
    pub triples: [[Triple; 3]; RECEIVERS],
    /// Centre of the box, environment frame.
    pub centroid_m: Vector3<f64>,
}

/// A validated rig, SI units throughout.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    pub geometry: Geometry,
    /// Robot base origin in the environment frame: P_R = P_E − origin (eqn 6 corrected).
    pub base_origin_m: Vector3<f64>,
    pub sensor: Sensor,
    pub tool_length_m: f64,
    pub robot: Robot,
    pub thresholds: Thresholds,
    pub log: LogColumns,
}

impl Default for Rig {
    fn default() -> Self {
        Rig::from_toml_str(DEFAULT_RIG_TOML, "built-in rig").expect("the built-in rig is valid")
    }
}

// The file schema: every key optional, unknown keys refused. What a file leaves out is
// taken from the built-in default, parsed through the same schema.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    receivers: Option<ReceiversFile>,
    base: Option<BaseFile>,
    sensor: Option<SensorFile>,
    tool: Option<ToolFile>,
    robot: Option<RobotFile>,
    thresholds: Option<ThresholdsFile>,
    log: Option<LogFile>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReceiversFile {
    positions_m: Option<Vec<[f64; 3]>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct BaseFile {
    origin_m: Option<[f64; 3]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum SoundSpeedFile {
    Name(String),
    Fixed(f64),
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorFile {
    clock_hz: Option<f64>,
    latency_counts: Option<f64>,
    max_count: Option<i64>,
    sound_speed: Option<SoundSpeedFile>,
    temperature_c: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolFile {
    length_m: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    a2_m: Option<f64>,
    a3_m: Option<f64>,
    d3_m: Option<f64>,
    d4_m: Option<f64>,
    limits_deg: Option<Vec<[f64; 2]>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdsFile {
    shoulder_m: Option<f64>,
    elbow_m: Option<f64>,
    wrist_sin: Option<f64>,
    range_tolerance_m: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct LogFile {
    wrist: Option<Vec<String>>,
    tool: Option<Vec<String>>,
    time_s: Option<String>,
    temp_c: Option<String>,
    theta6_deg: Option<String>,
    delimiter: Option<String>,
}

fn invalid(key: &str, message: impl Into<String>) -> RigError {
    RigError::Invalid {
        origin: String::new(),
        key: key.to_string(),
        message: message.into(),
    }
}

fn finite(key: &str, v: f64) -> Result<f64, RigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be a finite number, found {v}")))
    }
}

fn positive(key: &str, v: f64) -> Result<f64, RigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be positive, found {v}")))
    }
}

/// A value within a plausible range for a lab rig: beyond it the arithmetic, not the
/// physics, would decide the result.
fn within(key: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, RigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be from {lo:e} to {hi:e} {unit}, found {v}")))
    }
}

/// Largest coordinate or length a rig may use, metres.
const MAX_SIZE_M: f64 = 1000.0;

fn non_negative(key: &str, v: f64) -> Result<f64, RigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be zero or positive, found {v}")))
    }
}

// Overlay: the file's value where it has one, else the default's.
macro_rules! pick {
    ($file:expr, $default:expr, $section:ident . $key:ident) => {
        $file
            .$section
            .as_ref()
            .and_then(|s| s.$key.clone())
            .or_else(|| $default.$section.as_ref().and_then(|s| s.$key.clone()))
            .ok_or_else(|| {
                invalid(
                    concat!(stringify!($section), ".", stringify!($key)),
                    "missing from the built-in default",
                )
            })?
    };
}

impl Rig {
    /// Reads and validates a rig file; keys it leaves out come from the default.
    pub fn from_path(path: &Path) -> Result<Rig, RigError> {
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Rig::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates rig TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Rig, RigError> {
        let file: RigFile = toml::from_str(text).map_err(|e| RigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        let default: RigFile = toml::from_str(DEFAULT_RIG_TOML).map_err(|e| RigError::Parse {
            origin: "built-in rig".to_string(),
            message: e.to_string(),
        })?;
        Rig::overlay(&file, &default).map_err(|e| match e {
            RigError::Invalid { key, message, .. } => RigError::Invalid {
                origin: origin.to_string(),
                key,
                message,
            },
            other => other,
        })
    }

    fn overlay(f: &RigFile, d: &RigFile) -> Result<Rig, RigError> {
        let positions: Vec<[f64; 3]> = pick!(f, d, receivers.positions_m);
        if positions.len() != RECEIVERS {
            return Err(invalid(
                "receivers.positions_m",
                format!("needs {RECEIVERS} positions, found {}", positions.len()),
            ));
        }
        let mut positions_m = [Vector3::zeros(); RECEIVERS];
        for (k, p) in positions.iter().enumerate() {
            for &c in p {
                within("receivers.positions_m", c, -MAX_SIZE_M, MAX_SIZE_M, "m")?;
            }
            positions_m[k] = Vector3::new(p[0], p[1], p[2]);
        }
        let geometry = Geometry::from_positions(positions_m)?;

        let origin: [f64; 3] = pick!(f, d, base.origin_m);
        for &c in &origin {
            within("base.origin_m", c, -MAX_SIZE_M, MAX_SIZE_M, "m")?;
        }

        let clock_hz = within("sensor.clock_hz", pick!(f, d, sensor.clock_hz), 1e3, 1e12, "Hz")?;
        let latency_counts = non_negative("sensor.latency_counts", pick!(f, d, sensor.latency_counts))?;
        let max_count_raw: i64 = pick!(f, d, sensor.max_count);
        let max_count = u32::try_from(max_count_raw).ok().filter(|&m| m >= 2).ok_or_else(|| {
            invalid(
                "sensor.max_count",
                format!("must be an integer from 2 to {}, found {max_count_raw}", u32::MAX),
            )
        })?;
        if latency_counts >= f64::from(max_count) {
            return Err(invalid(
                "sensor.latency_counts",
                format!("must be below sensor.max_count ({max_count}), found {latency_counts}"),
            ));
        }
        let sound_speed = match pick!(f, d, sensor.sound_speed) {
            SoundSpeedFile::Name(name) if name == "paper" => SoundSpeed::Paper,
            SoundSpeedFile::Name(name) => {
                return Err(invalid(
                    "sensor.sound_speed",
                    format!("must be \"paper\" or a speed in m/s, found \"{name}\""),
                ));
            }
            SoundSpeedFile::Fixed(c) => SoundSpeed::Fixed(within("sensor.sound_speed", c, 1.0, 1e4, "m/s")?),
        };
        let temperature_c = finite("sensor.temperature_c", pick!(f, d, sensor.temperature_c))?;
        if !crate::sensor::TEMPERATURE_RANGE_C.contains(&temperature_c) {
            return Err(invalid(
                "sensor.temperature_c",
                format!(
                    "must be within {:?} °C, found {temperature_c}",
                    crate::sensor::TEMPERATURE_RANGE_C
                ),
            ));
        }

        let tool_length_m = positive("tool.length_m", pick!(f, d, tool.length_m))?;
        within("tool.length_m", tool_length_m, 1e-3, MAX_SIZE_M, "m")?;

        let a2_m = positive("robot.a2_m", pick!(f, d, robot.a2_m))?;
        within("robot.a2_m", a2_m, 1e-3, MAX_SIZE_M, "m")?;
        let a3_m = within("robot.a3_m", pick!(f, d, robot.a3_m), -MAX_SIZE_M, MAX_SIZE_M, "m")?;
        let d3_m = within("robot.d3_m", pick!(f, d, robot.d3_m), -MAX_SIZE_M, MAX_SIZE_M, "m")?;
        let d4_m = positive("robot.d4_m", pick!(f, d, robot.d4_m))?;
        within("robot.d4_m", d4_m, 1e-3, MAX_SIZE_M, "m")?;
        let limits: Vec<[f64; 2]> = pick!(f, d, robot.limits_deg);
        if limits.len() != 6 {
            return Err(invalid(
                "robot.limits_deg",
                format!("needs 6 [low, high] pairs, found {}", limits.len()),
            ));
        }
        let mut limits_rad = [[0.0; 2]; 6];
        for (k, [lo, hi]) in limits.iter().copied().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi && hi - lo <= 720.0) {
                return Err(invalid(
                    "robot.limits_deg",
                    format!(
                        "joint {}: needs finite low < high spanning at most 720 degrees, found [{lo}, {hi}]",
                        k + 1
                    ),
                ));
            }
            limits_rad[k] = [lo.to_radians(), hi.to_radians()];
        }

        let thresholds = Thresholds {
            shoulder_m: within(
                "thresholds.shoulder_m",
                pick!(f, d, thresholds.shoulder_m),
                0.0,
                MAX_SIZE_M,
                "m",
            )?,
            elbow_m: within(
                "thresholds.elbow_m",
                pick!(f, d, thresholds.elbow_m),
                0.0,
                MAX_SIZE_M,
                "m",
            )?,
            wrist_sin: {
                let w = non_negative("thresholds.wrist_sin", pick!(f, d, thresholds.wrist_sin))?;
                if w >= 1.0 {
                    return Err(invalid("thresholds.wrist_sin", format!("must be below 1, found {w}")));
                }
                w
            },
            range_tolerance_m: within(
                "thresholds.range_tolerance_m",
                pick!(f, d, thresholds.range_tolerance_m),
                0.0,
                MAX_SIZE_M,
                "m",
            )?,
        };

        let log = LogColumns {
            wrist: eight_names("log.wrist", pick!(f, d, log.wrist))?,
            tool: eight_names("log.tool", pick!(f, d, log.tool))?,
            time_s: pick!(f, d, log.time_s),
            temp_c: pick!(f, d, log.temp_c),
            theta6_deg: pick!(f, d, log.theta6_deg),
            delimiter: {
                let s: String = pick!(f, d, log.delimiter);
                match s.as_bytes() {
                    [b] if b.is_ascii() && *b != b'"' && *b != b'\n' && *b != b'\r' => *b,
                    _ => {
                        return Err(invalid(
                            "log.delimiter",
                            format!("must be one ASCII character (not a quote or newline), found {s:?}"),
                        ));
                    }
                }
            },
        };
        let mut names: Vec<&str> = log.wrist.iter().chain(log.tool.iter()).map(String::as_str).collect();
        names.extend([log.time_s.as_str(), log.temp_c.as_str(), log.theta6_deg.as_str()]);
        for (k, a) in names.iter().enumerate() {
            if names[..k].contains(a) {
                return Err(invalid("log", format!("column name {a:?} is given twice")));
            }
        }

        Ok(Rig {
            geometry,
            base_origin_m: Vector3::new(origin[0], origin[1], origin[2]),
            sensor: Sensor {
                clock_hz,
                latency_counts,
                max_count,
                sound_speed,
                temperature_c,
            },
            tool_length_m,
            robot: Robot {
                a2_m,
                a3_m,
                d3_m,
                d4_m,
                limits_rad,
            },
            thresholds,
            log,
        })
    }
}

fn eight_names(key: &str, names: Vec<String>) -> Result<[String; RECEIVERS], RigError> {
    let n = names.len();
    names
        .try_into()
        .map_err(|_| invalid(key, format!("needs {RECEIVERS} column names, found {n}")))
}

/// How far (as a fraction of the shortest box edge) a receiver may sit from the corner of
/// the box its position implies. Measured rigs are never perfect boxes; beyond this the
/// neighbour structure is no longer meaningful.
pub const BOX_TOLERANCE: f64 = 0.15;

impl Geometry {
    /// Derives the box structure from measured receiver positions.
    ///
    /// Each receiver is assigned the corner (octant about the centroid) it sits in; the eight
    /// must take the eight corners. Neighbours are the receivers one box edge away, so any
    /// numbering works. Trilateration later uses the actual positions.
    pub fn from_positions(positions_m: [Vector3<f64>; RECEIVERS]) -> Result<Geometry, RigError> {
        const KEY: &str = "receivers.positions_m";
        let centroid_m = positions_m.iter().sum::<Vector3<f64>>() / RECEIVERS as f64;
        let mut octant = [0usize; RECEIVERS];
        let mut owner = [None::<usize>; RECEIVERS];
        for (k, p) in positions_m.iter().enumerate() {
            let mut o = 0;
            for axis in 0..3 {
                let off = p[axis] - centroid_m[axis];
                if off == 0.0 {
                    return Err(invalid(
                        KEY,
                        format!(
                            "receiver {} lies on a mid-plane of the box; the positions do not describe a box",
                            k + 1
                        ),
                    ));
                }
                if off > 0.0 {
                    o |= 1 << axis;
                }
            }
            if let Some(other) = owner[o] {
                return Err(invalid(
                    KEY,
                    format!(
                        "receivers {} and {} take the same corner of the box; the positions do not describe a box",
                        other + 1,
                        k + 1
                    ),
                ));
            }
            owner[o] = Some(k);
            octant[k] = o;
        }
        // Fit the axis-aligned box: mean low and high coordinate per axis.
        let mut low = Vector3::zeros();
        let mut high = Vector3::zeros();
        for (k, p) in positions_m.iter().enumerate() {
            for axis in 0..3 {
                if octant[k] & (1 << axis) != 0 {
                    high[axis] += p[axis] / 4.0;
                } else {
                    low[axis] += p[axis] / 4.0;
                }
            }
        }
        let edges = high - low;
        let shortest = edges.min();
        if shortest < 1e-3 {
            return Err(invalid(
                KEY,
                format!("the box has an edge of {shortest} m; receivers coincide"),
            ));
        }
        // The receiver farthest from the corner it stands for is the one to name.
        let mut worst = (0usize, 0.0f64);
        for (k, p) in positions_m.iter().enumerate() {
            let ideal = Vector3::from_fn(|axis, _| {
                if octant[k] & (1 << axis) != 0 {
                    high[axis]
                } else {
                    low[axis]
                }
            });
            let off = (p - ideal).norm();
            if off > worst.1 {
                worst = (k, off);
            }
        }
        let (k, off) = worst;
        if off > BOX_TOLERANCE * shortest {
            return Err(invalid(
                KEY,
                format!(
                    "receiver {} is {off:.3} m from the box corner it stands for (more than {:.0}% of the shortest edge, {shortest:.3} m)",
                    k + 1,
                    BOX_TOLERANCE * 100.0
                ),
            ));
        }
        let mut neighbours = [[0usize; 3]; RECEIVERS];
        for k in 0..RECEIVERS {
            for axis in 0..3 {
                neighbours[k][axis] = owner[octant[k] ^ (1 << axis)].expect("all corners are taken");
            }
        }
        let triples = std::array::from_fn(|c| {
            let [nx, ny, nz] = neighbours[c];
            [[nx, ny], [nx, nz], [ny, nz]].map(|[a, b]| make_triple(&positions_m, centroid_m, [c, a, b]))
        });
        Ok(Geometry {
            positions_m,
            neighbours,
            triples,
            centroid_m,
        })
    }

    /// All 24 triples, corner by corner.
    pub fn all_triples(&self) -> impl Iterator<Item = &Triple> {
        self.triples.iter().flatten()
    }
}

fn make_triple(p: &[Vector3<f64>; RECEIVERS], centroid: Vector3<f64>, receivers: [usize; 3]) -> Triple {
    let [c, a, b] = receivers;
    let origin_m = p[c];
    let to_a = p[a] - origin_m;
    let to_b = p[b] - origin_m;
    let d_m = to_a.norm();
    let ex = to_a / d_m;
    let i_m = ex.dot(&to_b);
    let perp = to_b - ex * i_m;
    let j_m = perp.norm();
    let ey = perp / j_m;
    let mut ez = ex.cross(&ey);
    // The root on the inner side of the triple's plane: ez points into the box.
    if ez.dot(&(centroid - origin_m)) < 0.0 {
        ez = -ez;
    }
    Triple {
        receivers,
        origin_m,
        ex,
        ey,
        ez,
        d_m,
        i_m,
        j_m,
        d2_m2: d_m * d_m,
        ij2_m2: i_m * i_m + j_m * j_m,
        inv_2d_per_m: 1.0 / (2.0 * d_m),
        inv_2j_per_m: 1.0 / (2.0 * j_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rig_parses_and_matches_design() {
        let rig = Rig::default();
        assert_eq!(rig.geometry.positions_m[6], Vector3::new(2.0, 2.0, 2.0));
        assert_eq!(rig.base_origin_m, Vector3::new(1.0, 1.0, 1.0));
        assert_eq!(rig.sensor.clock_hz, 1.0e6);
        assert_eq!(rig.sensor.max_count, 65535);
        assert_eq!(rig.robot.d3_m, -0.1505);
        assert_eq!(rig.tool_length_m, 0.10);
        assert_eq!(rig.log.wrist[2], "wrist3");
        // Receiver 1 at (0,0,0): neighbours 2 (x), 4 (y), 5 (z), in the numbering of docs/design.md §1.
        assert_eq!(rig.geometry.neighbours[0], [1, 3, 4]);
        assert_eq!(rig.geometry.neighbours[6], [7, 5, 2]);
    }

    #[test]
    fn every_triple_is_a_corner_and_two_of_its_neighbours_and_all_24_differ() {
        let g = Rig::default().geometry;
        let mut sets: Vec<[usize; 3]> = Vec::new();
        for t in g.all_triples() {
            let [c, a, b] = t.receivers;
            assert!(g.neighbours[c].contains(&a) && g.neighbours[c].contains(&b));
            let mut s = t.receivers;
            s.sort();
            assert!(!sets.contains(&s));
            sets.push(s);
            assert!(t.ez.dot(&(g.centroid_m - t.origin_m)) > 0.0);
        }
        assert_eq!(sets.len(), TRIPLES);
    }

    #[test]
    fn renumbered_receivers_give_the_same_neighbour_structure() {
        let d = Rig::default().geometry.positions_m;
        let perm = [6, 2, 0, 7, 1, 5, 3, 4];
        let g = Geometry::from_positions(perm.map(|k| d[k])).unwrap();
        for (new, &old) in perm.iter().enumerate() {
            let mut got: Vec<usize> = g.neighbours[new].iter().map(|&n| perm[n]).collect();
            let mut want = Rig::default().geometry.neighbours[old].to_vec();
            got.sort();
            want.sort();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn a_subset_file_overrides_only_its_keys() {
        let rig = Rig::from_toml_str("[tool]\nlength_m = 0.2\n", "t").unwrap();
        assert_eq!(rig.tool_length_m, 0.2);
        assert_eq!(rig.robot, Rig::default().robot);
    }

    fn refused(text: &str) -> String {
        Rig::from_toml_str(text, "t.toml").unwrap_err().to_string()
    }

    #[test]
    fn impossible_rigs_are_refused_with_the_key_named() {
        assert!(refused("[sensor]\nclock_hz = 0\n").contains("sensor.clock_hz"));
        assert!(refused("[sensor]\nclock_hz = 1e-300\n").contains("sensor.clock_hz"));
        assert!(refused("[base]\norigin_m = [1e300, 0, 0]\n").contains("base.origin_m"));
        assert!(refused("[sensor]\nclock_hz = 0\n").starts_with("rig file t.toml: sensor.clock_hz"));
        assert!(refused("[tool]\nlength_m = -0.1\n").contains("tool.length_m"));
        assert!(refused("[sensor]\nbogus = 1\n").contains("bogus"));
        assert!(refused("[nonsense]\n").contains("nonsense"));
        assert!(refused("[robot]\nd4_m = -1\n").contains("robot.d4_m"));
        assert!(refused("[sensor]\nsound_speed = \"fast\"\n").contains("sensor.sound_speed"));
        let coincident =
            "[receivers]\npositions_m = [[0,0,0],[0,0,0],[2,2,0],[0,2,0],[0,0,2],[2,0,2],[2,2,2],[0,2,2]]\n";
        assert!(refused(coincident).contains("receivers.positions_m"));
        let skewed =
            "[receivers]\npositions_m = [[0,0,0],[2,0,0],[2,2,0],[0,2,0],[0,0,2],[2,0,2],[1.2,1.2,1.2],[0,2,2]]\n";
        assert!(refused(skewed).contains("receivers.positions_m"));
        let one_off =
            "[receivers]\npositions_m = [[0,0,0],[2,0,0],[2,2,0],[0,2,0],[0,0,2],[2,0,2],[2,2,2],[0,2,3.5]]\n";
        assert!(refused(one_off).contains("receiver 8 is"), "{}", refused(one_off));
        assert!(refused("[log]\nwrist = [\"a\"]\n").contains("log.wrist"));
        assert!(
            refused("[robot]\nlimits_deg = [[10, -10],[0,1],[0,1],[0,1],[0,1],[0,1]]\n").contains("robot.limits_deg")
        );
    }

    #[test]
    fn measured_positions_off_a_perfect_box_are_accepted() {
        let text = "[receivers]\npositions_m = [[0.01,0,0],[2.02,0,0.01],[2,1.98,0],[0,2,0],[0,0,2.03],[2,0,2],[2,2,2],[0,2,1.99]]\n";
        let rig = Rig::from_toml_str(text, "t").unwrap();
        assert_eq!(rig.geometry.neighbours[0], [1, 3, 4]);
    }
}
