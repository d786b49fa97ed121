//! Output rows (docs/design.md §4): one per input sample, with the Cartesian trajectory (Q, P1,
//! orientation), the joint trajectory, labels, triple counts, spreads, status and flags.

use std::fmt;
use std::io::Write;

use nalgebra::Vector3;

use crate::kinematics::{self, Elbow, Shoulder, Wrist};
use crate::rig::{Rig, Solver, SoundSpeed};
use crate::select::{Outcome, Reliability, reliability};
use crate::sensor;
use crate::stages::average::ReceiverSet;
use crate::stages::{Sample, Solved};

/// Length unit of the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LengthUnit {
    /// Metres, 6 decimals (`_m` columns).
    #[default]
    M,
    /// Millimetres, 3 decimals (`_mm` columns).
    Mm,
}

/// Angle unit of the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AngleUnit {
    /// Degrees, 4 decimals (`_deg` columns).
    #[default]
    Deg,
    /// Radians, 6 decimals (`_rad` columns).
    Rad,
}

/// Units of an output table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Units {
    pub length: LengthUnit,
    pub angle: AngleUnit,
}

impl Units {
    /// The suffix of length columns: `m` or `mm`.
    pub fn length_suffix(&self) -> &'static str {
        self.length().0
    }
    /// The suffix of angle columns: `deg` or `rad`.
    pub fn angle_suffix(&self) -> &'static str {
        self.angle().0
    }
    /// Metres → the output unit, and its decimals.
    pub fn length_scale(&self) -> (f64, usize) {
        let (_, s, d) = self.length();
        (s, d)
    }
    /// Radians → the output unit, and its decimals.
    pub fn angle_scale(&self) -> (f64, usize) {
        let (_, s, d) = self.angle();
        (s, d)
    }
    fn length(&self) -> (&'static str, f64, usize) {
        match self.length {
            LengthUnit::M => ("m", 1.0, 6),
            LengthUnit::Mm => ("mm", 1000.0, 3),
        }
    }
    fn angle(&self) -> (&'static str, f64, usize) {
        match self.angle {
            AngleUnit::Deg => ("deg", 180.0 / std::f64::consts::PI, 4),
            AngleUnit::Rad => ("rad", 1.0, 6),
        }
    }
}

/// Which table: everything, or one of the two trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table {
    Combined,
    Cartesian,
    Joints,
}

/// `status` (docs/design.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    /// Solved, but see the flags.
    Flagged,
    /// No wrist fix, or out of reach.
    NoFix,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Flagged => "flagged",
            Status::NoFix => "no_fix",
        }
    }
}

/// The flags of a row, a bit each, written in this order.
pub const FLAG_NAMES: [&str; 12] = [
    "shoulder_singular",
    "elbow_singular",
    "wrist_singular",
    "joint_limit",
    "unreachable",
    "tool_no_fix",
    "inconsistent_ranges",
    "theta6_assumed",
    "reacquired",
    "receiver_rejected",
    "temperature_mismatch",
    "sound_speed_extrapolated",
];

/// A set of flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Flags(u16);

impl Flags {
    pub const SHOULDER_SINGULAR: Flags = Flags(1 << 0);
    pub const ELBOW_SINGULAR: Flags = Flags(1 << 1);
    pub const WRIST_SINGULAR: Flags = Flags(1 << 2);
    pub const JOINT_LIMIT: Flags = Flags(1 << 3);
    pub const UNREACHABLE: Flags = Flags(1 << 4);
    pub const TOOL_NO_FIX: Flags = Flags(1 << 5);
    pub const INCONSISTENT_RANGES: Flags = Flags(1 << 6);
    pub const THETA6_ASSUMED: Flags = Flags(1 << 7);
    /// The tracker started afresh from the candidates here.
    pub const REACQUIRED: Flags = Flags(1 << 8);
    /// The robust AU rejected a receiver's range as an echo (`*_rejected` names it).
    pub const RECEIVER_REJECTED: Flags = Flags(1 << 9);
    /// The fitted air temperature is further from the logged one than the rig allows.
    pub const TEMPERATURE_MISMATCH: Flags = Flags(1 << 10);
    /// Cramer's equation used outside the 0–30 °C it was fitted over.
    pub const SOUND_SPEED_EXTRAPOLATED: Flags = Flags(1 << 11);

    pub fn set(&mut self, flag: Flags, on: bool) {
        if on {
            self.0 |= flag.0;
        }
    }
    /// The flags set, as indices into [`FLAG_NAMES`].
    pub fn indices(self) -> impl Iterator<Item = usize> {
        (0..FLAG_NAMES.len()).filter(move |k| self.0 & (1 << k) != 0)
    }
    pub fn contains(self, flag: Flags) -> bool {
        self.0 & flag.0 == flag.0
    }
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The flags that make a solved row `flagged`: all but the informational
    /// `theta6_assumed` (without an encoder every row has it).
    pub fn warrant_attention(self) -> bool {
        self.0 & !Flags::THETA6_ASSUMED.0 != 0
    }
}

impl fmt::Display for Flags {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (k, name) in FLAG_NAMES.iter().enumerate() {
            if self.0 & (1 << k) != 0 {
                if !first {
                    f.write_str(";")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        Ok(())
    }
}

/// One output row, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub time_s: f64,
    pub wrist_m: Option<Vector3<f64>>,
    pub tool_m: Option<Vector3<f64>>,
    /// φ, γ, ψ of eqn 32, radians.
    pub euler_rad: Option<[f64; 3]>,
    pub theta_rad: [Option<f64>; 6],
    pub shoulder: Option<Shoulder>,
    pub elbow: Option<Elbow>,
    pub wrist: Option<Wrist>,
    pub wrist_triples: u8,
    pub tool_triples: u8,
    pub wrist_spread_m: Option<f64>,
    pub tool_spread_m: Option<f64>,
    pub status: Status,
    pub flags: Flags,
    /// RMS range residual of the AU's final fit, metres.
    pub wrist_residual_m: Option<f64>,
    pub tool_residual_m: Option<f64>,
    /// Receivers the robust AU rejected.
    pub wrist_rejected: ReceiverSet,
    pub tool_rejected: ReceiverSet,
    /// The speed of sound used, m/s: fitted, or from the logged air.
    pub sound_speed_mps: f64,
    /// The air temperature the fitted speed implies, °C.
    pub temp_est_c: Option<f64>,
}

impl Row {
    /// Assembles the row of one sample from what the stages computed and what selection
    /// chose. A row that cannot be solved keeps its time, triple counts, status and flags;
    /// its other numeric fields are empty.
    pub fn new(rig: &Rig, sample: &Sample, solved: &Solved, outcome: &Outcome) -> Row {
        Measured::new(rig, sample, solved, &reliability(rig, solved)).select(rig, outcome)
    }
}

/// What a row takes from the five stages, before selection: all of it but the joints,
/// labels and the flags selection adds. Computed beside the stages (in parallel), so
/// that only this, not the stages' whole output, waits for the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// The row's fields that selection leaves as they are (those it fills are not
    /// kept: this waits for the tracker's lag, and is copied along the pipeline).
    time_s: f64,
    wrist_triples: u8,
    tool_triples: u8,
    /// The flags of the stages; selection adds its own.
    flags: Flags,
    wrist_residual_m: Option<f64>,
    tool_residual_m: Option<f64>,
    wrist_rejected: ReceiverSet,
    tool_rejected: ReceiverSet,
    sound_speed_mps: f64,
    temp_est_c: Option<f64>,
    /// The wrist fix and the IJU's singularity flags, when Q was in reach.
    located: Option<Located>,
    /// The tool fix.
    tool: Option<(Vector3<f64>, f64)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Located {
    wrist_m: Vector3<f64>,
    spread_m: f64,
    shoulder_singular: bool,
    elbow_singular: bool,
}

impl Measured {
    /// The row's measured part; `reliability` is the row's own ([`reliability`], which
    /// its observation has already made).
    pub fn new(rig: &Rig, sample: &Sample, solved: &Solved, reliability: &Reliability) -> Measured {
        let av = &solved.averaged;
        let paper = rig.sensor.solver == Solver::Paper;
        let mut flags = Flags::default();
        // The paper's solver: triples whose spheres miss each other (the tracker's own
        // reliability test). The refined solvers: the residual of the final fit against
        // the stated count noise. Both: |P1 − Q| off the tool length.
        let inconsistent = if paper {
            reliability.inconsistent_ranges
        } else {
            let offset_off = match (av.wrist.fix, av.tool.fix) {
                (Some(q), Some(p1)) => {
                    ((p1.base_m - q.base_m).norm() - rig.tool_length_m).abs() > rig.thresholds.range_tolerance_m
                }
                _ => false,
            };
            av.wrist.residual_excess || av.tool.residual_excess || offset_off
        };
        flags.set(Flags::INCONSISTENT_RANGES, inconsistent);
        flags.set(Flags::TOOL_NO_FIX, av.tool.fix.is_none());
        flags.set(
            Flags::RECEIVER_REJECTED,
            !(av.wrist.rejected_receivers.is_empty() && av.tool.rejected_receivers.is_empty()),
        );
        let sound_speed_mps = av.fitted_speed_mps.unwrap_or(solved.sound_speed_mps);
        let air = rig.sensor.air(sample.temp_c, sample.rh_pct);
        let temp_est_c = av
            .fitted_speed_mps
            .and_then(|c| sensor::temperature_for_speed_c(rig.sensor.sound_speed, c, &air));
        flags.set(
            Flags::TEMPERATURE_MISMATCH,
            temp_est_c.is_some_and(|t| (t - sample.temp_c).abs() > rig.thresholds.temperature_c),
        );
        flags.set(
            Flags::SOUND_SPEED_EXTRAPOLATED,
            rig.sensor.sound_speed == SoundSpeed::Cramer
                && !sensor::CRAMER_TEMPERATURE_RANGE_C.contains(&sample.temp_c),
        );
        let located = match (av.wrist.fix, &solved.arm) {
            (Some(q), Some(Ok(arms))) => Some(Located {
                wrist_m: q.base_m,
                spread_m: q.spread_m,
                shoulder_singular: arms.shoulder_singular,
                elbow_singular: arms.elbow_singular,
            }),
            _ => None,
        };
        Measured {
            time_s: sample.time_s,
            wrist_triples: av.wrist.triples,
            tool_triples: av.tool.triples,
            flags,
            wrist_residual_m: av.wrist.residual_m,
            tool_residual_m: av.tool.residual_m,
            wrist_rejected: av.wrist.rejected_receivers,
            tool_rejected: av.tool.rejected_receivers,
            sound_speed_mps,
            temp_est_c,
            located,
            tool: av.tool.fix.map(|p1| (p1.base_m, p1.spread_m)),
        }
    }

