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
#[derive(Debug, Clone)]
pub struct Layout {
    /// The columns as they are written: numbers two by two where they can, the others
    /// one by one.
    ops: Vec<Op>,
    writer: crate::table::Writer,
    /// Each text a row may hold as the format writes it (JSON quotes it).
    shoulder: [Piece; 2],
    elbow: [Piece; 2],
    wrist: [Piece; 2],
    status: [Piece; 3],
    /// No value: nothing, or JSON's null.
    empty: Piece,
    /// Around the flags and receivers: nothing, or JSON's quote.
    quote: Piece,
    /// The end of a row: the newline (and JSON's closing brace).
    end: Piece,
    /// Room for a row whose numbers all take the fast path, bytes.
    row_bytes: usize,
    /// Whether every column's prefix is a byte or none (CSV and TSV; JSON's keys are not).
    short: bool,
}

/// A column of a layout.
#[derive(Debug, Clone)]
struct Column {
    field: Field,
    /// What comes before the value: the separator and, for JSON, the key (the first
    /// column's opens the object).
    prefix: Piece,
}

/// Two number columns to write together: the buffer and the position in it, the columns'
/// prefixes, their numbers (SI), and the scale to their unit with their decimals.
type TwoNumbers<'a> = (&'a mut [u8], usize, &'a [Piece; 2], [f64; 2], (f64, usize));

/// A step of writing a row, laid out once so that a row's columns are not matched on
/// their fields one by one.
#[derive(Debug, Clone)]
enum Op {
    /// Two number columns in a row whose numbers follow one another in [`numbers`] (from
    /// `number` on), with one scale (SI → the output unit) and one number of decimals:
    /// written together ([`Pair`]), the decimals matched once for both.
    Pair {
        prefixes: [Piece; 2],
        number: usize,
        scale: f64,
        decimals: usize,
    },
    /// A number column that no other pairs with.
    Number {
        prefix: Piece,
        number: usize,
        scale: f64,
        decimals: usize,
    },
    /// Any other column.
    Field(Column),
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
        let mut columns = Vec::new();
        let mut ops: Vec<Op> = Vec::new();
        for (k, (&field, name)) in fields.iter().zip(&names).enumerate() {
            let lead: &[u8] = match (k, json) {
                (0, true) => b"{",
                (0, false) => b"",
                (_, _) => separator,
            };
            let key = if json { format!("\"{name}\":") } else { String::new() };
            columns.push(Column {
                field,
                prefix: Piece::of(&[lead, key.as_bytes()]),
            });
            let Some(number) = number_index(field) else {
                ops.push(Op::Field(columns[k].clone()));
                continue;
            };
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
            // The number before pairs with this one when it is alone, in the column
            // before, and has the next number before this one's, the same scale and decimals.
            let prefix = columns[k].prefix;
            match ops.last_mut() {
                Some(
                    last @ &mut Op::Number {
                        prefix: first,
                        number: n,
                        scale: s,
                        decimals: d,
                    },
                ) if n + 1 == number && (s, d) == (scale, decimals) => {
                    *last = Op::Pair {
                        prefixes: [first, prefix],
                        number: n,
                        scale,
                        decimals,
                    }
                }
                _ => ops.push(Op::Number {
                    prefix,
                    number,
                    scale,
                    decimals,
                }),
            }
        }
        let quote: &[u8] = if json { b"\"" } else { b"" };
        let text = |s: &str| Piece::of(&[quote, s.as_bytes(), quote]);
        let end = Piece::of(&[if json { b"}\n" } else { b"\n" }]);
        // And a pair's four windows past the last byte written.
        let row_bytes = columns
            .iter()
            .map(|c| c.prefix.len + value_bytes(c.field))
            .sum::<usize>()
            + end.len
            + 4 * WINDOW;
        Layout {
            short: columns.iter().all(|c| c.prefix.len <= 1),
            ops,
            writer: crate::table::Writer::new(format, names),
            shoulder: [Shoulder::Right, Shoulder::Left].map(|s| text(s.as_str())),
            elbow: [Elbow::Above, Elbow::Below].map(|e| text(e.as_str())),
            wrist: [Wrist::NoFlip, Wrist::Flip].map(|w| text(w.as_str())),
            status: [Status::Ok, Status::Flagged, Status::NoFix].map(|s| text(s.as_str())),
            empty: Piece::of(&[if json { b"null" } else { b"" }]),
            quote: Piece::of(&[quote]),
            end,
            row_bytes,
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
        // Bytes zeroed at a time ahead of the rows, a few rows' room: glibc's memset turns
        // to `rep stosb` from 2 KiB on, which callgrind counts a byte at a time.
        const AHEAD_BYTES: usize = 2048;
        let mut end = out.len();
        for (k, row) in rows.iter().enumerate() {
            let mut room = self.row_bytes;
            let ahead = AHEAD_BYTES.min((rows.len() - k) * self.row_bytes);
            loop {
                // Zeroed room first, so that the row is written in place: one capacity
                // check a row, not one a byte; each byte is zeroed once, not once a row.
                if out.len() - end < room {
                    out.resize(end + room.max(ahead), 0);
                }
                // Text between the values of a byte at most (CSV, TSV) is stored as that byte.
                let written = match self.short {
                    true => self.write::<true>(&mut out[end..], row),
                    false => self.write::<false>(&mut out[end..], row),
                };
                if let Ok(len) = written {
                    end += len;
                    break;
                }
                // A number beyond the fast path took more than its share: again, with more.
                room *= 2;
            }
        }
        out.truncate(end);
    }

