//! The rig: receiver positions, base origin, sensor, tool, arm and thresholds (docs/design.md §1).
//!
//! A rig file is TOML; it may give any subset of the keys of the built-in default
//! ([`DEFAULT_RIG_TOML`], printed by `ulmd rig`). Unknown keys and impossible rigs are
//! refused with the key named. From the receiver positions the rig derives the box
//! structure: which receivers are edge neighbours, and the 24 receiver triples the MUs use.

use std::path::Path;

use nalgebra::Vector3;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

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
    /// Cramer (1993): temperature, relative humidity, pressure and CO₂
    /// ([`crate::sensor::cramer_mps`]).
    Cramer,
    /// A fixed speed, m/s, whatever the temperature.
    Fixed(f64),
}

/// How the AU turns the MUs' estimates and the ranges into Q and P1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// Eqn 7 as the start, Gauss–Newton over all valid ranges, then the receiver whose
    /// leave-one-out studentised residual shows an echo is rejected (at least 4 kept) and
    /// the fit repeated.
    #[default]
    Robust,
    /// Eqn 7 as the start, Gauss–Newton over all valid ranges, no rejection.
    Lsq,
    /// The paper's AU: the average of the valid triple estimates (eqn 7), nothing more.
    Paper,
}

impl Solver {
    pub const ALL: [Solver; 3] = [Solver::Robust, Solver::Lsq, Solver::Paper];
    pub fn as_str(self) -> &'static str {
        match self {
            Solver::Robust => "robust",
            Solver::Lsq => "lsq",
            Solver::Paper => "paper",
        }
    }
}

impl std::str::FromStr for Solver {
    type Err = String;
    fn from_str(s: &str) -> Result<Solver, String> {
        match s {
            "robust" => Ok(Solver::Robust),
            "lsq" => Ok(Solver::Lsq),
            "paper" => Ok(Solver::Paper),
            _ => Err(format!("expected robust, lsq or paper, found {s:?}")),
        }
    }
}

/// Counter and speed-of-sound model (docs/design.md §1 `[sensor]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    pub clock_hz: f64,
    pub latency_counts: f64,
    pub max_count: u32,
    pub sound_speed: SoundSpeed,
    pub temperature_c: f64,
    /// Relative humidity, %, when the log has no `rh_pct` column (Cramer only).
    pub rh_pct: f64,
    /// Air pressure, kPa (Cramer only).
    pub pressure_kpa: f64,
    /// CO₂ mole fraction, ppm (Cramer only).
    pub co2_ppm: f64,
    /// The count noise the rig is stated to have, σ in counts: the scale of the AU's
    /// residual tests.
    pub noise_counts: f64,
    pub solver: Solver,
    /// Estimate the speed of sound per sample from the redundant ranges.
    pub fit_sound_speed: bool,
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
    /// How far the fitted air temperature may be from the logged one, °C.
    pub temperature_c: f64,
}

/// Column names of a count log (the `[log]` table).
#[derive(Debug, Clone, PartialEq)]
pub struct LogColumns {
    pub wrist: [String; RECEIVERS],
    pub tool: [String; RECEIVERS],
    pub time_s: String,
    pub temp_c: String,
    pub theta6_deg: String,
    pub rh_pct: String,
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
    /// The triples of each corner: `triples[corner]`, three each, 24 in all: with the
    /// corner's `neighbours` [nx, ny, nz], (corner, nx, ny), (corner, nx, nz), (corner, ny, nz).
    pub triples: [[Triple; 3]; RECEIVERS],
    /// Centre of the box, environment frame.
    pub centroid_m: Vector3<f64>,
    /// The triples' constants as the MUs read them per sample.
    pub lanes: TripleLanes,
}

/// Two f64 lanes, 16-byte aligned, so that a SIMD operation can take them straight from
/// memory.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(16))]
pub struct LanePair(pub [f64; 2]);

/// The slot in [`TripleLanes`] of corner `corner`'s triple `t` (`triples[corner][t]`):
/// corners in pairs, triple t of corners 2p and 2p + 1 side by side, so that one 32-byte
/// load takes a constant of one triple of two corners for both arrays.
pub const fn slot(corner: usize, t: usize) -> usize {
    6 * (corner / 2) + 2 * t + corner % 2
}