    /// The whole row, with what selection chose.
    #[inline]
    pub fn select(&self, _rig: &Rig, outcome: &Outcome) -> Row {
        // The row is written once, at the end (built up and returned early, it was
        // built aside and copied into place).
        let mut flags = self.flags;
        let solved = match (outcome, self.located) {
            (Outcome::Solved(c), Some(q)) => Some((c, q)),
            (Outcome::Unreachable(_), _) => {
                flags.set(Flags::UNREACHABLE, true);
                None
            }
            // No wrist fix: nothing was solved.
            _ => None,
        };
        let mut euler_rad = None;
        let mut status = Status::NoFix;
        if let Some((chosen, q)) = solved {
            if let [Some(t1), Some(t2), Some(t3), Some(t4), Some(t5), Some(t6)] = chosen.joints() {
                let rotation = kinematics::rotation06(&[t1, t2, t3, t4, t5, t6]);
                euler_rad = Some(kinematics::euler_zxz(&rotation));
            }
            let notes = chosen.notes;
            flags.set(
                Flags::SHOULDER_SINGULAR,
                q.shoulder_singular || notes.shoulder_ambiguous,
            );
            flags.set(Flags::ELBOW_SINGULAR, q.elbow_singular || notes.elbow_ambiguous);
            flags.set(Flags::WRIST_SINGULAR, chosen.wrist_singular || notes.wrist_ambiguous);
            flags.set(Flags::JOINT_LIMIT, !chosen.feasible);
            flags.set(Flags::TOOL_NO_FIX, chosen.wrist.is_none());
            flags.set(Flags::THETA6_ASSUMED, chosen.theta6_assumed);
            flags.set(Flags::REACQUIRED, notes.reacquired);
            flags.set(Flags::INCONSISTENT_RANGES, notes.spread_outlier);
            status = if flags.warrant_attention() {
                Status::Flagged
            } else {
                Status::Ok
            };
        }
        let tool = solved.and(self.tool);
        Row {
            time_s: self.time_s,
            wrist_m: solved.map(|(_, q)| q.wrist_m),
            tool_m: tool.map(|(p1, _)| p1),
            euler_rad,
            theta_rad: solved.map_or([None; 6], |(c, _)| c.joints()),
            shoulder: solved.map(|(c, _)| c.shoulder),
            elbow: solved.map(|(c, _)| c.elbow),
            wrist: solved.and_then(|(c, _)| c.wrist),
            wrist_triples: self.wrist_triples,
            tool_triples: self.tool_triples,
            wrist_spread_m: solved.map(|(_, q)| q.spread_m),
            tool_spread_m: tool.map(|(_, spread)| spread),
            status,
            flags,
            wrist_residual_m: self.wrist_residual_m,
            tool_residual_m: self.tool_residual_m,
            wrist_rejected: self.wrist_rejected,
            tool_rejected: self.tool_rejected,
            sound_speed_mps: self.sound_speed_mps,
            temp_est_c: self.temp_est_c,
        }
    }
}

/// What a column of an output table holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Field {
    Time,
    Wrist(usize),
    Tool(usize),
    Euler(usize),
    Theta(usize),
    Shoulder,
    Elbow,
    WristLabel,
    WristTriples,
    ToolTriples,
    WristSpread,
    ToolSpread,
    Status,
    Flags,
    WristResidual,
    ToolResidual,
    WristRejected,
    ToolRejected,
    SoundSpeed,
    TempEst,
}

/// Which tables a column is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum In {
    All,
    /// The combined table and the Cartesian one.
    Cartesian,
    /// The combined table and the joints one.
    Joints,
}

/// Every column, in order, and the tables it is in: the one list the header, the CSV and
/// TSV rows and the JSON objects all come from. The paper's 25 come first; the robust AU's
/// columns follow them, so the paper's keep their places (`--solver paper` reproduces
/// them byte for byte).
const COLUMNS: [(Field, In); 31] = [
    (Field::Time, In::All),
    (Field::Wrist(0), In::Cartesian),
    (Field::Wrist(1), In::Cartesian),
    (Field::Wrist(2), In::Cartesian),
    (Field::Tool(0), In::Cartesian),
    (Field::Tool(1), In::Cartesian),
    (Field::Tool(2), In::Cartesian),
    (Field::Euler(0), In::Cartesian),
    (Field::Euler(1), In::Cartesian),
    (Field::Euler(2), In::Cartesian),
    (Field::Theta(0), In::Joints),
    (Field::Theta(1), In::Joints),
    (Field::Theta(2), In::Joints),
    (Field::Theta(3), In::Joints),
    (Field::Theta(4), In::Joints),
    (Field::Theta(5), In::Joints),
    (Field::Shoulder, In::Joints),
    (Field::Elbow, In::Joints),
    (Field::WristLabel, In::Joints),
    (Field::WristTriples, In::Cartesian),
    (Field::ToolTriples, In::Cartesian),
    (Field::WristSpread, In::Cartesian),
    (Field::ToolSpread, In::Cartesian),
    (Field::Status, In::All),
    (Field::Flags, In::All),
    (Field::WristResidual, In::Cartesian),
    (Field::ToolResidual, In::Cartesian),
    (Field::WristRejected, In::Cartesian),
    (Field::ToolRejected, In::Cartesian),
    (Field::SoundSpeed, In::Cartesian),
    (Field::TempEst, In::Cartesian),
];

/// The fields of a table's columns, in order.
fn fields(table: Table) -> Vec<Field> {
    COLUMNS
        .iter()
        .filter(|(_, t)| {
            matches!(
                (t, table),
                (In::All, _) | (_, Table::Combined) | (In::Cartesian, Table::Cartesian) | (In::Joints, Table::Joints)
            )
        })
        .map(|(f, _)| *f)
        .collect()
}

fn name(field: Field, units: Units) -> String {
    let (l, a) = (units.length_suffix(), units.angle_suffix());
    const XYZ: [&str; 3] = ["x", "y", "z"];
    match field {
        Field::Time => "time_s".into(),
        Field::Wrist(k) => format!("wrist_{}_{l}", XYZ[k]),
        Field::Tool(k) => format!("tool_{}_{l}", XYZ[k]),
        Field::Euler(k) => format!("{}_{a}", ["phi", "gamma", "psi"][k]),
        Field::Theta(k) => format!("theta{}_{a}", k + 1),
        Field::Shoulder => "shoulder".into(),
        Field::Elbow => "elbow".into(),
        Field::WristLabel => "wrist".into(),
        Field::WristTriples => "wrist_triples".into(),
        Field::ToolTriples => "tool_triples".into(),
        Field::WristSpread => format!("wrist_spread_{l}"),
        Field::ToolSpread => format!("tool_spread_{l}"),
        Field::Status => "status".into(),
        Field::Flags => "flags".into(),
        Field::WristResidual => format!("wrist_residual_{l}"),
        Field::ToolResidual => format!("tool_residual_{l}"),
        Field::WristRejected => "wrist_rejected".into(),
        Field::ToolRejected => "tool_rejected".into(),
        Field::SoundSpeed => "sound_speed_mps".into(),
        Field::TempEst => "temp_est_c".into(),
    }
}

/// How a table is written: its columns, units and format, with every constant piece of a
/// row (separators, JSON keys, labels, the empty value) laid out once, here.
///
/// A row is written in two passes: first each column's value becomes a [`Text`] (the
/// numbers four at a time in AVX2 lanes where the CPU has them), then the texts are
/// stored one after another, two words each, into a window of the row's room taken with
/// one bounds check. A row with a value that takes no text (a number past eight digits
/// but the time, several flags or one past sixteen bytes, rejected receivers) is written
/// field by field instead.
#[derive(Debug, Clone)]
pub struct Layout {
    columns: Vec<Column>,
    writer: crate::table::Writer,
    /// How the numbers become texts, lane by lane.
    lanes: Lanes,
    /// Each label a row may hold as its column's text: `[first, second, none]` (status:
    /// ok, flagged, no_fix).
    shoulder: [Text; 3],
    elbow: [Text; 3],
    wrist: [Text; 3],
    status: [Text; 3],
    /// No value, as a column's text.
    empty: Text,
    /// The flags column without a flag, and with each flag alone (`None`: too long for
    /// a text).
    no_flags: Text,
    one_flag: [Option<Text>; FLAG_NAMES.len()],
    /// The separator a column's text starts with in CSV and TSV (JSON's is in the
    /// column's prefix, with its key): `(byte, 1)`, or `(0, 0)` for none.
    separator: (u64, u64),
    /// Around text: nothing, or JSON's quote (the field by field writer).
    quote: &'static [u8],
    /// The end of a row: the newline (and JSON's closing brace).
    end: Piece,
    /// The slots ([`slot`]) the table's columns read, a bit each.
    used: u64,
    /// Whether every column's prefix is its separator or nothing (CSV, TSV: the texts
    /// hold it; JSON's keys are stored before them).
    short: bool,
}

/// A column of a layout.
#[derive(Debug, Clone)]
struct Column {
    field: Field,
    /// What comes before the value: the separator and, for JSON, the key (the first
    /// column's opens the object).
    prefix: Piece,
    /// Where its text is among a row's ([`slot`]).
    slot: u8,
}

/// A column's value as it is written, up to sixteen bytes: the first eight (`head`),
/// and the eight from `split` (at most 8) on (`tail`), each a word, little-endian; `len`
/// bytes in all. A number's head is its sign and integer digits (with digits after them
/// that its tail overwrites), its tail the point and the decimals. In CSV and TSV a text
/// starts with its column's separator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Text {
    head: u64,
    tail: u64,
    split: u64,
    len: u64,
}

impl Text {
    /// `bytes` as a text; `None` past sixteen bytes.
    fn of(bytes: &[u8]) -> Option<Text> {
        let mut b = [0; 16];
        b.get_mut(..bytes.len())?.copy_from_slice(bytes);
        let (head, tail) = b.split_at(8);
        Some(Text {
            head: u64::from_le_bytes(head.try_into().ok()?),
            tail: u64::from_le_bytes(tail.try_into().ok()?),
            split: 8,
            len: bytes.len() as u64,
        })
    }

    /// The bytes of the text.
    fn bytes(&self) -> ([u8; 24], usize) {
        let mut b = [0; 24];
        let split = (self.split & 15) as usize;
        b[..8].copy_from_slice(&self.head.to_le_bytes());
        b[split..split + 8].copy_from_slice(&self.tail.to_le_bytes());
        (b, (self.len as usize).min(16))
    }
}

/// The texts of a row's columns, slot by slot ([`slot`]): head, tail, and split and
/// length in the first two bytes of a word (so that each is a byte's load when stored);
/// and the slots whose value takes no text (bit k: slot k), which the field by field
/// writer writes.
#[derive(Debug, Clone)]
struct Texts {
    head: [u64; SLOTS],
    tail: [u64; SLOTS],
    split_len: [u64; SLOTS],
    slow: u64,
    /// The slots of a flags column with more than a text holds and of receivers
    /// rejected, a bit each, which the row's store writes in place.
    in_place: u64,
}

impl Texts {
    fn new() -> Texts {
        Texts {
            head: [0; SLOTS],
            tail: [0; SLOTS],
            split_len: [0; SLOTS],
            slow: 0,
            in_place: 0,
        }
    }

    #[inline(always)]
    fn set(&mut self, slot: usize, text: &Text) {
        let k = slot % SLOTS;
        (self.head[k], self.tail[k]) = (text.head, text.tail);
        self.split_len[k] = text.split | text.len << 8;
    }

    fn get(&self, slot: u8) -> Text {
        let k = usize::from(slot);
        Text {
            head: self.head[k],
            tail: self.tail[k],
            split: self.split_len[k] & 0xff,
            len: self.split_len[k] >> 8 & 0xff,
        }
    }
}