    /// Writes the row at the start of `buf`; returns its length. Each field's prefix and
    /// value are stored as whole windows (a few vector moves, no call to memcpy; a prefix
    /// of a byte at most as that byte when `SHORT`), one bounds check for both (for a
    /// pair's two); what a window leaves past its piece is overwritten by the next or cut
    /// off. Inlined in `rows`: a call a row costs more than the row's setup.
    #[inline(always)]
    fn write<const SHORT: bool>(&self, buf: &mut [u8], row: &Row) -> Result<usize, Full> {
        let numbers = numbers(row);
        let mut pos = 0;
        for op in &self.ops {
            pos = match op {
                Op::Pair {
                    prefixes,
                    number,
                    scale,
                    decimals,
                } => {
                    let values = numbers.get(*number..).and_then(|v| v.first_chunk()).copied();
                    let two = (
                        &mut *buf,
                        pos,
                        prefixes,
                        values.unwrap_or([f64::NAN; 2]),
                        (*scale, *decimals),
                    );
                    // The decimals the units give, each as a constant; any other by value.
                    match *decimals {
                        3 => self.pair_into::<3, SHORT>(two)?,
                        4 => self.pair_into::<4, SHORT>(two)?,
                        6 => self.pair_into::<6, SHORT>(two)?,
                        _ => self.one_by_one::<SHORT>(two)?,
                    }
                }
                Op::Number {
                    prefix,
                    number,
                    scale,
                    decimals,
                } => {
                    let (at, _) = prefix_at::<SHORT>(buf, pos, prefix)?;
                    let v = numbers.get(*number).copied().unwrap_or(f64::NAN);
                    self.number_at(buf, at, (v, *scale, *decimals), |w, v| fixed_into_dyn(w, v, *decimals))?
                }
                Op::Field(col) => self.field::<SHORT>(buf, pos, col, row)?,
            };
        }
        piece_at(buf, pos, &self.end)
    }

    /// Two number columns at `pos`, each with its prefix: `values` in the columns' unit
    /// (times `scale`) with `D` decimals; returns the position after them. Each by [`Pair`]
    /// where it takes its path (eight digits or fewer), else by [`fixed_into`] and beyond.
    #[inline(always)]
    fn pair_into<const D: usize, const SHORT: bool>(
        &self,
        (buf, mut pos, prefixes, values, (scale, decimals)): TwoNumbers,
    ) -> Result<usize, Full> {
        let pair = Pair::of::<D>(values, scale);
        if pair.fast == 3 {
            // Both on the pair's path: a prefix and at most ten bytes each, so that both
            // fit four windows, taken with one bounds check.
            let both = (buf.get_mut(pos..))
                .and_then(|rest| rest.first_chunk_mut::<{ 4 * WINDOW }>())
                .ok_or(Full)?;
            let (at, w) = prefix_in::<SHORT>(both.first_chunk_mut().ok_or(Full)?, &prefixes[0])?;
            // (The mask changes nothing: at + len ≤ 31 + 10.)
            let next = (at + pair.put::<D>(w, 0)) & (2 * WINDOW - 1);
            let (at, w) = prefix_in::<SHORT>(both[next..].first_chunk_mut().ok_or(Full)?, &prefixes[1])?;
            return Ok(pos + next + at + pair.put::<D>(w, 1));
        }
        for (k, (prefix, v)) in prefixes.iter().zip(values).enumerate() {
            let (at, w) = prefix_at::<SHORT>(buf, pos, prefix)?;
            pos = if pair.fast & (1 << k) != 0 {
                at + pair.put::<D>(w, k)
            } else {
                self.number_at(buf, at, (v, scale, decimals), fixed_into::<D>)?
            };
        }
        Ok(pos)
    }