/// The constants of the 24 triples as the MUs read them per sample, computed once from
/// [`Triple`]. Structure of arrays: one array per quantity, `[slot(corner, t)]` for
/// `triples[corner][t]` (see [`slot`]); each value twice, for the two lanes (wrist array,
/// tool array) that run side by side, so a triple's constant is one load for both.
#[derive(Debug, Clone, PartialEq)]
pub struct TripleLanes {
    /// The triple's receivers (0-based, each below [`RECEIVERS`]): the corner (so
    /// `receivers[slot(corner, t)][0] == corner`), then the two neighbours.
    pub receivers: [[usize; 3]; TRIPLES],
    /// For each set of valid receivers (bit r for receiver r), the triples heard: bit 2k
    /// set where all three receivers of slot k are valid (bit 2k + 1 is left for the
    /// second array's, the table shifted by one).
    pub heard: [u64; 256],
    /// d², 1 / (2d), i² + j², 2i, 1 / (2j) (see [`Triple`]).
    pub d2_m2: [LanePair; TRIPLES],
    pub inv_2d_per_m: [LanePair; TRIPLES],
    pub ij2_m2: [LanePair; TRIPLES],
    pub two_i_m: [LanePair; TRIPLES],
    pub inv_2j_per_m: [LanePair; TRIPLES],
    /// The triple's origin and frame, `[component][k]`.
    pub origin_m: [[LanePair; TRIPLES]; 3],
    pub ex: [[LanePair; TRIPLES]; 3],
    pub ey: [[LanePair; TRIPLES]; 3],
    pub ez: [[LanePair; TRIPLES]; 3],
}