/// Room for a row's texts: the numbers' lanes first (slot = [`number_index`]), then the
/// other columns'; as many as a byte counts, so that a column's slot needs no bounds check.
const SLOTS: usize = 256;

/// The numbers a row holds ([`numbers`]), up to a multiple of four.
const LANES: usize = 24;

/// Where a field's text is among a row's.
fn slot(field: Field) -> usize {
    number_index(field).unwrap_or(match field {
        Field::Shoulder => LANES,
        Field::Elbow => LANES + 1,
        Field::WristLabel => LANES + 2,
        Field::WristTriples => LANES + 3,
        Field::ToolTriples => LANES + 4,
        Field::Status => LANES + 5,
        Field::Flags => LANES + 6,
        Field::WristRejected => LANES + 7,
        _ => LANES + 8,
    })
}

/// A row's room past the positions a row of texts reaches (a power of two: a test checks
/// every layout), so that a position taken modulo that power needs no bounds check: a
/// prefix's window, or a text's two words (its split a byte).
const ROOM_PAST: usize = 256 + WINDOW;
/// A row's room in CSV and TSV (at most 16 bytes a column), and in JSON (keys too).
const SHORT_ROOM: usize = 1024 + ROOM_PAST;
const LONG_ROOM: usize = 2048 + ROOM_PAST;
/// Zeroed bytes made ahead of the rows at a time, beyond a row's room: a few rows',
/// below the 2 KiB from which glibc's memset turns to `rep stosb`, which callgrind counts
/// a byte at a time.
const AHEAD_BYTES: usize = 1024;

/// How each lane of a row's numbers ([`numbers`]) becomes a text, a value a lane: SI →
/// the column's unit and 10^decimals (the two factors [`fixed_into`] multiplies by, in its
/// order), and what the decimals and the separator make of the digits. The time's lane
/// has no separator (it is the first column).
#[derive(Debug, Clone, PartialEq)]
struct Lanes {
    scale: [f64; LANES],
    pow10: [f64; LANES],
    decimals: [u64; LANES],
    /// The separator's byte (or 0), and its length in bits (8 or 0).
    separator: [u64; LANES],
    separator_bits: [u64; LANES],
    /// What the AVX2 lanes take from the decimals d, made once: the byte of the digit
    /// before the point (0xff), of eight; the bits before the decimals, 8·(8 − d); and
    /// split and length when all eight digits are written, without a sign, each in its
    /// byte (as in [`Texts`]).
    point_digit: [u64; LANES],
    tail_bits: [u64; LANES],
    split_len: [u64; LANES],
    /// The text of no value: the separator, then nothing or null ([`Lanes::empty`]).
    empty_head: [u64; LANES],
    empty_split_len: [u64; LANES],
}

impl Lanes {
    /// Lane `k`'s text of no value.
    fn empty(&self, k: usize) -> Text {
        let k = k % LANES;
        Text {
            head: self.empty_head[k],
            tail: 0,
            split: self.empty_split_len[k] & 0xff,
            len: self.empty_split_len[k] >> 8,
        }
    }
}

impl Layout {
    pub fn new(table: Table, units: Units, format: crate::table::Format) -> Layout {
        let fields = fields(table);
        let names: Vec<String> = fields.iter().map(|f| name(*f, units)).collect();
        // What table::Writer writes around the values: `{`, separators, `"name":` keys,
        // quotes around text, null for no value, `}` and the newline.
        let json = format == crate::table::Format::Jsonl;
        let separator: &[u8] = match format {
            crate::table::Format::Tsv => b"\t",
            _ => b",",
        };
        let columns: Vec<Column> = (fields.iter().zip(&names).enumerate())
            .map(|(k, (&field, name))| {
                let lead: &[u8] = match (k, json) {
                    (0, true) => b"{",
                    (0, false) => b"",
                    (_, _) => separator,
                };
                let key = if json { format!("\"{name}\":") } else { String::new() };
                Column {
                    field,
                    prefix: Piece::of(&[lead, key.as_bytes()]),
                    slot: slot(field) as u8,
                }
            })
            .collect();
        // The lanes past the numbers (NaN, no value) as the sound speed's.
        let mut lanes = Lanes {
            scale: [1.0; LANES],
            pow10: [POW10[3]; LANES],
            decimals: [3; LANES],
            separator: [0; LANES],
            separator_bits: [0; LANES],
            point_digit: [0; LANES],
            tail_bits: [0; LANES],
            split_len: [0; LANES],
            empty_head: [0; LANES],
            empty_split_len: [0; LANES],
        };
        let separator = if json { (0, 0) } else { (u64::from(separator[0]), 1) };
        for field in COLUMNS.map(|(f, _)| f) {
            let Some(k) = number_index(field) else { continue };
            let (scale, decimals) = match field {
                Field::Time => (1.0, 6),
                Field::Wrist(_)
                | Field::Tool(_)
                | Field::WristSpread
                | Field::ToolSpread
                | Field::WristResidual
                | Field::ToolResidual => units.length_scale(),
                Field::Euler(_) | Field::Theta(_) => units.angle_scale(),
                _ => (1.0, 3),
            };
            // A number's head holds its separator, sign and integer digits, at most
            // eight bytes: at least two decimals of eight digits. (A test checks them.)
            lanes.scale[k] = scale;
            lanes.pow10[k] = POW10[decimals];
            lanes.decimals[k] = decimals as u64;
            if field != Field::Time {
                (lanes.separator[k], lanes.separator_bits[k]) = (separator.0, 8 * separator.1);
            }
        }
        let none = if json {
            (u64::from_le_bytes(*b"null\0\0\0\0"), 4)
        } else {
            (0, 0)
        };
        for k in 0..LANES {
            let (d, separator_bytes) = (lanes.decimals[k], lanes.separator_bits[k] / 8);
            lanes.point_digit[k] = 0xff << (8 * (7 - d));
            lanes.tail_bits[k] = 8 * (8 - d);
            let split = separator_bytes + 8 - d;
            lanes.split_len[k] = split | (split + 1 + d) << 8;
            lanes.empty_head[k] = none.0 << lanes.separator_bits[k] | lanes.separator[k];
            lanes.empty_split_len[k] = 8 | (separator_bytes + none.1) << 8;
        }
        let quote: &'static [u8] = if json { b"\"" } else { b"" };
        let none: &'static [u8] = if json { b"null" } else { b"" };
        // A column's text: its separator, and `parts` (every one fits: a test checks them).
        let sep = [separator.0 as u8];
        let sep = &sep[..separator.1 as usize];
        let text_of = |parts: &[&[u8]]| Text::of(&[&[sep], parts].concat().concat());
        let text = |parts: &[&[u8]]| text_of(parts).unwrap_or_default();
        let label = |s: &str| text(&[quote, s.as_bytes(), quote]);
        let labels = |l: [&str; 2]| [label(l[0]), label(l[1]), text(&[none])];
        Layout {
            short: !json,
            used: columns.iter().fold(0, |m, c| m | 1 << c.slot),
            columns,
            writer: crate::table::Writer::new(format, names),
            lanes,
            shoulder: labels([Shoulder::Right, Shoulder::Left].map(Shoulder::as_str)),
            elbow: labels([Elbow::Above, Elbow::Below].map(Elbow::as_str)),
            wrist: labels([Wrist::NoFlip, Wrist::Flip].map(Wrist::as_str)),
            status: [Status::Ok, Status::Flagged, Status::NoFix].map(|s| label(s.as_str())),
            empty: text(&[none]),
            no_flags: label(""),
            one_flag: FLAG_NAMES.map(|s| text_of(&[quote, s.as_bytes(), quote])),
            separator,
            quote,
            end: Piece::of(&[if json { b"}\n" } else { b"\n" }]),
        }
    }

    /// The column names, in order.
    pub fn names(&self) -> &[String] {
        self.writer.names()
    }

    /// The header (with its newline); nothing for JSON lines.
    pub fn header(&self, out: &mut Vec<u8>) {
        self.writer.header(out);
    }

    /// Appends one row (with its newline).
    pub fn row(&self, out: &mut Vec<u8>, row: &Row) {
        self.rows(out, std::slice::from_ref(row));
    }

    /// Appends rows (each with its newline).
    pub fn rows(&self, out: &mut Vec<u8>, rows: &[Row]) {
        let mut texts = Texts::new();
        let mut end = out.len();
        for row in rows {
            self.texts(row, &mut texts);
            let stored = (texts.slow & self.used == 0)
                .then(|| match (self.short, texts.in_place & self.used != 0) {
                    (true, false) => self.store::<true, false, SHORT_ROOM>(out, end, &texts, row),
                    (true, true) => self.store::<true, true, SHORT_ROOM>(out, end, &texts, row),
                    (false, false) => self.store::<false, false, LONG_ROOM>(out, end, &texts, row),
                    (false, true) => self.store::<false, true, LONG_ROOM>(out, end, &texts, row),
                })
                .flatten();
            match stored {
                Some(len) => end += len,
                None => {
                    out.truncate(end);
                    self.fields(out, row, &texts);
                    end = out.len();
                }
            }
        }
        out.truncate(end);
    }

    /// The texts of a row's values, into `texts`.
    #[inline(always)]
    fn texts(&self, row: &Row, texts: &mut Texts) {
        texts.slow = number_texts(&numbers(row), &self.lanes, texts);
        // The time past 100 s has more than eight digits: its own text, up to 10^8 s.
        if texts.slow & 1 != 0
            && let Some(t) = time_text(row.time_s)
        {
            texts.set(0, &t);
            texts.slow &= !1;
        }
        let label = |texts: &mut Texts, field, table: &[Text; 3], k: Option<usize>| {
            texts.set(slot(field), &table[k.unwrap_or(2) % 3]);
        };
        label(texts, Field::Shoulder, &self.shoulder, row.shoulder.map(|s| s as usize));
        label(texts, Field::Elbow, &self.elbow, row.elbow.map(|e| e as usize));
        label(texts, Field::WristLabel, &self.wrist, row.wrist.map(|w| w as usize));
        label(texts, Field::Status, &self.status, Some(row.status as usize));
        texts.set(slot(Field::WristTriples), &byte_text(row.wrist_triples, self.separator));
        texts.set(slot(Field::ToolTriples), &byte_text(row.tool_triples, self.separator));
        // One flag or none (nearly every row: theta6_assumed) as a text; several, and the
        // receivers rejected, written in place by the store.
        let bits = row.flags.0 & ((1 << FLAG_NAMES.len()) - 1);
        let flags = match bits {
            0 => Some(&self.no_flags),
            _ if bits & (bits - 1) == 0 => self.one_flag[bits.trailing_zeros() as usize % FLAG_NAMES.len()].as_ref(),
            _ => None,
        };
        texts.set(slot(Field::Flags), flags.unwrap_or(&self.empty));
        texts.in_place = u64::from(flags.is_none()) << slot(Field::Flags);
        for (field, set) in [
            (Field::WristRejected, row.wrist_rejected),
            (Field::ToolRejected, row.tool_rejected),
        ] {
            texts.set(slot(field), &self.empty);
            texts.in_place |= u64::from(!set.is_empty()) << slot(field);
        }
    }