    /// [`Self::pair_into`] for other decimals: a number at a time.
    fn one_by_one<const SHORT: bool>(
        &self,
        (buf, mut pos, prefixes, values, (scale, decimals)): TwoNumbers,
    ) -> Result<usize, Full> {
        for (prefix, v) in prefixes.iter().zip(values) {
            let (at, _) = prefix_at::<SHORT>(buf, pos, prefix)?;
            pos = self.number_at(buf, at, (v, scale, decimals), |w, v| fixed_into_dyn(w, v, decimals))?;
        }
        Ok(pos)
    }

    /// The number `v` times `scale` (SI → its column's unit) with `decimals`, written by
    /// `fixed` (those decimals) at `pos`, or beyond its fast path; no value when `v` is not
    /// finite (NaN for none). Returns the position after it.
    #[inline(always)]
    fn number_at(
        &self,
        buf: &mut [u8],
        pos: usize,
        (v, scale, decimals): (f64, f64, usize),
        fixed: impl Fn(&mut [u8; WINDOW], f64) -> Option<usize>,
    ) -> Result<usize, Full> {
        let w = window(buf, pos)?;
        // (v·scale·10^d below 10^15 says it is finite.)
        Ok(match fixed(w, v * scale) {
            Some(len) => pos + len,
            None if v.is_finite() => fixed_slow(buf, pos, v * scale, decimals)?,
            None => pos + put(w, &self.empty),
        })
    }

    /// A column that is not a number at `pos`, with its prefix; returns the position
    /// after it.
    #[inline]
    fn field<const SHORT: bool>(&self, buf: &mut [u8], pos: usize, col: &Column, row: &Row) -> Result<usize, Full> {
        let (pos, w) = prefix_at::<SHORT>(buf, pos, &col.prefix)?;
        Ok(match col.field {
            Field::Shoulder => pos + put(w, row.shoulder.map_or(&self.empty, |s| &self.shoulder[s as usize])),
            Field::Elbow => pos + put(w, row.elbow.map_or(&self.empty, |e| &self.elbow[e as usize])),
            Field::WristLabel => pos + put(w, row.wrist.map_or(&self.empty, |l| &self.wrist[l as usize])),
            Field::WristTriples => pos + byte_into(w, row.wrist_triples),
            Field::ToolTriples => pos + byte_into(w, row.tool_triples),
            Field::Status => pos + put(w, &self.status[row.status as usize]),
            Field::Flags => self.flags(buf, pos, row.flags)?,
            Field::WristRejected => self.receivers(buf, pos, row.wrist_rejected)?,
            Field::ToolRejected => self.receivers(buf, pos, row.tool_rejected)?,
            // The numbers are written by Op::Pair and Op::Number.
            _ => pos,
        })
    }

    /// The flags' names, `;`-separated, in [`FLAG_NAMES`] order (quoted in JSON), at
    /// `pos`; returns the position after them.
    #[inline]
    fn flags(&self, buf: &mut [u8], pos: usize, flags: Flags) -> Result<usize, Full> {
        let mut pos = piece_at(buf, pos, &self.quote)?;
        // The set bits lowest first, which is FLAG_NAMES order.
        let mut bits = flags.0 & ((1 << FLAG_NAMES.len()) - 1);
        if bits != 0 {
            while bits != 0 {
                pos = piece_at(buf, pos, &FLAG_PIECES[bits.trailing_zeros() as usize])?;
                bits &= bits - 1;
            }
            // Not after the last one.
            pos -= 1;
        }
        piece_at(buf, pos, &self.quote)
    }