impl TripleLanes {
    fn of(triples: &[[Triple; 3]; RECEIVERS]) -> TripleLanes {
        let t = |k: usize| &triples[2 * (k / 6) + k % 2][k % 6 / 2];
        let f = |g: &dyn Fn(&Triple) -> f64| std::array::from_fn(|k| LanePair([g(t(k)); 2]));
        let v = |g: &dyn Fn(&Triple) -> Vector3<f64>| {
            std::array::from_fn(|c| std::array::from_fn(|k| LanePair([g(t(k))[c]; 2])))
        };
        // A bit per receiver of the triple.
        let mask: [u8; TRIPLES] =
            std::array::from_fn(|k| t(k).receivers.iter().fold(0, |m, &r| m | 1 << (r % RECEIVERS)));
        TripleLanes {
            receivers: std::array::from_fn(|k| t(k).receivers.map(|r| r % RECEIVERS)),
            heard: std::array::from_fn(|valid| {
                (0..TRIPLES)
                    .filter(|&k| valid as u8 & mask[k] == mask[k])
                    .fold(0, |bits, k| bits | 1 << (2 * k))
            }),
            d2_m2: f(&|t| t.d2_m2),
            inv_2d_per_m: f(&|t| t.inv_2d_per_m),
            ij2_m2: f(&|t| t.ij2_m2),
            // Exact (a power of two): the 2.0 * i of eqn 4 as `trilaterate` computes it.
            two_i_m: f(&|t| 2.0 * t.i_m),
            inv_2j_per_m: f(&|t| t.inv_2j_per_m),
            origin_m: v(&|t| t.origin_m),
            ex: v(&|t| t.ex),
            ey: v(&|t| t.ey),
            ez: v(&|t| t.ez),
        }
    }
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

// The file schema. The user's file is merged over the built-in one as TOML tables
// (`merge`), so every key is present, then deserialised once into these types; each field
// validates itself, so a bad value is refused at its own line and column.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigDoc {
    receivers: ReceiversDoc,
    base: BaseDoc,
    sensor: SensorDoc,
    tool: ToolDoc,
    robot: RobotDoc,
    thresholds: ThresholdsDoc,
    log: LogDoc,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReceiversDoc {
    #[serde(deserialize_with = "receiver_positions")]
    positions_m: [[f64; 3]; RECEIVERS],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BaseDoc {
    #[serde(deserialize_with = "point_m")]
    origin_m: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorDoc {
    #[serde(deserialize_with = "clock_hz")]
    clock_hz: f64,
    #[serde(deserialize_with = "non_negative")]
    latency_counts: f64,
    #[serde(deserialize_with = "max_count")]
    max_count: u32,
    sound_speed: SoundSpeed,
    #[serde(deserialize_with = "temperature_c")]
    temperature_c: f64,
    #[serde(deserialize_with = "rh_pct")]
    rh_pct: f64,
    #[serde(deserialize_with = "pressure_kpa")]
    pressure_kpa: f64,
    #[serde(deserialize_with = "co2_ppm")]
    co2_ppm: f64,
    #[serde(deserialize_with = "noise_counts")]
    noise_counts: f64,
    #[serde(deserialize_with = "solver")]
    solver: Solver,
    fit_sound_speed: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolDoc {
    #[serde(deserialize_with = "length_m")]
    length_m: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotDoc {
    #[serde(deserialize_with = "length_m")]
    a2_m: f64,
    #[serde(deserialize_with = "coordinate_m")]
    a3_m: f64,
    #[serde(deserialize_with = "coordinate_m")]
    d3_m: f64,
    #[serde(deserialize_with = "length_m")]
    d4_m: f64,
    #[serde(deserialize_with = "joint_limits")]
    limits_deg: [[f64; 2]; 6],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdsDoc {
    #[serde(deserialize_with = "threshold_m")]
    shoulder_m: f64,
    #[serde(deserialize_with = "threshold_m")]
    elbow_m: f64,
    #[serde(deserialize_with = "wrist_sin")]
    wrist_sin: f64,
    #[serde(deserialize_with = "threshold_m")]
    range_tolerance_m: f64,
    #[serde(deserialize_with = "temperature_tolerance_c")]
    temperature_c: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LogDoc {
    #[serde(deserialize_with = "eight_names")]
    wrist: [String; RECEIVERS],
    #[serde(deserialize_with = "eight_names")]
    tool: [String; RECEIVERS],
    #[serde(deserialize_with = "column_name")]
    time_s: String,
    #[serde(deserialize_with = "column_name")]
    temp_c: String,
    #[serde(deserialize_with = "column_name")]
    theta6_deg: String,
    #[serde(deserialize_with = "column_name")]
    rh_pct: String,
    #[serde(deserialize_with = "delimiter")]
    delimiter: u8,
}

/// Largest coordinate or length a rig may use, metres.
const MAX_SIZE_M: f64 = 1000.0;

/// A value within a plausible range for a lab rig: beyond it the arithmetic, not the
/// physics, would decide the result.
fn check_within(v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(format!("must be from {lo:e} to {hi:e} {unit}, found {v}"))
    }
}

/// Exactly `N` elements: a longer or shorter array is refused, not cut or padded.
fn exactly<const N: usize, T>(v: Vec<T>, what: &str) -> Result<[T; N], String> {
    let n = v.len();
    v.try_into().map_err(|_| format!("needs exactly {N} {what}, found {n}"))
}

// One deserialiser per kind of field; serde attaches the value's span to the error.
macro_rules! number_within {
    ($name:ident, $lo:expr, $hi:expr, $unit:expr) => {
        fn $name<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
            check_within(f64::deserialize(d)?, $lo, $hi, $unit).map_err(D::Error::custom)
        }
    };
}
number_within!(clock_hz, 1e3, 1e12, "Hz");
number_within!(length_m, 1e-3, MAX_SIZE_M, "m");
number_within!(coordinate_m, -MAX_SIZE_M, MAX_SIZE_M, "m");
number_within!(threshold_m, 0.0, MAX_SIZE_M, "m");
number_within!(temperature_tolerance_c, 0.0, 100.0, "°C");
// Cramer's validity (refused outside it): RH 0–100%, 75–102 kPa, CO₂ up to 1%.
number_within!(rh_pct, 0.0, 100.0, "%");
number_within!(pressure_kpa, 75.0, 102.0, "kPa (the range of Cramer 1993)");
number_within!(co2_ppm, 0.0, 10_000.0, "ppm (the range of Cramer 1993)");
// Above 1000 counts of noise a range is no measurement at a 1 MHz clock.
number_within!(noise_counts, 0.0, 1000.0, "counts");

fn solver<'de, D: Deserializer<'de>>(d: D) -> Result<Solver, D::Error> {
    String::deserialize(d)?.parse().map_err(D::Error::custom)
}

fn non_negative<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(D::Error::custom(format!("must be zero or positive, found {v}")))
    }
}

fn temperature_c<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    let range = crate::sensor::TEMPERATURE_RANGE_C;
    if range.contains(&v) {
        Ok(v)
    } else {
        Err(D::Error::custom(format!(
            "must be within {} to {} °C, found {v}",
            range.start(),
            range.end()
        )))
    }
}

fn wrist_sin<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    if v.is_finite() && (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        Err(D::Error::custom(format!("must be zero or more and below 1, found {v}")))
    }
}

fn max_count<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let v = i64::deserialize(d)?;
    u32::try_from(v)
        .ok()
        .filter(|&m| m >= 2)
        .ok_or_else(|| D::Error::custom(format!("must be an integer from 2 to {}, found {v}", u32::MAX)))
}