    /// Stores the texts of a row's columns one after another at `end` of `out`, each as
    /// two words (after its prefix's window unless `SHORT`, where the texts hold it), and
    /// the row's end, in zeroed room of `ROOM` bytes taken with one bounds check (one
    /// capacity check a row, not one a byte; each byte is zeroed once, not once a row);
    /// returns the row's length. Positions are taken modulo the room's power of two, which
    /// changes none: a row of texts fits it, its flags and receivers written in place too
    /// (`IN_PLACE`: some are, [`Self::in_place`]).
    #[inline(always)]
    fn store<const SHORT: bool, const IN_PLACE: bool, const ROOM: usize>(
        &self,
        out: &mut Vec<u8>,
        end: usize,
        texts: &Texts,
        row: &Row,
    ) -> Option<usize> {
        let mask = ROOM - ROOM_PAST - 1;
        if out.len() - end < ROOM {
            out.resize(end + ROOM + AHEAD_BYTES, 0);
        }
        let room = out.get_mut(end..)?.first_chunk_mut::<ROOM>()?;
        let mut pos = 0;
        for col in &self.columns {
            if !SHORT {
                let at = pos & mask;
                room[at..at + WINDOW].copy_from_slice(&col.prefix.bytes);
                pos = at + col.prefix.len;
            }
            let (k, at) = (usize::from(col.slot), pos & mask);
            if IN_PLACE && texts.in_place >> k & 1 != 0 {
                pos = self.in_place::<SHORT, ROOM>(room, at, mask, col.field, row);
                continue;
            }
            room[at..at + 8].copy_from_slice(&texts.head[k].to_le_bytes());
            let [split, len, ..] = texts.split_len[k].to_le_bytes();
            let tail = at + usize::from(split);
            room[tail..tail + 8].copy_from_slice(&texts.tail[k].to_le_bytes());
            pos = at + usize::from(len);
        }
        let at = pos & mask;
        room[at..at + WINDOW].copy_from_slice(&self.end.bytes);
        Some(at + self.end.len)
    }

    /// The flags (several, or one longer than a text) or the receivers rejected (some) of
    /// `row`, as `field` says, at `at` of `room`, after the column's prefix (in CSV and TSV
    /// the separator its text would hold, written here); returns the position after them.
    /// Each name with the `;` after it is stored as a window, the `;` after the last one
    /// overwritten by what follows; a receiver is one digit (there are eight).
    #[inline]
    fn in_place<const SHORT: bool, const ROOM: usize>(
        &self,
        room: &mut [u8; ROOM],
        mut at: usize,
        mask: usize,
        field: Field,
        row: &Row,
    ) -> usize {
        const { assert!(crate::rig::RECEIVERS < 10) };
        if SHORT {
            room[at] = self.separator.0 as u8;
            at += self.separator.1 as usize;
        }
        // JSON's quote (nothing in CSV and TSV: the byte is overwritten).
        let quote = self.quote.len();
        room[at] = b'"';
        at += quote;
        if field == Field::Flags {
            let mut bits = row.flags.0 & ((1 << FLAG_NAMES.len()) - 1);
            while bits != 0 {
                let piece = &FLAG_PIECES[bits.trailing_zeros() as usize % FLAG_NAMES.len()];
                let a = at & mask;
                room[a..a + WINDOW].copy_from_slice(&piece.bytes);
                at = a + piece.len;
                bits &= bits - 1;
            }
        } else {
            let set = if field == Field::WristRejected {
                row.wrist_rejected
            } else {
                row.tool_rejected
            };
            for r in set.iter() {
                let a = at & mask;
                room[a] = b'1' + r as u8;
                room[a + 1] = b';';
                at = a + 2;
            }
        }
        // Over the last `;`.
        let a = (at - 1) & mask;
        room[a] = b'"';
        a + quote
    }

    /// Appends a row field by field: each value's text where it has one, else the value
    /// itself (the numbers by [`push_fixed`]).
    #[cold]
    fn fields(&self, out: &mut Vec<u8>, row: &Row, texts: &Texts) {
        let numbers = numbers(row);
        for col in &self.columns {
            let slow = (texts.slow | texts.in_place) >> col.slot & 1 != 0;
            // CSV's and TSV's texts start with their separator, the prefix.
            if slow || !self.short {
                out.extend_from_slice(&col.prefix.bytes[..col.prefix.len]);
            }
            if !slow {
                let (bytes, len) = texts.get(col.slot).bytes();
                out.extend_from_slice(&bytes[..len]);
                continue;
            }
            match col.field {
                Field::Flags => {
                    out.extend_from_slice(self.quote);
                    for (n, k) in row.flags.indices().enumerate() {
                        if n > 0 {
                            out.push(b';');
                        }
                        out.extend_from_slice(FLAG_NAMES[k].as_bytes());
                    }
                    out.extend_from_slice(self.quote);
                }
                Field::WristRejected | Field::ToolRejected => {
                    let set = if col.field == Field::WristRejected {
                        row.wrist_rejected
                    } else {
                        row.tool_rejected
                    };
                    out.extend_from_slice(self.quote);
                    for (k, r) in set.iter().enumerate() {
                        if k > 0 {
                            out.push(b';');
                        }
                        push_uint(out, r as u64 + 1);
                    }
                    out.extend_from_slice(self.quote);
                }
                // A number past its text's eight digits (slow only when finite).
                _ => {
                    let k = usize::from(col.slot) % LANES;
                    let v = numbers.get(k).copied().unwrap_or(f64::NAN) * self.lanes.scale[k];
                    push_fixed(out, v, self.lanes.decimals[k] as usize);
                }
            }
        }
        out.extend_from_slice(&self.end.bytes[..self.end.len]);
    }
}

/// Where [`numbers`] puts a field's number; `None` for a field that is not a number.
fn number_index(field: Field) -> Option<usize> {
    match field {
        Field::Time => Some(0),
        Field::Wrist(i) => Some(1 + i),
        Field::Tool(i) => Some(4 + i),
        Field::Euler(i) => Some(7 + i),
        Field::Theta(i) => Some(10 + i),
        Field::WristSpread => Some(16),
        Field::ToolSpread => Some(17),
        Field::WristResidual => Some(18),
        Field::ToolResidual => Some(19),
        Field::SoundSpeed => Some(20),
        Field::TempEst => Some(21),
        _ => None,
    }
}

/// The numbers of a row, SI units, in [`number_index`] order; NaN where there is none,
/// written as no value like any number that is not finite (and in the lanes past the
/// numbers). Taken out of the row once, so that each column's number is one load, not a
/// match on its field and an `Option`.
#[inline]
fn numbers(row: &Row) -> [f64; LANES] {
    let none = f64::NAN;
    let [wx, wy, wz] = row.wrist_m.map_or([none; 3], |p| [p.x, p.y, p.z]);
    let [tx, ty, tz] = row.tool_m.map_or([none; 3], |p| [p.x, p.y, p.z]);
    let [phi, gamma, psi] = row.euler_rad.unwrap_or([none; 3]);
    let [t1, t2, t3, t4, t5, t6] = row.theta_rad.map(|t| t.unwrap_or(none));
    [
        row.time_s,
        wx,
        wy,
        wz,
        tx,
        ty,
        tz,
        phi,
        gamma,
        psi,
        t1,
        t2,
        t3,
        t4,
        t5,
        t6,
        row.wrist_spread_m.unwrap_or(none),
        row.tool_spread_m.unwrap_or(none),
        row.wrist_residual_m.unwrap_or(none),
        row.tool_residual_m.unwrap_or(none),
        row.sound_speed_mps,
        row.temp_est_c.unwrap_or(none),
        none,
        none,
    ]
}

/// The bytes a piece or a number is copied in: a fixed size, so each copy is a few vector
/// moves, not a call to memcpy.
const WINDOW: usize = 32;

/// A short constant text (a separator with a JSON key, a label, a flag's name), padded to
/// a window so that it is copied whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Piece {
    bytes: [u8; WINDOW],
    /// Below the window's size.
    len: usize,
}

impl Piece {
    /// `parts` one after another. Every piece is a column name and a few bytes around it,
    /// all shorter than the window (a test checks them all); past it they would be cut.
    const fn of(parts: &[&[u8]]) -> Piece {
        let mut bytes = [0; WINDOW];
        let mut len = 0;
        let mut p = 0;
        while p < parts.len() {
            let mut k = 0;
            while k < parts[p].len() && len < WINDOW - 1 {
                bytes[len] = parts[p][k];
                len += 1;
                k += 1;
            }
            p += 1;
        }
        Piece { bytes, len }
    }
}

/// Each flag's name with the `;` that follows it when another does (the store's, for a
/// flags column it writes in place).
static FLAG_PIECES: [Piece; FLAG_NAMES.len()] = {
    let mut t = [Piece::of(&[]); FLAG_NAMES.len()];
    let mut k = 0;
    while k < t.len() {
        t[k] = Piece::of(&[FLAG_NAMES[k].as_bytes(), b";"]);
        k += 1;
    }
    t
};

/// Appends a whole number.
pub(crate) fn push_uint(out: &mut Vec<u8>, n: u64) {
    let mut w = [0; WINDOW];
    let len = uint_into(&mut w, n);
    push_window(out, &w, len);
}

/// Appends the first `len` bytes of `w`: the whole window in one fixed-size copy, cut back.
#[inline]
fn push_window(out: &mut Vec<u8>, w: &[u8; WINDOW], len: usize) {
    let start = out.len();
    out.extend_from_slice(w);
    out.truncate(start + len);
}

/// '0' in each byte.
const ZEROS: u64 = 0x3030_3030_3030_3030;

/// The eight decimal digits of `n < 10^8` (leading zeros included), a digit's value a
/// byte, the most significant in the lowest byte (so in order, stored little-endian).
/// The two halves of four digits go into the two 32-bit lanes of one word, then each
/// splits into two lanes of two digits, then of one, dividing by multiplying with a
/// reciprocal in every lane at once (P. Khuong's method): no division, no table, no loop.
#[inline]
fn digits8(n: u64) -> u64 {
    let halves = (n / 10_000) | ((n % 10_000) << 32);
    // x·10486 >> 20 = x / 100 for x < 43 699 (each lane is below 10 000).
    let hundreds = ((halves * 10_486) >> 20) & ((0x7f << 32) | 0x7f);
    let pairs = ((halves - 100 * hundreds) << 16) | hundreds;
    // x·103 >> 10 = x / 10 for x < 179 (each lane is below 100).
    let tens = ((pairs * 103) >> 10) & 0x000f_000f_000f_000f;
    tens | ((pairs - 10 * tens) << 8)
}

/// The decimal digits of `m < 10^16` in ASCII, sixteen with leading zeros, the most
/// significant in the lowest byte; and how many of them count (from the first that is not
/// a leading zero; at least one).
#[inline]
fn digits16(m: u64) -> (u128, usize) {
    let (high, low) = (m / 100_000_000, m % 100_000_000);
    // Most numbers written have eight digits or fewer: the first eight are zeros then.
    let first = if high == 0 { 0 } else { digits8(high) };
    let digits = u128::from(first) | (u128::from(digits8(low)) << 64);
    // Leading zeros are the zero bytes at the low end; the last digit counts even if 0.
    let zeros = (digits | (1 << 120)).trailing_zeros() as usize / 8;
    let ascii = digits + (u128::from(ZEROS) | (u128::from(ZEROS) << 64));
    (ascii, 16 - zeros)
}