    /// The receivers of a set, 1-based and `;`-separated (quoted in JSON), at `pos`; an
    /// empty set is no value. Returns the position after them.
    fn receivers(&self, buf: &mut [u8], pos: usize, set: ReceiverSet) -> Result<usize, Full> {
        if set.is_empty() {
            return piece_at(buf, pos, &self.empty);
        }
        let mut pos = piece_at(buf, pos, &self.quote)?;
        for r in set.iter() {
            pos += byte_into(window(buf, pos)?, r as u8 + 1);
            pos = piece_at(buf, pos, &Piece::of(&[b";"]))?;
        }
        // Not after the last one.
        piece_at(buf, pos - 1, &self.quote)
    }
}

/// How many numbers a row holds: see [`numbers`].
const NUMBERS: usize = 22;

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
/// written as no value like any number that is not finite. Taken out of the row once,
/// so that each column's number is one load, not a match on its field and an `Option`.
#[inline]
fn numbers(row: &Row) -> [f64; NUMBERS] {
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
    ]
}

/// The most bytes a field's value takes on the fast path (quotes included).
fn value_bytes(field: Field) -> usize {
    match field {
        Field::Shoulder | Field::Elbow | Field::WristLabel | Field::Status => 2 + 7,
        Field::WristTriples | Field::ToolTriples => 3,
        Field::Flags => 2 + FLAG_NAMES.iter().map(|n| n.len() + 1).sum::<usize>(),
        Field::WristRejected | Field::ToolRejected => 2 + 2 * crate::rig::RECEIVERS,
        _ => FIXED_BYTES,
    }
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

/// Each flag's name with the `;` that follows it when another does.
static FLAG_PIECES: [Piece; FLAG_NAMES.len()] = {
    let mut t = [Piece::of(&[]); FLAG_NAMES.len()];
    let mut k = 0;
    while k < t.len() {
        t[k] = Piece::of(&[FLAG_NAMES[k].as_bytes(), b";"]);
        k += 1;
    }
    t
};

/// The row did not fit the room made for it.
#[derive(Debug)]
struct Full;

/// The window of `buf` at `pos`.
#[inline]
fn window(buf: &mut [u8], pos: usize) -> Result<&mut [u8; WINDOW], Full> {
    buf.get_mut(pos..).and_then(|rest| rest.first_chunk_mut()).ok_or(Full)
}

/// Stores `piece` in the window `w`; returns its length.
#[inline]
fn put(w: &mut [u8; WINDOW], piece: &Piece) -> usize {
    *w = piece.bytes;
    piece.len
}

/// Stores a column's `prefix` at `pos` with a window after it for the value, both in one
/// bounds check; returns the position after the prefix and that window.
#[inline(always)]
fn prefix_at<'a, const SHORT: bool>(
    buf: &'a mut [u8],
    pos: usize,
    prefix: &Piece,
) -> Result<(usize, &'a mut [u8; WINDOW]), Full> {
    let w = buf
        .get_mut(pos..)
        .and_then(|rest| rest.first_chunk_mut::<{ 2 * WINDOW }>())
        .ok_or(Full)?;
    let (at, w) = prefix_in::<SHORT>(w, prefix)?;
    Ok((pos + at, w))
}

/// Stores `prefix` at the start of `w`; returns its length and the window after it (there
/// is always one: the prefix is below a window). `SHORT`: the prefix is a byte or none
/// (CSV, TSV), stored as its byte, not as a whole window.
#[inline(always)]
fn prefix_in<'a, const SHORT: bool>(
    w: &'a mut [u8; 2 * WINDOW],
    prefix: &Piece,
) -> Result<(usize, &'a mut [u8; WINDOW]), Full> {
    let at = if SHORT {
        w[0] = prefix.bytes[0];
        prefix.len & 1
    } else {
        let (head, _) = w.split_at_mut(WINDOW);
        head.copy_from_slice(&prefix.bytes);
        prefix.len % WINDOW
    };
    Ok((at, w[at..].first_chunk_mut().ok_or(Full)?))
}