fn point<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let p: [f64; 3] = exactly(Vec::<f64>::deserialize(d)?, "coordinates (x, y, z)").map_err(D::Error::custom)?;
    for c in p {
        check_within(c, -MAX_SIZE_M, MAX_SIZE_M, "m").map_err(D::Error::custom)?;
    }
    Ok(p)
}

fn point_m<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    point(d)
}

fn receiver_positions<'de, D: Deserializer<'de>>(d: D) -> Result<[[f64; 3]; RECEIVERS], D::Error> {
    #[derive(Deserialize)]
    struct P(#[serde(deserialize_with = "point")] [f64; 3]);
    let v: Vec<P> = Vec::deserialize(d)?;
    let v: [P; RECEIVERS] = exactly(v, "positions, one per receiver").map_err(D::Error::custom)?;
    Ok(v.map(|p| p.0))
}

fn joint_limits<'de, D: Deserializer<'de>>(d: D) -> Result<[[f64; 2]; 6], D::Error> {
    let v: Vec<Vec<f64>> = Vec::deserialize(d)?;
    let pairs: [Vec<f64>; 6] = exactly(v, "[low, high] pairs, one per joint").map_err(D::Error::custom)?;
    let mut out = [[0.0; 2]; 6];
    for (k, p) in pairs.into_iter().enumerate() {
        let [lo, hi]: [f64; 2] =
            exactly(p, "numbers [low, high]").map_err(|m| D::Error::custom(format!("joint {}: {m}", k + 1)))?;
        if !(lo.is_finite() && hi.is_finite() && lo < hi && hi - lo <= 720.0) {
            return Err(D::Error::custom(format!(
                "joint {}: needs finite low < high spanning at most 720 degrees, found [{lo}, {hi}]",
                k + 1
            )));
        }
        out[k] = [lo, hi];
    }
    Ok(out)
}

/// A column name the log reader can match: it trims fields, so a name must be non-empty
/// and without surrounding whitespace.
fn check_name(name: String) -> Result<String, String> {
    if name.is_empty() || name.trim() != name {
        Err(format!(
            "a column name must be non-empty without surrounding spaces, found {name:?}"
        ))
    } else {
        Ok(name)
    }
}

fn column_name<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    check_name(String::deserialize(d)?).map_err(D::Error::custom)
}

fn eight_names<'de, D: Deserializer<'de>>(d: D) -> Result<[String; RECEIVERS], D::Error> {
    let v: Vec<String> = Vec::deserialize(d)?;
    let names: [String; RECEIVERS] = exactly(v, "column names, one per receiver").map_err(D::Error::custom)?;
    for n in &names {
        check_name(n.clone()).map_err(D::Error::custom)?;
    }
    Ok(names)
}

fn delimiter<'de, D: Deserializer<'de>>(d: D) -> Result<u8, D::Error> {
    let s = String::deserialize(d)?;
    match s.as_bytes() {
        // A digit, sign, point or letter would split the numbers themselves.
        [b] if b.is_ascii() && !b.is_ascii_alphanumeric() && !b"\"\n\r.+-_".contains(b) => Ok(*b),
        _ => Err(D::Error::custom(format!(
            "must be one ASCII character other than a letter, digit, quote, newline, '.', '+', '-' or '_', found {s:?}"
        ))),
    }
}

impl<'de> Deserialize<'de> for SoundSpeed {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<SoundSpeed, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = SoundSpeed;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("\"paper\", \"cramer\" or a speed in m/s")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<SoundSpeed, E> {
                match s {
                    "paper" => Ok(SoundSpeed::Paper),
                    "cramer" => Ok(SoundSpeed::Cramer),
                    _ => Err(E::custom(format!(
                        "must be \"paper\", \"cramer\" or a speed in m/s, found {s:?}"
                    ))),
                }
            }
            fn visit_f64<E: serde::de::Error>(self, c: f64) -> Result<SoundSpeed, E> {
                check_within(c, 1.0, 1e4, "m/s")
                    .map(SoundSpeed::Fixed)
                    .map_err(E::custom)
            }
            fn visit_i64<E: serde::de::Error>(self, c: i64) -> Result<SoundSpeed, E> {
                self.visit_f64(c as f64)
            }
            fn visit_u64<E: serde::de::Error>(self, c: u64) -> Result<SoundSpeed, E> {
                self.visit_f64(c as f64)
            }
        }
        d.deserialize_any(V)
    }
}