/// Writes `n` at the start of `w`; returns its length (at most 20).
#[inline]
fn uint_into(w: &mut [u8; WINDOW], n: u64) -> usize {
    const E16: u64 = 10_000_000_000_000_000;
    let (ascii, len) = digits16(n % E16);
    if n < E16 {
        w[..16].copy_from_slice(&(ascii >> (8 * (16 - len))).to_le_bytes());
        return len;
    }
    // Up to four digits more in front (u64::MAX has twenty), then all sixteen.
    let (head, k) = digits16(n / E16);
    w[..16].copy_from_slice(&(head >> (8 * (16 - k))).to_le_bytes());
    let k = k & 15;
    w[k..k + 16].copy_from_slice(&ascii.to_le_bytes());
    k + 16
}

/// 10^k for the decimals the fast path of [`push_fixed`] takes.
const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// `|v·10^d|` must stay below this for the fast path: exactly the numbers that round
/// (half away from zero) below 10^15, so that their digits fit a window and `v·10^d` is
/// an integer exactly where it matters. (It is a double: 10^15 is below 2^50, where the
/// spacing is 1/8.)
const FAST_LIMIT: f64 = 999_999_999_999_999.5;

/// Rounds half away from zero, like `f64::round` (a libm call on the baseline x86-64),
/// for `|x| < 2^52`: x plus the largest double below ½ (with x's sign), truncated. With
/// n the integer part of |x|: when its fraction is below ½ the sum stays more than half a
/// spacing under n + 1, so it rounds below it; from ½ on it is at most 2^-54 under n + 1,
/// at most half the spacing there, so it rounds to it (the one tie, 1 − 2^-54, to the
/// even 1), and it stays below n + 1.5.
#[inline]
fn round_half_away(x: f64) -> i64 {
    (x + (0.5 - f64::EPSILON / 4.0).copysign(x)) as i64
}

/// [`push_fixed`]'s fast path for `D ≤ 9` decimals, at the start of `w`: the length
/// written, or `None` when `|v·10^D|` does not round below 10^15 (NaN and infinities
/// included). The rounded number of units in the last place is converted to digits once;
/// the integer part is stored from its first digit on and the point with the decimals
/// after it, each as one store. The decimals are a constant, so that every shift by
/// them is one.
#[inline(always)]
fn fixed_into<const D: usize>(w: &mut [u8; WINDOW], v: f64) -> Option<usize> {
    const { assert!(D < POW10.len()) };
    let x = v * POW10[D];
    // Not below the limit: NaN too.
    if x.abs().partial_cmp(&FAST_LIMIT) != Some(std::cmp::Ordering::Less) {
        return None;
    }
    let n = round_half_away(x);
    let m = n.unsigned_abs();
    let sign = usize::from(n < 0);
    w[0] = b'-';
    if m < 100_000_000 && D < 8 {
        // Eight digits at most (every number a row holds but the time after 100 s): the
        // same in one word.
        let digits8 = digits8(m);
        let zeros = (digits8 | (1 << 56)).trailing_zeros() as usize / 8;
        let ascii = digits8 + ZEROS;
        let digits = (8 - zeros).max(D + 1);
        w[sign..sign + 8].copy_from_slice(&(ascii >> (8 * (8 - digits))).to_le_bytes());
        if D == 0 {
            return Some(sign + digits);
        }
        let point = sign + digits - D;
        let fraction = ((ascii >> (8 * (8 - D))) << 8) | u64::from(b'.');
        w[point..point + 8].copy_from_slice(&fraction.to_le_bytes());
        return Some(sign + digits + 1);
    }
    let (ascii, significant) = digits16(m);
    // At least one digit before the point (0.0012); at most 15 (m < 10^15, D ≤ 9).
    let digits = significant.max(D + 1) & 15;
    w[sign..sign + 16].copy_from_slice(&(ascii >> (8 * (16 - digits))).to_le_bytes());
    if D == 0 {
        return Some(sign + digits);
    }
    // Over what the first store wrote past the integer part.
    let point = (sign + digits - D) & 15;
    let fraction = ((ascii >> (8 * (16 - D))) << 8) | u128::from(b'.');
    w[point..point + 16].copy_from_slice(&fraction.to_le_bytes());
    Some(sign + digits + 1)
}

/// `|v·10^d|` must stay below this for a number's [`Text`]: exactly the numbers that round
/// (half away from zero) below 10^8, to eight digits (as [`FAST_LIMIT`] for 10^15; the
/// spacing is 2^-26 there).
const PAIR_LIMIT: f64 = 99_999_999.5;

/// The texts of a row's numbers, lane by lane into `texts` ([`number_text`] of each), four
/// at a time in AVX2 lanes where the CPU has them; returns the lanes whose number is
/// finite but takes no text (bit k: lane k).
#[inline(always)]
fn number_texts(numbers: &[f64; LANES], lanes: &Lanes, texts: &mut Texts) -> u64 {
    #[cfg(target_arch = "x86_64")]
    if avx2::available() {
        // SAFETY: the CPU has AVX2 (just tested).
        return unsafe { avx2::number_texts(numbers, lanes, texts) };
    }
    scalar_number_texts(numbers, lanes, texts)
}

/// [`number_texts`] a lane at a time: the reference of the AVX2 lanes, and the path of
/// other CPUs.
fn scalar_number_texts(numbers: &[f64; LANES], lanes: &Lanes, texts: &mut Texts) -> u64 {
    let mut slow = 0;
    for (k, &v) in numbers.iter().enumerate() {
        let (text, finite) = number_text(v, lanes, k);
        texts.set(k, &text);
        slow |= u64::from(finite) << k;
    }
    slow
}

/// The text of lane `k`'s number `v` (SI) times the lane's scale, as [`fixed_into`] writes
/// it, when its rounded units in the last place have eight digits or fewer (every number a
/// row holds but the time past 100 s); else no value ([`Lanes::empty`]), and whether `v`
/// is finite (then the
/// field by field writer writes it). The same float operations as [`fixed_into`] (v·scale,
/// then ·10^d, then [`round_half_away`]).
fn number_text(v: f64, lanes: &Lanes, k: usize) -> (Text, bool) {
    let k = k % LANES;
    let d = lanes.decimals[k];
    let x = v * lanes.scale[k] * lanes.pow10[k];
    // Not below the limit: NaN too.
    let fast = x.abs() < PAIR_LIMIT;
    if !fast {
        return (lanes.empty(k), v.is_finite());
    }
    let n = round_half_away(x);
    let sign = u64::from(n < 0);
    let digits = digits8(n.unsigned_abs());
    let ascii = digits + ZEROS;
    // The leading zeros, but for the d + 1 digits that are always written (0.0012).
    let lead = u64::from((digits | 1 << (8 * (7 - d))).trailing_zeros() / 8);
    let mut head = ascii >> (8 * lead);
    if sign == 1 {
        head = head << 8 | u64::from(b'-');
    }
    let split = lanes.separator_bits[k] / 8 + sign + (8 - d - lead);
    let text = Text {
        head: head << lanes.separator_bits[k] | lanes.separator[k],
        tail: (ascii >> (8 * (8 - d))) << 8 | u64::from(b'.'),
        split,
        len: split + 1 + d,
    };
    (text, false)
}

/// The time's text with its six decimals, as [`fixed_into`] writes it, when its sign and
/// digits before the point are eight bytes or fewer (below 10^8 s, or 10^7 s before 0):
/// for the times [`number_text`] leaves (from 100 s on). No separator: the time is the
/// first column.
fn time_text(t: f64) -> Option<Text> {
    let x = t * POW10[6];
    // Not below the limit: NaN too.
    let fast = x.abs() < FAST_LIMIT;
    if !fast {
        return None;
    }
    let n = round_half_away(x);
    let sign = u64::from(n < 0);
    let (whole, fraction) = (n.unsigned_abs() / 1_000_000, n.unsigned_abs() % 1_000_000);
    if whole >= 100_000_000 / 10u64.pow(sign as u32) {
        return None;
    }
    let digits = digits8(whole);
    // The leading zeros, but for the one before the point.
    let lead = u64::from((digits | 1 << 56).trailing_zeros() / 8);
    let mut head = (digits + ZEROS) >> (8 * lead);
    if sign == 1 {
        head = head << 8 | u64::from(b'-');
    }
    let split = sign + 8 - lead;
    Some(Text {
        head,
        // The six decimals are the last six of eight digits.
        tail: ((digits8(fraction) + ZEROS) >> 16) << 8 | u64::from(b'.'),
        split,
        len: split + 7,
    })
}