/// Stores `piece` at `pos`; returns the position after it.
#[inline]
fn piece_at(buf: &mut [u8], pos: usize, piece: &Piece) -> Result<usize, Full> {
    Ok(pos + put(window(buf, pos)?, piece))
}

/// [`push_fixed`] beyond its fast path, at `pos`; returns the position after it.
#[cold]
fn fixed_slow(buf: &mut [u8], pos: usize, v: f64, decimals: usize) -> Result<usize, Full> {
    let mut text = Vec::new();
    push_fixed_slow(&mut text, v, decimals);
    let end = pos + text.len();
    buf.get_mut(pos..end).ok_or(Full)?.copy_from_slice(&text);
    Ok(end)
}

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

/// Writes `n` at the start of `w`; returns its length (at most 3): [`uint_into`] for a
/// byte (triple counts, receivers), its three digits by multiplying with reciprocals
/// and stored as one word. Inline: a call costs more than itself, as the constants the
/// pairs keep in vector registers are loaded again after it.
#[inline]
fn byte_into(w: &mut [u8; WINDOW], n: u8) -> usize {
    let n = u32::from(n);
    let len = 1 + usize::from(n >= 10) + usize::from(n >= 100);
    // The digits most significant first, in the bytes of a word from the lowest.
    let digits = (n / 100) | ((n / 10 % 10) << 8) | ((n % 10) << 16);
    let ascii = (digits + 0x30_3030) >> (8 * (3 - len));
    w[..4].copy_from_slice(&ascii.to_le_bytes());
    len
}

/// 10^k for the decimals the fast path of [`push_fixed`] takes.
const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// `|v·10^d|` must stay below this for the fast path: exactly the numbers that round
/// (half away from zero) below 10^15, so that their digits fit a window and `v·10^d` is
/// an integer exactly where it matters. (It is a double: 10^15 is below 2^50, where the
/// spacing is 1/8.)
const FAST_LIMIT: f64 = 999_999_999_999_999.5;

/// The most bytes [`fixed_into`] writes: a sign, fifteen digits and the point.
const FIXED_BYTES: usize = 17;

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

/// `|v·10^D|` must stay below this for [`Pair`]'s path: exactly the numbers that round
/// (half away from zero) below 10^8, to eight digits (as [`FAST_LIMIT`] for 10^15; the
/// spacing is 2^-26 there).
const PAIR_LIMIT: f64 = 99_999_999.5;

/// Two numbers to write with `D` decimals ([`fixed_into`] for `D < 8`, for numbers whose
/// rounded units in the last place have eight digits or fewer, as all a row holds but the
/// time past 100 s): their digits computed together, two at once in the lanes of SSE2
/// registers on x86-64.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Pair {
    /// Which numbers take this path, a bit each; the others' digits mean nothing.
    fast: u8,
    /// Each number's eight digits in ASCII, leading zeros included, the most significant
    /// in the lowest byte (so in order, stored little-endian).
    ascii: [u64; 2],
    /// Each number's digits that are not zero, a bit each, the most significant digit's
    /// lowest.
    nonzero: [u32; 2],
    /// Which numbers are written with a minus, a bit each: below zero and not rounded to
    /// zero (never "-0.000").
    minus: u8,
}

impl Pair {
    /// `values` times `scale`, to be written with `D` decimals. The same float operations
    /// as [`fixed_into`] (v·scale, then ·10^D, then [`round_half_away`]).
    #[inline(always)]
    fn of<const D: usize>(values: [f64; 2], scale: f64) -> Pair {
        const { assert!(D < 8) };
        #[cfg(target_arch = "x86_64")]
        return sse2::pair(values, scale, POW10[D]);
        #[cfg(not(target_arch = "x86_64"))]
        return Pair::scalar(values, scale, POW10[D]);
    }

    /// [`Pair::of`] a number at a time: the reference of the SSE2 path, and the path of
    /// other targets.
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    fn scalar(values: [f64; 2], scale: f64, pow10: f64) -> Pair {
        let x = values.map(|v| v * scale * pow10);
        // Not below the limit: NaN too.
        let fast = x.map(|x| x.abs() < PAIR_LIMIT);
        let units = x.map(|x| if x.abs() < PAIR_LIMIT { round_half_away(x) } else { 0 });
        let ascii = units.map(|n| digits8(n.unsigned_abs()) + ZEROS);
        let nonzero = ascii.map(|a| {
            (0..8)
                .filter(|k| (a >> (8 * k)) as u8 != b'0')
                .fold(0, |z, k| z | 1 << k)
        });
        let bits = |b: [bool; 2]| u8::from(b[0]) | u8::from(b[1]) << 1;
        Pair {
            fast: bits(fast),
            ascii,
            nonzero,
            minus: bits(units.map(|n| n < 0)),
        }
    }