/// 1-based line and column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    // Spans are byte offsets at token starts; step back to a character boundary anyway.
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Moves every span of a parsed value by `by` bytes, so that spans of the built-in rig
/// never coincide with spans of the user's file in the merged document.
fn shift_spans<'a>(v: Spanned<DeValue<'a>>, by: usize) -> Spanned<DeValue<'a>> {
    let span = v.span();
    let value = match v.into_inner() {
        DeValue::Array(mut a) => {
            for item in a.iter_mut() {
                let taken = std::mem::replace(item, Spanned::new(0..0, DeValue::Boolean(false)));
                *item = shift_spans(taken, by);
            }
            DeValue::Array(a)
        }
        DeValue::Table(t) => DeValue::Table(shift_table(t, by)),
        other => other,
    };
    Spanned::new(span.start + by..span.end + by, value)
}

fn shift_table(t: DeTable<'_>, by: usize) -> DeTable<'_> {
    t.into_iter()
        .map(|(k, v)| {
            let ks = k.span();
            (
                Spanned::new(ks.start + by..ks.end + by, k.into_inner()),
                shift_spans(v, by),
            )
        })
        .collect()
}

/// The user's tables over the built-in ones: a key the user gives replaces the default's;
/// a table the user gives is merged key by key with the default's.
fn merge<'a>(user: &mut DeTable<'a>, default: DeTable<'a>) {
    for (k, dv) in default {
        match user.get_mut(k.get_ref().as_ref()) {
            None => {
                user.insert(k, dv);
            }
            Some(uv) => {
                if let (DeValue::Table(ut), DeValue::Table(_)) = (uv.get_mut(), dv.get_ref())
                    && let DeValue::Table(dt) = dv.into_inner()
                {
                    merge(ut, dt);
                }
            }
        }
    }
}