/// [`number_texts`] in AVX2: [`number_text`] of four lanes at once, the same float
/// operations in each, the digits as [`digits8`] makes them in a word, in each lane.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::{LANES, Lanes, PAIR_LIMIT, Texts};

    /// Whether this CPU has AVX2 (the macro caches its answer).
    #[inline]
    pub(super) fn available() -> bool {
        is_x86_feature_detected!("avx2")
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn number_texts(numbers: &[f64; LANES], lanes: &Lanes, texts: &mut Texts) -> u64 {
        // SAFETY, for the loads and stores: each reads or writes the four elements k..k+4
        // of an array (a slice of them, bounds checked), with the unaligned loads and
        // stores that ask no alignment.
        let pd = |a: &[f64], k: usize| unsafe { _mm256_loadu_pd(a[k..k + 4].as_ptr()) };
        let epi64 = |a: &[u64], k: usize| unsafe { _mm256_loadu_si256(a[k..k + 4].as_ptr().cast()) };
        let store =
            |a: &mut [u64], k: usize, v: __m256i| unsafe { _mm256_storeu_si256(a[k..k + 4].as_mut_ptr().cast(), v) };
        let c64 = |v: u64| _mm256_set1_epi64x(v as i64);
        let abs_mask = _mm256_castsi256_pd(c64(i64::MAX as u64));
        let mut slow = 0;
        for k in (0..LANES).step_by(4) {
            let v = pd(numbers, k);
            let x = _mm256_mul_pd(_mm256_mul_pd(v, pd(&lanes.scale, k)), pd(&lanes.pow10, k));
            let abs = _mm256_and_pd(x, abs_mask);
            // Not below the limit: NaN too.
            let fast = _mm256_castpd_si256(_mm256_cmp_pd::<_CMP_LT_OQ>(abs, _mm256_set1_pd(PAIR_LIMIT)));
            let finite = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(v, abs_mask), _mm256_set1_pd(f64::INFINITY));
            let no_text = _mm256_andnot_pd(_mm256_castsi256_pd(fast), finite);
            slow |= (_mm256_movemask_pd(no_text) as u64) << k;
            // round_half_away of |x| (below 10^8 where it counts, so in 32 bits), as of x
            // with its sign: the sum is the same but for the sign.
            let units = _mm256_cvttpd_epi32(_mm256_add_pd(abs, _mm256_set1_pd(0.5 - f64::EPSILON / 4.0)));
            let units = _mm256_cvtepu32_epi64(units);
            // digits8 in each lane: the two halves of four digits in its 32-bit halves…
            let high = _mm256_srli_epi64(_mm256_mul_epu32(units, c64(0xd1b7_1759)), 45);
            let low = _mm256_sub_epi64(units, _mm256_mul_epu32(high, c64(10_000)));
            let halves = _mm256_or_si256(high, _mm256_slli_epi64(low, 32));
            // …then their pairs of digits in 16-bit lanes (x·10486 >> 20 = x / 100 for
            // x < 43 699)…
            let hundreds = _mm256_srli_epi32(_mm256_mullo_epi32(halves, _mm256_set1_epi32(10_486)), 20);
            let rest = _mm256_sub_epi32(halves, _mm256_mullo_epi32(hundreds, _mm256_set1_epi32(100)));
            let pairs = _mm256_or_si256(_mm256_slli_epi32(rest, 16), hundreds);
            // …then their digits, a byte each (x·6592 >> 16 = x·103 >> 10 = x / 10 for x < 179).
            let tens = _mm256_mulhi_epu16(pairs, _mm256_set1_epi16(6_592));
            let ones = _mm256_sub_epi16(pairs, _mm256_mullo_epi16(tens, _mm256_set1_epi16(10)));
            let digits = _mm256_or_si256(tens, _mm256_slli_epi16(ones, 8));
            let ascii = _mm256_add_epi8(digits, _mm256_set1_epi8(b'0' as i8));
            // The leading zeros, but for the digit before the point: with z the zero
            // digits' bytes (0xff), (z + 1) & !z is 2^(8·lead), whose exponent as a double
            // (exact: below 2^52) is 8·lead.
            let zeros = _mm256_andnot_si256(
                epi64(&lanes.point_digit, k),
                _mm256_cmpeq_epi8(digits, _mm256_setzero_si256()),
            );
            let lowest = _mm256_andnot_si256(zeros, _mm256_sub_epi64(zeros, c64(u64::MAX)));
            let two52 = _mm256_set1_pd(4_503_599_627_370_496.0);
            let lowest = _mm256_sub_pd(_mm256_or_pd(_mm256_castsi256_pd(lowest), two52), two52);
            let lead_bits = _mm256_sub_epi64(_mm256_srli_epi64(_mm256_castpd_si256(lowest), 52), c64(1023));
            // The head: the digits from the first written on, the sign and the separator
            // before them.
            let head = _mm256_srlv_epi64(ascii, lead_bits);
            let below_zero = _mm256_castpd_si256(_mm256_cmp_pd::<_CMP_LT_OQ>(x, _mm256_setzero_pd()));
            let minus = _mm256_and_si256(below_zero, _mm256_cmpgt_epi64(units, _mm256_setzero_si256()));
            let signed = _mm256_or_si256(_mm256_slli_epi64(head, 8), c64(u64::from(b'-')));
            let head = _mm256_blendv_epi8(head, signed, minus);
            let separator_bits = epi64(&lanes.separator_bits, k);
            let head = _mm256_or_si256(_mm256_sllv_epi64(head, separator_bits), epi64(&lanes.separator, k));
            let tail = _mm256_srlv_epi64(ascii, epi64(&lanes.tail_bits, k));
            let tail = _mm256_or_si256(_mm256_slli_epi64(tail, 8), c64(u64::from(b'.')));
            // Split and length less the lead, and one more for the sign (minus is all
            // ones where there is one), each in its byte.
            let lead = _mm256_srli_epi64(lead_bits, 3);
            let split_len = _mm256_add_epi64(
                _mm256_sub_epi64(
                    epi64(&lanes.split_len, k),
                    _mm256_or_si256(lead, _mm256_slli_epi64(lead, 8)),
                ),
                _mm256_and_si256(minus, c64(0x101)),
            );
            // Lanes without a text: no value (Lanes::empty).
            let pick = |text: __m256i, empty: &[u64]| _mm256_blendv_epi8(epi64(empty, k), text, fast);
            store(&mut texts.head, k, pick(head, &lanes.empty_head));
            store(&mut texts.tail, k, _mm256_and_si256(tail, fast));
            store(&mut texts.split_len, k, pick(split_len, &lanes.empty_split_len));
        }
        slow
    }
}

/// `n` (a triple count) as a column's text after the separator `(byte, length)`.
#[inline]
fn byte_text(n: u8, (separator, length): (u64, u64)) -> Text {
    let digits = BYTE_DIGITS[usize::from(n)];
    Text {
        head: u64::from(digits & 0xff_ffff) << (8 * length) | separator,
        tail: 0,
        split: 8,
        len: length + u64::from(digits >> 24),
    }
}

/// Each byte's digits in ASCII, most significant in the lowest byte, and their count in
/// the highest.
static BYTE_DIGITS: [u32; 256] = {
    let mut t = [0; 256];
    let mut n = 0;
    while n < 256 {
        let len = 1 + (n >= 10) as u32 + (n >= 100) as u32;
        let digits = (n / 100) | ((n / 10 % 10) << 8) | ((n % 10) << 16);
        t[n as usize] = ((digits + 0x30_3030) >> (8 * (3 - len))) | len << 24;
        n += 1;
    }
    t
};

/// [`fixed_into`] with the decimals as a value: `None` beyond its fast path, or for more
/// than nine decimals.
#[inline(always)]
fn fixed_into_dyn(w: &mut [u8; WINDOW], v: f64, decimals: usize) -> Option<usize> {
    match decimals {
        0 => fixed_into::<0>(w, v),
        1 => fixed_into::<1>(w, v),
        2 => fixed_into::<2>(w, v),
        3 => fixed_into::<3>(w, v),
        4 => fixed_into::<4>(w, v),
        5 => fixed_into::<5>(w, v),
        6 => fixed_into::<6>(w, v),
        7 => fixed_into::<7>(w, v),
        8 => fixed_into::<8>(w, v),
        9 => fixed_into::<9>(w, v),
        _ => None,
    }
}

/// The header line of a table in CSV (with its newline).
pub fn header(table: Table, units: Units) -> String {
    let mut out = Vec::new();
    Layout::new(table, units, crate::table::Format::Csv).header(&mut out);
    String::from_utf8(out).unwrap_or_default()
}

/// Appends `v` with `decimals` decimals (round half away from zero of v·10^decimals);
/// never "-0.000".
pub fn push_fixed(out: &mut Vec<u8>, v: f64, decimals: usize) {
    // Fast path: an integer number of units in the last place, converted to digits in
    // one go — the float formatter costs more than the whole pipeline otherwise.
    let mut w = [0; WINDOW];
    match fixed_into_dyn(&mut w, v, decimals) {
        Some(len) => push_window(out, &w, len),
        None => push_fixed_slow(out, v, decimals),
    }
}

/// [`push_fixed`] beyond the fast path: the float formatter.
fn push_fixed_slow(out: &mut Vec<u8>, v: f64, decimals: usize) {
    let start = out.len();
    let _ = write!(out, "{v:.decimals$}");
    if out[start] == b'-' && out[start + 1..].iter().all(|&b| b == b'0' || b == b'.') {
        out.remove(start);
    }
}

/// Appends one row of `table` in CSV (with its newline).
pub fn write_row(out: &mut Vec<u8>, table: Table, units: Units, row: &Row) {
    Layout::new(table, units, crate::table::Format::Csv).row(out, row);
}