    /// Writes number `k` of the pair at the start of `w`, as [`fixed_into`] writes it;
    /// returns its length.
    #[inline(always)]
    fn put<const D: usize>(&self, w: &mut [u8; WINDOW], k: usize) -> usize {
        let (ascii, nonzero) = (self.ascii[k & 1], self.nonzero[k & 1]);
        // The leading zeros, but for the D + 1 digits that are always written (0.0012).
        let lead = (nonzero | (1 << (7 - D))).trailing_zeros() as usize;
        let digits = 8 - lead;
        let sign = usize::from(self.minus >> (k & 1)) & 1;
        w[0] = b'-';
        w[sign..sign + 8].copy_from_slice(&(ascii >> (8 * lead)).to_le_bytes());
        if D == 0 {
            return sign + digits;
        }
        // The point and the decimals over what the store before wrote past the integer part.
        let point = sign + digits - D;
        let fraction = ((ascii >> (8 * (8 - D))) << 8) | u64::from(b'.');
        w[point..point + 8].copy_from_slice(&fraction.to_le_bytes());
        sign + digits + 1
    }
}

/// [`Pair::of`] in SSE2 (in every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use std::arch::x86_64::*;

    use super::{PAIR_LIMIT, Pair};

    /// SAFETY, for every `unsafe` block here: the intrinsics need SSE2, which every x86-64
    /// CPU has (it is in the target's baseline features); the loads read the arrays they
    /// are given, with the unaligned loads that ask no alignment.
    #[inline(always)]
    pub(super) fn pair(values: [f64; 2], scale: f64, pow10: f64) -> Pair {
        unsafe {
            let v = _mm_loadu_pd(values.as_ptr());
            let x = _mm_mul_pd(_mm_mul_pd(v, _mm_set1_pd(scale)), _mm_set1_pd(pow10));
            let abs = _mm_and_pd(x, _mm_castsi128_pd(_mm_set1_epi64x(i64::MAX)));
            // Not below the limit: NaN too.
            let fast = _mm_movemask_pd(_mm_cmplt_pd(abs, _mm_set1_pd(PAIR_LIMIT)));
            // round_half_away of |x| (below 10^8, so in 32 bits), as of x with its sign:
            // the sum is the same but for the sign.
            let half = _mm_set1_pd(0.5 - f64::EPSILON / 4.0);
            let units = _mm_cvttpd_epi32(_mm_add_pd(abs, half));
            let nonzero = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(units, _mm_setzero_si128())));
            let minus = _mm_movemask_pd(x) & nonzero;
            // As digits8 does in the lanes of a word, in those of a register (P. Khuong's
            // method): each number's two halves of four digits, in 32-bit lanes…
            let units = _mm_unpacklo_epi32(units, _mm_setzero_si128());
            let high = _mm_srli_epi64(_mm_mul_epu32(units, _mm_set1_epi32(0xd1b7_1759_u32 as i32)), 45);
            let low = _mm_sub_epi32(units, _mm_mul_epu32(high, _mm_set1_epi32(10_000)));
            let halves = _mm_shuffle_epi32(_mm_or_si128(high, _mm_slli_epi64(low, 16)), 0b00_00_10_00);
            // …then in 16-bit lanes their pairs of digits (x·10486 >> 20 = x / 100 for
            // x < 43 699)…
            let hundreds = _mm_srli_epi16(_mm_mulhi_epu16(halves, _mm_set1_epi16(10_486)), 4);
            let rest = _mm_sub_epi16(halves, _mm_mullo_epi16(hundreds, _mm_set1_epi16(100)));
            let pairs = _mm_unpacklo_epi16(hundreds, rest);
            // …then their digits, a byte each (x·6592 >> 16 = x·103 >> 10 = x / 10 for x < 179).
            let tens = _mm_mulhi_epu16(pairs, _mm_set1_epi16(6_592));
            let ones = _mm_sub_epi16(pairs, _mm_mullo_epi16(tens, _mm_set1_epi16(10)));
            let digits = _mm_or_si128(tens, _mm_slli_epi16(ones, 8));
            let nonzero = _mm_movemask_epi8(_mm_cmpeq_epi8(digits, _mm_setzero_si128())) as u32 ^ 0xffff;
            let ascii = _mm_add_epi8(digits, _mm_set1_epi8(b'0' as i8));
            Pair {
                fast: fast as u8,
                ascii: [
                    _mm_cvtsi128_si64(ascii) as u64,
                    _mm_cvtsi128_si64(_mm_unpackhi_epi64(ascii, ascii)) as u64,
                ],
                nonzero: [nonzero & 0xff, nonzero >> 8],
                minus: minus as u8,
            }
        }
    }
}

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

    /// Both numbers of a pair as [`Pair`] writes them, and as [`fixed_into`] does; the
    /// lanes that do not take the pair's path as `None`.
    fn pair_both_ways<const D: usize>(values: [f64; 2], scale: f64) -> [(Option<String>, String); 2] {
        let pair = Pair::of::<D>(values, scale);
        // The SSE2 lanes hold what the scalar reference computes, lane for lane.
        let reference = Pair::scalar(values, scale, POW10[D]);
        assert_eq!(pair.fast, reference.fast, "{values:?}");
        for k in 0..2 {
            if pair.fast & (1 << k) != 0 {
                assert_eq!(
                    (pair.ascii[k], pair.nonzero[k], pair.minus & (1 << k)),
                    (reference.ascii[k], reference.nonzero[k], reference.minus & (1 << k)),
                    "{values:?} lane {k}"
                );
            }
        }
        [0, 1].map(|k| {
            let text = |w: &[u8; WINDOW], len| String::from_utf8(w[..len].to_vec()).unwrap();
            let mut w = [b'x'; WINDOW];
            let fast = (pair.fast & (1 << k) != 0).then(|| {
                let len = pair.put::<D>(&mut w, k);
                text(&w, len)
            });
            let mut r = [b'x'; WINDOW];
            let slow = match fixed_into::<D>(&mut r, values[k] * scale) {
                Some(len) => text(&r, len),
                None => "none".into(),
            };
            (fast, slow)
        })
    }

    #[test]
    fn pairs_are_written_as_fixed_decimals_are() {
        use proptest::prelude::*;
        fn check<const D: usize>(values: [f64; 2], scale: f64) -> Result<(), TestCaseError> {
            for (fast, slow) in pair_both_ways::<D>(values, scale) {
                if let Some(fast) = fast {
                    prop_assert_eq!(fast, slow, "{:?} ×{} at {}", values, scale, D);
                }
            }
            Ok(())
        }
        // Near the rounding ties k + 0.5 units in the last place, near the pair's limit
        // (eight digits), small, and anything (NaN, infinities, huge).
        let ties = (-100_000_000i64..100_000_000, 0usize..8, any::<bool>()).prop_map(|(k, d, up)| {
            let t = (k as f64 + 0.5) / 10f64.powi(d as i32);
            if up { t.next_up() } else { t }
        });
        let limit = (0.9e8f64..1.1e8, 0usize..8).prop_map(|(x, d)| x / 10f64.powi(d as i32));
        let bits = any::<u64>().prop_map(f64::from_bits);
        let value = prop_oneof![
            ties,
            limit,
            -1e-3f64..1e-3,
            -400.0f64..400.0,
            bits,
            Just(0.0),
            Just(-0.0)
        ];
        let scale = prop::sample::select(vec![1.0, 1000.0, 180.0 / std::f64::consts::PI]);
        proptest!(ProptestConfig::with_cases(20_000), |(a in value.clone(), b in value, scale in scale)| {
            let v = [a, b];
            check::<0>(v, scale)?;
            check::<1>(v, scale)?;
            check::<2>(v, scale)?;
            check::<3>(v, scale)?;
            check::<4>(v, scale)?;
            check::<5>(v, scale)?;
            check::<6>(v, scale)?;
            check::<7>(v, scale)?;
        });
        // Every count of digits, signs and zeros that round to zero, at 0, 3, 4 and 6.
        for e in 0..9 {
            for v in [0.0, 0.4, 0.5, 1.0, 5.0, 9.0, 10.0 - 0.5] {
                let x = v * 10f64.powi(e);
                for values in [[x, -x], [-x, x]] {
                    for (fast, slow) in pair_both_ways::<0>(values, 1.0)
                        .into_iter()
                        .chain(pair_both_ways::<3>(values.map(|v| v / 1e3), 1.0))
                        .chain(pair_both_ways::<4>(values.map(|v| v / 1e4), 1.0))
                        .chain(pair_both_ways::<6>(values.map(|v| v / 1e6), 1.0))
                    {
                        // All but 10^8 and beyond take the pair's path.
                        assert_eq!(fast.as_ref().unwrap_or(&slow), &slow, "{values:?}");
                        assert_eq!(fast.is_some(), x < 99_999_999.5, "{values:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn pair_digits_are_right_for_every_half() {
        // Every four digits in either half, and the halves' split, beside a second number.
        for n in (0..10_000u32).flat_map(|k| [k, k * 10_000, k * 10_000 + 9_999 - k, 99_999_999 - k]) {
            let x = f64::from(n);
            for values in [[x, 12_345_678.0], [-7.0, x]] {
                let (pair, reference) = (Pair::of::<0>(values, 1.0), Pair::scalar(values, 1.0, 1.0));
                assert_eq!(pair, reference, "{values:?}");
                let k = usize::from(values[0] != x);
                assert_eq!(&pair.ascii[k].to_le_bytes(), format!("{n:08}").as_bytes(), "{n}");
                assert_eq!(
                    pair.nonzero[k],
                    (0..8)
                        .filter(|&d| format!("{n:08}").as_bytes()[d] != b'0')
                        .fold(0, |z, d| z | 1 << d)
                );
            }
        }
    }

    #[test]
    fn whole_numbers_and_flags_are_written_in_full() {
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
            let mut w = [b'x'; WINDOW];
            let len = byte_into(&mut w, n);
            assert_eq!(String::from_utf8(w[..len].to_vec()).unwrap(), n.to_string());
        }
        let csv = Layout::new(Table::Combined, Units::default(), crate::table::Format::Csv);
        for bits in 0..(1u16 << FLAG_NAMES.len()) {
            let mut buf = [0; 512];
            let len = csv.flags(&mut buf, 0, Flags(bits)).unwrap();
            assert_eq!(String::from_utf8(buf[..len].to_vec()).unwrap(), Flags(bits).to_string());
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
        use crate::table::Format;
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
        let layouts: Vec<(Layout, (Table, Units))> = [Table::Combined, Table::Cartesian, Table::Joints]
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
            .collect();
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
    }

    #[test]
    fn every_piece_fits_its_window() {
        use crate::table::Format;
        for table in [Table::Combined, Table::Cartesian, Table::Joints] {
            for format in [Format::Csv, Format::Tsv, Format::Jsonl] {
                for length in [LengthUnit::M, LengthUnit::Mm] {
                    for angle in [AngleUnit::Deg, AngleUnit::Rad] {
                        let layout = Layout::new(table, Units { length, angle }, format);
                        // Each column's prefix, in the order of the ops.
                        let prefixes: Vec<Piece> = (layout.ops.iter())
                            .flat_map(|op| match op {
                                Op::Pair { prefixes, .. } => prefixes.to_vec(),
                                Op::Number { prefix, .. } => vec![*prefix],
                                Op::Field(col) => vec![col.prefix],
                            })
                            .collect();
                        assert_eq!(prefixes.len(), layout.names().len());
                        for (prefix, name) in prefixes.iter().zip(layout.names()) {
                            // The separator (or `{`), and for JSON the quoted name and colon.
                            let want = 1 + if format == Format::Jsonl { name.len() + 3 } else { 0 };
                            assert!(prefix.len == want || prefix.len == want - 1, "{name}");
                        }
                    }
                }
            }
        }
        for (piece, name) in FLAG_PIECES.iter().zip(FLAG_NAMES) {
            assert_eq!(&piece.bytes[..piece.len], format!("{name};").as_bytes());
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