/// The dotted key whose key or value span holds byte `pos`: the deepest match.
fn key_at(table: &DeTable<'_>, pos: usize) -> Option<String> {
    let mut best: Option<(usize, String)> = None;
    fn walk(t: &DeTable<'_>, pos: usize, prefix: &str, depth: usize, best: &mut Option<(usize, String)>) {
        for (k, v) in t {
            let name = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            let (ks, vs) = (k.span(), v.span());
            let hit = ks.contains(&pos) || vs.contains(&pos) || (vs.is_empty() && vs.start == pos);
            if hit && best.as_ref().is_none_or(|(d, _)| depth >= *d) {
                *best = Some((depth, name.clone()));
            }
            if let DeValue::Table(inner) = v.get_ref() {
                walk(inner, pos, &name, depth + 1, best);
            }
        }
    }
    walk(table, pos, "", 0, &mut best);
    best.map(|(_, k)| k)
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

    /// Parses and validates rig TOML text; `origin` names it in errors, with the line and
    /// column of the offending value and its dotted key.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Rig, RigError> {
        let error = |at: Option<(usize, usize)>, key: Option<String>, message: String| RigError::Invalid {
            origin: origin.to_string(),
            at,
            key,
            message,
        };
        let mut user = DeTable::parse(text).map_err(|e| {
            error(
                e.span().map(|s| line_column(text, s.start)),
                None,
                e.message().trim_end().to_string(),
            )
        })?;
        // The built-in text always parses (a unit test says so); its spans are moved past
        // the user's text, so a position tells which of the two a value came from.
        let default = DeTable::parse(DEFAULT_RIG_TOML).map_err(|e| error(None, None, e.to_string()))?;
        let default = shift_table(default.into_inner(), text.len() + 1);
        merge(user.get_mut(), default);
        let merged = user.clone();
        let position = |pos: usize| -> Option<(usize, usize)> {
            // A position in the built-in rig is no place in the user's file.
            (pos <= text.len()).then(|| line_column(text, pos))
        };
        let span_of = |key: &str| -> Option<(usize, usize)> {
            let mut t = merged.get_ref();
            let mut parts = key.split('.').peekable();
            while let Some(p) = parts.next() {
                let v = t.get(p)?;
                if parts.peek().is_none() {
                    return position(v.span().start);
                }
                match v.get_ref() {
                    DeValue::Table(inner) => t = inner,
                    _ => return None,
                }
            }
            None
        };
        let doc = RigDoc::deserialize(toml::de::Deserializer::from(user)).map_err(|e| {
            let pos = e.span().map(|s| s.start);
            error(
                pos.and_then(position),
                pos.and_then(|p| key_at(merged.get_ref(), p)),
                e.message().trim_end().to_string(),
            )
        })?;
        Rig::from_doc(doc).map_err(|(key, message)| error(span_of(key), Some(key.to_string()), message))
    }

    /// The checks that involve more than one key.
    fn from_doc(doc: RigDoc) -> Result<Rig, (&'static str, String)> {
        let geometry = Geometry::from_positions(doc.receivers.positions_m.map(|p| Vector3::new(p[0], p[1], p[2])))
            .map_err(|e| match e {
                RigError::Invalid { message, .. } => ("receivers.positions_m", message),
                other => ("receivers.positions_m", other.to_string()),
            })?;
        let s = doc.sensor;
        if s.latency_counts >= f64::from(s.max_count) {
            return Err((
                "sensor.latency_counts",
                format!(
                    "must be below sensor.max_count ({}), found {}",
                    s.max_count, s.latency_counts
                ),
            ));
        }
        let log = LogColumns {
            wrist: doc.log.wrist,
            tool: doc.log.tool,
            time_s: doc.log.time_s,
            temp_c: doc.log.temp_c,
            theta6_deg: doc.log.theta6_deg,
            rh_pct: doc.log.rh_pct,
            delimiter: doc.log.delimiter,
        };
        let mut names: Vec<(&'static str, &str)> = log.wrist.iter().map(|n| ("log.wrist", n.as_str())).collect();
        names.extend(log.tool.iter().map(|n| ("log.tool", n.as_str())));
        names.extend([
            ("log.time_s", log.time_s.as_str()),
            ("log.temp_c", log.temp_c.as_str()),
            ("log.theta6_deg", log.theta6_deg.as_str()),
            ("log.rh_pct", log.rh_pct.as_str()),
        ]);
        for (k, (key, a)) in names.iter().enumerate() {
            if let Some((first, _)) = names[..k].iter().find(|(_, b)| b == a) {
                return Err((key, format!("column name {a:?} is given twice (also in {first})")));
            }
        }
        let o = doc.base.origin_m;
        let r = doc.robot;
        Ok(Rig {
            geometry,
            base_origin_m: Vector3::new(o[0], o[1], o[2]),
            sensor: Sensor {
                clock_hz: s.clock_hz,
                latency_counts: s.latency_counts,
                max_count: s.max_count,
                sound_speed: s.sound_speed,
                temperature_c: s.temperature_c,
                rh_pct: s.rh_pct,
                pressure_kpa: s.pressure_kpa,
                co2_ppm: s.co2_ppm,
                noise_counts: s.noise_counts,
                solver: s.solver,
                fit_sound_speed: s.fit_sound_speed,
            },
            tool_length_m: doc.tool.length_m,
            robot: Robot {
                a2_m: r.a2_m,
                a3_m: r.a3_m,
                d3_m: r.d3_m,
                d4_m: r.d4_m,
                limits_rad: r.limits_deg.map(|[lo, hi]| [lo.to_radians(), hi.to_radians()]),
            },
            thresholds: Thresholds {
                shoulder_m: doc.thresholds.shoulder_m,
                elbow_m: doc.thresholds.elbow_m,
                wrist_sin: doc.thresholds.wrist_sin,
                range_tolerance_m: doc.thresholds.range_tolerance_m,
                temperature_c: doc.thresholds.temperature_c,
            },
            log,
        })
    }
}