/// Columns of the paper's table (`--solver paper` reproduces them byte for byte); the robust AU's
/// columns follow them.
pub fn paper_columns(table: Table) -> usize {
    match table {
        Table::Combined => 25,
        Table::Cartesian => 16,
        Table::Joints => 12,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `push_fixed` as it was before it wrote two digits at a time: the reference.
    fn push_fixed_reference(out: &mut Vec<u8>, v: f64, decimals: usize) {
        const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];
        if decimals < POW10.len() {
            let scaled = (v * POW10[decimals]).round();
            if scaled.is_finite() && scaled.abs() < 1e15 {
                let n = scaled as i64;
                if n < 0 {
                    out.push(b'-');
                }
                let mut digits = [0u8; 24];
                let mut len = 0;
                let mut m = n.unsigned_abs();
                while m > 0 || len <= decimals {
                    digits[len] = b'0' + (m % 10) as u8;
                    m /= 10;
                    len += 1;
                }
                for k in (0..len).rev() {
                    out.push(digits[k]);
                    if k == decimals && decimals > 0 {
                        out.push(b'.');
                    }
                }
                return;
            }
        }
        let start = out.len();
        let _ = write!(out, "{v:.decimals$}");
        if out[start] == b'-' && out[start + 1..].iter().all(|&b| b == b'0' || b == b'.') {
            out.remove(start);
        }
    }

    fn fixed_both_ways(v: f64, d: usize) -> (String, String) {
        // Something before, as in a row: the fast path appends and must not touch it.
        let (mut a, mut b) = (b"x,".to_vec(), b"x,".to_vec());
        push_fixed(&mut a, v, d);
        push_fixed_reference(&mut b, v, d);
        (String::from_utf8(a).unwrap(), String::from_utf8(b).unwrap())
    }

    #[test]
    fn fixed_decimals_are_written_as_the_digit_at_a_time_version_wrote_them() {
        use proptest::prelude::*;
        // Any bits (NaN, infinities, subnormals, huge), values near the fast path's limit
        // and near the rounding ties k + 0.5 units in the last place, at every decimals.
        let bits = any::<u64>().prop_map(f64::from_bits);
        let scaled = (any::<i64>(), -20i32..20).prop_map(|(m, e)| (m >> (m as u32 % 60)) as f64 * 10f64.powi(e));
        let ties = (-10_000_000i64..10_000_000, 0usize..10, any::<bool>()).prop_map(|(k, d, up)| {
            let t = (k as f64 + 0.5) / 10f64.powi(d as i32);
            if up { t.next_up() } else { t }
        });
        let limit = (0.9e15f64..1.1e15, 0usize..10).prop_map(|(x, d)| x / 10f64.powi(d as i32));
        let value = prop_oneof![bits, scaled, ties, limit, -1e-3f64..1e-3, -1e4f64..1e4];
        proptest!(ProptestConfig::with_cases(20_000), |(v in value, d in 0usize..13, neg in any::<bool>())| {
            let v = if neg { -v } else { v };
            let (fast, reference) = fixed_both_ways(v, d);
            prop_assert_eq!(fast, reference, "{:e} at {}", v, d);
        });
        for v in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            2.5,
            999_999_999_999_999.5,
            -999_999_999_999_999.4,
            1e15,
            0.0005,
            // Around eight digits in all (one half of the digits or both) and fifteen.
            99.999_999_5,
            100.0,
            -99_999_999.5,
            100_000_000.0,
            123_456_789.123_456_7,
            0.999_999_999_5,
            -0.000_000_000_5,
            99_999_999_999_999.4,
        ] {
            for d in 0..12 {
                let (fast, reference) = fixed_both_ways(v, d);
                assert_eq!(fast, reference, "{v:e} at {d}");
            }
        }
    }

    /// Every layout: each table, format and unit setting.
    fn every_layout() -> Vec<(Layout, (Table, Units))> {
        use crate::table::Format;
        [Table::Combined, Table::Cartesian, Table::Joints]
            .into_iter()
            .flat_map(|t| [Format::Csv, Format::Tsv, Format::Jsonl].map(move |f| (t, f)))
            .flat_map(|(t, f)| {
                [LengthUnit::M, LengthUnit::Mm].into_iter().flat_map(move |length| {
                    [AngleUnit::Deg, AngleUnit::Rad].map(move |angle| {
                        let units = Units { length, angle };
                        (Layout::new(t, units, f), (t, units))
                    })
                })
            })
            .collect()
    }

    /// Lane `k`'s number as [`number_text`] writes it (`None` where it takes no text), and
    /// as [`fixed_into`] does after the lane's separator ("none" past its fast path).
    fn text_both_ways(layout: &Layout, v: f64, k: usize) -> (Option<String>, String) {
        let lanes = &layout.lanes;
        let (text, finite) = number_text(v, lanes, k);
        let x = v * lanes.scale[k] * lanes.pow10[k];
        let fast = x.abs() < PAIR_LIMIT;
        assert_eq!(finite, !fast && v.is_finite(), "{v:e} in lane {k}");
        let fast = fast.then(|| {
            let (bytes, len) = text.bytes();
            String::from_utf8(bytes[..len].to_vec()).unwrap()
        });
        if fast.is_none() {
            assert_eq!(text, lanes.empty(k), "{v:e} in lane {k}");
        }
        let mut w = [b'x'; WINDOW];
        let mut slow =
            String::from_utf8(vec![lanes.separator[k] as u8; (lanes.separator_bits[k] / 8) as usize]).unwrap();
        match fixed_into_dyn(&mut w, v * lanes.scale[k], lanes.decimals[k] as usize) {
            Some(len) => slow.push_str(std::str::from_utf8(&w[..len]).unwrap()),
            None => slow.push_str("none"),
        }
        (fast, slow)
    }

    /// Values for the numbers' lanes: near the rounding ties k + 0.5 units in the last
    /// place, near eight digits (at 3, 4 and 6 decimals, in metres, millimetres, degrees
    /// and radians), small, and anything (NaN, infinities, huge).
    fn lane_values() -> impl proptest::strategy::Strategy<Value = f64> + Clone {
        use proptest::prelude::*;
        let ties = (-100_000_000i64..100_000_000, 0usize..8, any::<bool>()).prop_map(|(k, d, up)| {
            let t = (k as f64 + 0.5) / 10f64.powi(d as i32);
            if up { t.next_up() } else { t }
        });
        let scale = prop::sample::select(vec![1.0, 1e-3, std::f64::consts::PI / 180.0]);
        let limit = (0.9e8f64..1.1e8, 0usize..8, scale).prop_map(|(x, d, s)| s * x / 10f64.powi(d as i32));
        let bits = any::<u64>().prop_map(f64::from_bits);
        prop_oneof![
            ties,
            limit,
            -1e-3f64..1e-3,
            -400.0f64..400.0,
            bits,
            Just(0.0),
            Just(-0.0),
            Just(f64::NAN)
        ]
    }

    #[test]
    fn number_texts_are_written_as_fixed_decimals_are() {
        use proptest::prelude::*;
        let layouts = every_layout();
        proptest!(ProptestConfig::with_cases(20_000), |(v in lane_values(), k in 0..LANES)| {
            for (layout, _) in &layouts {
                let (fast, slow) = text_both_ways(layout, v, k);
                if let Some(fast) = fast {
                    prop_assert_eq!(fast, slow, "{:e} in lane {}", v, k);
                }
            }
        });
        // Every count of digits, signs and zeros that round to zero, in every lane.
        for e in 0..9 {
            for v in [0.0, 0.4, 0.5, 1.0, 5.0, 9.0, 10.0 - 0.5] {
                for (layout, _) in &layouts {
                    for k in 0..LANES {
                        let x = v * 10f64.powi(e) / (layout.lanes.scale[k] * layout.lanes.pow10[k]);
                        for x in [x, -x] {
                            let (fast, slow) = text_both_ways(layout, x, k);
                            assert_eq!(fast.as_ref().unwrap_or(&slow), &slow, "{x:e} in lane {k}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn avx2_lanes_hold_the_scalar_texts() {
        #[cfg(target_arch = "x86_64")]
        {
            use proptest::prelude::*;
            if !avx2::available() {
                return;
            }
            let layouts = every_layout();
            let both = |layout: &Layout, numbers: &[f64; LANES]| {
                let (mut simd, mut scalar) = (Texts::new(), Texts::new());
                // SAFETY: the CPU has AVX2 (tested above).
                simd.slow = unsafe { avx2::number_texts(numbers, &layout.lanes, &mut simd) };
                scalar.slow = scalar_number_texts(numbers, &layout.lanes, &mut scalar);
                (simd, scalar)
            };
            proptest!(ProptestConfig::with_cases(5_000), |(numbers in prop::array::uniform24(lane_values()))| {
                for (layout, _) in &layouts {
                    let (simd, scalar) = both(layout, &numbers);
                    prop_assert_eq!(simd.slow, scalar.slow, "{:?}", numbers);
                    for k in 0..LANES {
                        prop_assert_eq!(simd.get(k as u8), scalar.get(k as u8), "{:?} lane {}", numbers, k);
                    }
                }
            });
            // Every four digits in either half of eight, and the halves' split, in every lane.
            for n in (0..10_000u32).flat_map(|k| [k, k * 10_000, k * 10_000 + 9_999 - k, 99_999_999 - k]) {
                for (layout, _) in &layouts {
                    let lanes = &layout.lanes;
                    let numbers = std::array::from_fn(|k| f64::from(n) / (lanes.scale[k] * lanes.pow10[k]));
                    let (simd, scalar) = both(layout, &numbers);
                    assert_eq!(simd.slow, scalar.slow, "{n}");
                    for k in 0..LANES {
                        assert_eq!(simd.get(k as u8), scalar.get(k as u8), "{n} lane {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn long_times_are_written_as_fixed_decimals_are() {
        use proptest::prelude::*;
        let check = |t: f64| {
            let mut w = [b'x'; WINDOW];
            let fixed = fixed_into::<6>(&mut w, t).map(|len| String::from_utf8(w[..len].to_vec()).unwrap());
            let text = time_text(t).map(|text| {
                let (bytes, len) = text.bytes();
                String::from_utf8(bytes[..len].to_vec()).unwrap()
            });
            // A text up to 10^8 s (10^7 s before 0), eight bytes before the point.
            let short = fixed.as_ref().is_some_and(|f| f.find('.').is_some_and(|p| p <= 8));
            assert_eq!(text.is_some(), short, "{t:e}: {fixed:?}");
            if let Some(text) = text {
                assert_eq!(Some(text), fixed, "{t:e}");
            }
        };
        proptest!(ProptestConfig::with_cases(20_000), |(t in lane_values(), e in 0i32..10)| {
            check(t * 10f64.powi(e));
        });
        for t in [
            0.0,
            -0.0,
            99.9999995,
            100.0,
            1000.0005,
            99_999_999.999_999,
            99_999_999.999_999_6,
            1e8,
            -9_999_999.999_9,
            -1e7,
        ] {
            check(t);
        }
    }

    #[test]
    fn whole_numbers_and_counts_are_written_in_full() {
        use proptest::prelude::*;
        let mut cases = vec![0u64, 7, 10, 99, 100, 12345, 99_999_999, 100_000_000, u64::MAX];
        cases.extend((0..20).flat_map(|k| [10u64.pow(k) - 1, 10u64.pow(k), 10u64.pow(k) + 1]));
        for n in cases {
            let mut a = b"x,".to_vec();
            push_uint(&mut a, n);
            assert_eq!(String::from_utf8(a).unwrap(), format!("x,{n}"));
        }
        proptest!(ProptestConfig::with_cases(5_000), |(n in any::<u64>(), shift in 0u32..64)| {
            let n = n >> shift;
            let mut a = Vec::new();
            push_uint(&mut a, n);
            prop_assert_eq!(String::from_utf8(a).unwrap(), format!("{n}"));
        });
        for n in 0..=u8::MAX {
            for (separator, before) in [((0, 0), ""), ((u64::from(b'\t'), 1), "\t")] {
                let (bytes, len) = byte_text(n, separator).bytes();
                assert_eq!(
                    String::from_utf8(bytes[..len].to_vec()).unwrap(),
                    format!("{before}{n}")
                );
            }
        }
    }

    /// `Layout::row` as it was before the row was written in place: through
    /// `table::Writer`'s pieces, the flags by `Display` and the numbers by
    /// `push_fixed_reference`. The reference for the rows.
    fn row_reference(layout: &Layout, (table, units): (Table, Units), out: &mut Vec<u8>, row: &Row) {
        let w = &layout.writer;
        let num = |out: &mut Vec<u8>, v: Option<f64>, scale: f64, d: usize| match v {
            Some(v) if v.is_finite() => push_fixed_reference(out, v * scale, d),
            _ => w.empty(out),
        };
        let text = |out: &mut Vec<u8>, s: Option<&str>| match s {
            Some(s) => {
                w.quote(out);
                out.extend_from_slice(s.as_bytes());
                w.quote(out);
            }
            None => w.empty(out),
        };
        let receivers = |out: &mut Vec<u8>, set: ReceiverSet| {
            if set.iter().next().is_none() {
                return w.empty(out);
            }
            let list: Vec<String> = set.iter().map(|r| (r + 1).to_string()).collect();
            text(out, Some(&list.join(";")));
        };
        w.start(out);
        let ((ls, ld), (asc, ad)) = (units.length_scale(), units.angle_scale());
        for (k, field) in fields(table).into_iter().enumerate() {
            w.field(out, k);
            match field {
                Field::Time => num(out, Some(row.time_s), 1.0, 6),
                Field::Wrist(i) => num(out, row.wrist_m.map(|p| p[i]), ls, ld),
                Field::Tool(i) => num(out, row.tool_m.map(|p| p[i]), ls, ld),
                Field::Euler(i) => num(out, row.euler_rad.map(|e| e[i]), asc, ad),
                Field::Theta(i) => num(out, row.theta_rad[i], asc, ad),
                Field::Shoulder => text(out, row.shoulder.map(Shoulder::as_str)),
                Field::Elbow => text(out, row.elbow.map(Elbow::as_str)),
                Field::WristLabel => text(out, row.wrist.map(Wrist::as_str)),
                Field::WristTriples => out.extend_from_slice(row.wrist_triples.to_string().as_bytes()),
                Field::ToolTriples => out.extend_from_slice(row.tool_triples.to_string().as_bytes()),
                Field::WristSpread => num(out, row.wrist_spread_m, ls, ld),
                Field::ToolSpread => num(out, row.tool_spread_m, ls, ld),
                Field::Status => text(out, Some(row.status.as_str())),
                Field::Flags => {
                    w.quote(out);
                    out.extend_from_slice(row.flags.to_string().as_bytes());
                    w.quote(out);
                }
                Field::WristResidual => num(out, row.wrist_residual_m, ls, ld),
                Field::ToolResidual => num(out, row.tool_residual_m, ls, ld),
                Field::WristRejected => receivers(out, row.wrist_rejected),
                Field::ToolRejected => receivers(out, row.tool_rejected),
                Field::SoundSpeed => num(out, Some(row.sound_speed_mps), 1.0, 3),
                Field::TempEst => num(out, row.temp_est_c, 1.0, 3),
            }
        }
        w.end(out);
    }

    #[test]
    fn rows_are_written_as_the_table_writer_wrote_them() {
        use proptest::prelude::*;
        // Values a row holds, values at rounding ties, and values no row should hold:
        // huge (past the fast path, some only once scaled to mm or degrees), NaN, ±inf, -0.
        let ties = (-10_000_000i64..10_000_000, 0i32..7).prop_map(|(k, d)| (k as f64 + 0.5) / 10f64.powi(d));
        let value = prop_oneof![
            8 => -400.0f64..400.0,
            2 => -1e-3f64..1e-3,
            2 => ties,
            1 => any::<u64>().prop_map(f64::from_bits),
            1 => prop::sample::select(vec![0.0, -0.0, f64::NAN, f64::INFINITY, -f64::INFINITY, 1e20, -3e305, 1e308, 9.9e14]),
        ];
        let opt = prop::option::weighted(0.8, value.clone());
        let point = prop::option::weighted(0.8, prop::array::uniform3(value.clone()).prop_map(Vector3::from));
        let labels = (any::<Option<bool>>(), any::<Option<bool>>(), any::<Option<bool>>());
        let counts = (
            any::<u8>(),
            any::<u8>(),
            any::<u16>(),
            any::<u8>(),
            any::<u8>(),
            0usize..3,
        );
        let row = (
            (
                value.clone(),
                point.clone(),
                point,
                prop::option::weighted(0.8, prop::array::uniform3(value.clone())),
            ),
            prop::array::uniform6(opt.clone()),
            labels,
            counts,
            (opt.clone(), opt.clone(), opt.clone(), opt.clone(), value, opt),
        )
            .prop_map(
                |((t, q, p1, e), theta, (s, el, w), (wt, tt, flags, wr, tr, status), (ws, ts, wres, tres, c, te))| {
                    Row {
                        time_s: t,
                        wrist_m: q,
                        tool_m: p1,
                        euler_rad: e,
                        theta_rad: theta,
                        shoulder: s.map(|b| if b { Shoulder::Right } else { Shoulder::Left }),
                        elbow: el.map(|b| if b { Elbow::Above } else { Elbow::Below }),
                        wrist: w.map(|b| if b { Wrist::NoFlip } else { Wrist::Flip }),
                        wrist_triples: wt,
                        tool_triples: tt,
                        wrist_spread_m: ws,
                        tool_spread_m: ts,
                        status: [Status::Ok, Status::Flagged, Status::NoFix][status],
                        flags: Flags(flags),
                        wrist_residual_m: wres,
                        tool_residual_m: tres,
                        wrist_rejected: ReceiverSet(wr),
                        tool_rejected: ReceiverSet(tr),
                        sound_speed_mps: c,
                        temp_est_c: te,
                    }
                },
            );
        let layouts = every_layout();
        proptest!(ProptestConfig::with_cases(3_000), |(rows in prop::collection::vec(row, 1..12))| {
            for (layout, table) in &layouts {
                // Rows one after another into one buffer, as a block is written, and one
                // at a time.
                let (mut a, mut b, mut one) = (b"x\n".to_vec(), b"x\n".to_vec(), b"x\n".to_vec());
                layout.rows(&mut a, &rows);
                for r in &rows {
                    layout.row(&mut one, r);
                    row_reference(layout, *table, &mut b, r);
                }
                prop_assert_eq!(String::from_utf8_lossy(&a), String::from_utf8_lossy(&b), "{:?}", table);
                prop_assert_eq!(&one, &b);
            }
        });
        // Every set of flags and of rejected receivers (most take the field by field
        // writer), between rows that take none.
        let plain = Row {
            time_s: 1.5,
            wrist_m: Some(Vector3::new(0.5, -0.25, 0.125)),
            tool_m: None,
            euler_rad: Some([1.0, -2.0, 3.0]),
            theta_rad: [Some(0.1), None, Some(-0.3), Some(0.4), Some(0.5), Some(-0.6)],
            shoulder: Some(Shoulder::Left),
            elbow: None,
            wrist: Some(Wrist::Flip),
            wrist_triples: 56,
            tool_triples: 0,
            wrist_spread_m: Some(0.001),
            tool_spread_m: None,
            status: Status::Flagged,
            flags: Flags::default(),
            wrist_residual_m: Some(0.0002),
            tool_residual_m: None,
            wrist_rejected: ReceiverSet(0),
            tool_rejected: ReceiverSet(0),
            sound_speed_mps: 343.25,
            temp_est_c: Some(-4.5),
        };
        let rows: Vec<Row> = (0..1u16 << FLAG_NAMES.len())
            .flat_map(|bits| {
                let receivers = ReceiverSet((bits % 256) as u8);
                let odd = Row {
                    flags: Flags(bits),
                    wrist_rejected: receivers,
                    tool_rejected: ReceiverSet(receivers.0.reverse_bits()),
                    ..plain
                };
                [plain, odd]
            })
            .collect();
        for (layout, table) in &layouts {
            let (mut a, mut b) = (Vec::new(), Vec::new());
            layout.rows(&mut a, &rows);
            for r in &rows {
                row_reference(layout, *table, &mut b, r);
            }
            assert_eq!(String::from_utf8_lossy(&a), String::from_utf8_lossy(&b), "{table:?}");
        }
    }

    #[test]
    fn every_piece_fits_its_window() {
        use crate::table::Format;
        for table in [Table::Combined, Table::Cartesian, Table::Joints] {
            for format in [Format::Csv, Format::Tsv, Format::Jsonl] {
                for length in [LengthUnit::M, LengthUnit::Mm] {
                    for angle in [AngleUnit::Deg, AngleUnit::Rad] {
                        let layout = Layout::new(table, Units { length, angle }, format);
                        let json = format == Format::Jsonl;
                        assert_eq!(layout.columns.len(), layout.names().len());
                        for (col, name) in layout.columns.iter().zip(layout.names()) {
                            // The separator (or `{`), and for JSON the quoted name and colon.
                            let want = 1 + if json { name.len() + 3 } else { 0 };
                            assert!(col.prefix.len == want || col.prefix.len == want - 1, "{name}");
                        }
                        // Each text as the format writes it, after its separator.
                        let sep = if json {
                            String::new()
                        } else {
                            (layout.separator.0 as u8 as char).to_string()
                        };
                        let (quote, none) = if json { ("\"", "null") } else { ("", "") };
                        let text = |t: &Text| {
                            let (bytes, len) = t.bytes();
                            String::from_utf8(bytes[..len].to_vec()).unwrap()
                        };
                        let labels = [
                            (&layout.shoulder, ["right", "left"]),
                            (&layout.elbow, ["above", "below"]),
                            (&layout.wrist, ["noflip", "flip"]),
                        ];
                        for (texts, names) in labels {
                            for k in 0..2 {
                                assert_eq!(text(&texts[k]), format!("{sep}{quote}{}{quote}", names[k]));
                            }
                            assert_eq!(text(&texts[2]), format!("{sep}{none}"));
                        }
                        for (k, status) in ["ok", "flagged", "no_fix"].iter().enumerate() {
                            assert_eq!(text(&layout.status[k]), format!("{sep}{quote}{status}{quote}"));
                        }
                        assert_eq!(text(&layout.empty), format!("{sep}{none}"));
                        assert_eq!(text(&layout.no_flags), format!("{sep}{quote}{quote}"));
                        for (flag, name) in layout.one_flag.iter().zip(FLAG_NAMES) {
                            let want = format!("{sep}{quote}{name}{quote}");
                            assert_eq!(flag.as_ref().map(text), (want.len() <= 16).then_some(want));
                        }
                        // A row of texts (sixteen bytes at most each) fits its room.
                        let bytes: usize =
                            layout.columns.iter().map(|c| c.prefix.len + 16).sum::<usize>() + layout.end.len;
                        let room = if json { LONG_ROOM } else { SHORT_ROOM };
                        assert!(
                            bytes < room - ROOM_PAST && (room - ROOM_PAST).is_power_of_two(),
                            "{bytes}"
                        );
                        // Every number's head holds its separator, sign and digits before the point.
                        assert!(layout.lanes.decimals.iter().all(|&d| (2..8).contains(&d)));
                    }
                }
            }
        }
    }

    #[test]
    fn fixed_decimals_never_print_negative_zero() {
        let mut v = Vec::new();
        push_fixed(&mut v, -0.0000001, 6);
        v.push(b' ');
        push_fixed(&mut v, -0.0000006, 6);
        v.push(b' ');
        push_fixed(&mut v, -0.0, 4);
        assert_eq!(String::from_utf8(v).unwrap(), "0.000000 -0.000001 0.0000");
    }

    #[test]
    fn fixed_decimals_match_the_float_formatter_away_from_ties() {
        let mut seed = 3u64;
        for _ in 0..100_000 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            let v = (u - 0.5) * 10f64.powi((seed % 9) as i32 - 3);
            for d in [0, 3, 4, 6] {
                let mut a = Vec::new();
                push_fixed(&mut a, v, d);
                let b = format!("{v:.d$}");
                let b = if b.starts_with('-') && b[1..].bytes().all(|c| c == b'0' || c == b'.') {
                    b[1..].to_string()
                } else {
                    b
                };
                assert_eq!(String::from_utf8(a).unwrap(), b, "{v} at {d}");
            }
        }
        let mut a = Vec::new();
        push_fixed(&mut a, 1e20, 6);
        assert_eq!(String::from_utf8(a).unwrap(), format!("{:.6}", 1e20));
    }

    #[test]
    fn header_has_the_design_columns_in_order() {
        let h = header(Table::Combined, Units::default());
        assert_eq!(
            h.trim_end(),
            "time_s,wrist_x_m,wrist_y_m,wrist_z_m,tool_x_m,tool_y_m,tool_z_m,phi_deg,gamma_deg,psi_deg,\
             theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,shoulder,elbow,wrist,\
             wrist_triples,tool_triples,wrist_spread_m,tool_spread_m,status,flags,\
             wrist_residual_m,tool_residual_m,wrist_rejected,tool_rejected,sound_speed_mps,temp_est_c"
        );
        for table in [Table::Combined, Table::Cartesian, Table::Joints] {
            let h = header(table, Units::default());
            let cols: Vec<&str> = h.trim_end().split(',').collect();
            assert_eq!(cols[paper_columns(table) - 1], "flags", "{table:?}");
        }
        let h = header(
            Table::Joints,
            Units {
                length: LengthUnit::Mm,
                angle: AngleUnit::Rad,
            },
        );
        assert!(h.starts_with("time_s,theta1_rad,") && h.trim_end().ends_with("wrist,status,flags"));
    }

    #[test]
    fn flags_print_in_design_order() {
        let mut f = Flags::default();
        f.set(Flags::THETA6_ASSUMED, true);
        f.set(Flags::SHOULDER_SINGULAR, true);
        assert_eq!(f.to_string(), "shoulder_singular;theta6_assumed");
        assert!(f.warrant_attention());
        let mut g = Flags::default();
        g.set(Flags::THETA6_ASSUMED, true);
        assert!(!g.warrant_attention());
    }
}