fn invalid(key: &str, message: impl Into<String>) -> RigError {
    RigError::Invalid {
        origin: String::new(),
        at: None,
        key: Some(key.to_string()),
        message: message.into(),
    }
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
        let lanes = TripleLanes::of(&triples);
        Ok(Geometry {
            positions_m,
            neighbours,
            triples,
            centroid_m,
            lanes,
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
        assert!(refused("[sensor]\nclock_hz = 0\n").starts_with("rig file t.toml:2:12: sensor.clock_hz"));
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
    fn arrays_of_the_wrong_length_are_refused_with_the_key_and_position() {
        // Today's serde arrays ignored extra elements; the file must say what it means.
        assert_eq!(
            refused("[base]\norigin_m = [1,1,1,999]\n"),
            "rig file t.toml:2:12: base.origin_m: needs exactly 3 coordinates (x, y, z), found 4"
        );
        let third = "[robot]\nlimits_deg = [[-160,160],[-45,225,9],[-225,45],[-110,170],[-100,100],[-266,266]]\n";
        assert_eq!(
            refused(third),
            "rig file t.toml:2:14: robot.limits_deg: joint 2: needs exactly 2 numbers [low, high], found 3"
        );
        let seven = "[robot]\nlimits_deg = [[-160,160],[-45,225],[-225,45],[-110,170],[-100,100],[-266,266],[0,1]]\n";
        assert!(
            refused(seven).contains("robot.limits_deg: needs exactly 6"),
            "{}",
            refused(seven)
        );
        let four_d = "[receivers]\npositions_m = [[0,0,0],[2,0,0],[2,2,0],[0,2,0],[0,0,2],[2,0,2],[2,2,2],[0,2,2,1]]\n";
        assert!(refused(four_d).starts_with("rig file t.toml:2:"), "{}", refused(four_d));
        assert!(refused(four_d).contains("receivers.positions_m: needs exactly 3 coordinates"));
        assert!(
            refused("[log]\ntool = [\"a\",\"b\",\"c\",\"d\",\"e\",\"f\",\"g\",\"h\",\"i\"]\n")
                .contains("log.tool: needs exactly 8")
        );
    }

    #[test]
    fn errors_carry_the_line_and_column_of_the_value_and_unknown_keys_are_named() {
        let text = "# lab rig\n[tool]\nlength_m = 0.1\n\n[sensor]\nmax_count = 65535\nclock_hz = -5\n";
        assert_eq!(
            refused(text),
            "rig file t.toml:7:12: sensor.clock_hz: must be from 1e3 to 1e12 Hz, found -5"
        );
        let e = refused("[sensor]\nclock_hz = 1e6\nclok_hz = 1e6\n");
        assert!(
            e.starts_with("rig file t.toml:3:1: sensor.clok_hz: unknown field `clok_hz`"),
            "{e}"
        );
        let e = refused("[sensor]\nclock_hz = \"fast\"\n");
        assert!(
            e.starts_with("rig file t.toml:2:12: sensor.clock_hz: invalid type"),
            "{e}"
        );
        // A cross-key check points at the key it names.
        let e = refused("[sensor]\nmax_count = 100\nlatency_counts = 100\n");
        assert!(
            e.starts_with("rig file t.toml:3:18: sensor.latency_counts: must be below"),
            "{e}"
        );
        let e = refused("[log]\ntemp_c = \"wrist3\"\n");
        assert!(
            e.starts_with("rig file t.toml:2:10: log.temp_c: column name \"wrist3\" is given twice"),
            "{e}"
        );
        // TOML that does not parse is positioned too.
        assert!(
            refused("[sensor\n").starts_with("rig file t.toml:1:"),
            "{}",
            refused("[sensor\n")
        );
    }

    #[test]
    fn column_names_and_delimiters_the_reader_could_not_use_are_refused() {
        assert!(refused("[log]\ntime_s = \" t\"\n").contains("log.time_s"));
        assert!(refused("[log]\ntime_s = \"\"\n").contains("log.time_s"));
        for d in [".", "-", "7", "a", "\\\"", ";;"] {
            assert!(
                refused(&format!("[log]\ndelimiter = \"{d}\"\n")).contains("log.delimiter"),
                "{d}"
            );
        }
        for d in [";", "\\t", "|", " "] {
            assert!(
                Rig::from_toml_str(&format!("[log]\ndelimiter = \"{d}\"\n"), "t").is_ok(),
                "{d}"
            );
        }
    }

    #[test]
    fn measured_positions_off_a_perfect_box_are_accepted() {
        let text = "[receivers]\npositions_m = [[0.01,0,0],[2.02,0,0.01],[2,1.98,0],[0,2,0],[0,0,2.03],[2,0,2],[2,2,2],[0,2,1.99]]\n";
        let rig = Rig::from_toml_str(text, "t").unwrap();
        assert_eq!(rig.geometry.neighbours[0], [1, 3, 4]);
    }
}
