//! Output rows (docs/design.md §4): one per input sample, with the Cartesian trajectory (Q, P1,
//! orientation), the joint trajectory, labels, triple counts, spreads, status and flags.

use std::fmt;
use std::io::Write;

use nalgebra::Vector3;

use crate::kinematics::{self, Elbow, Shoulder, Wrist};
use crate::rig::{Rig, Solver, SoundSpeed};
use crate::select::{Outcome, reliability};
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

impl Flags {
    /// Appends the flags' names, `;`-separated, in [`FLAG_NAMES`] order.
    pub fn write(self, out: &mut Vec<u8>) {
        // The set bits lowest first, which is FLAG_NAMES order.
        let mut bits = self.0 & ((1 << FLAG_NAMES.len()) - 1);
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            out.extend_from_slice(FLAG_NAMES[k].as_bytes());
            bits &= bits - 1;
            if bits != 0 {
                out.push(b';');
            }
        }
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
        Measured::new(rig, sample, solved).select(rig, outcome)
    }
}

/// What a row takes from the five stages, before selection: all of it but the joints,
/// labels and the flags selection adds. Computed beside the stages (in parallel), so
/// that only this, not the stages' whole output, waits for the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    row: Row,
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
    /// The row's measured part.
    pub fn new(rig: &Rig, sample: &Sample, solved: &Solved) -> Measured {
        let av = &solved.averaged;
        let paper = rig.sensor.solver == Solver::Paper;
        let mut flags = Flags::default();
        // The paper's solver: triples whose spheres miss each other (the tracker's own
        // reliability test). The refined solvers: the residual of the final fit against
        // the stated count noise. Both: |P1 − Q| off the tool length.
        let inconsistent = if paper {
            reliability(rig, solved).inconsistent_ranges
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
        let row = Row {
            time_s: sample.time_s,
            wrist_m: None,
            tool_m: None,
            euler_rad: None,
            theta_rad: [None; 6],
            shoulder: None,
            elbow: None,
            wrist: None,
            wrist_triples: av.wrist.triples,
            tool_triples: av.tool.triples,
            wrist_spread_m: None,
            tool_spread_m: None,
            status: Status::NoFix,
            flags,
            wrist_residual_m: av.wrist.residual_m,
            tool_residual_m: av.tool.residual_m,
            wrist_rejected: av.wrist.rejected_receivers,
            tool_rejected: av.tool.rejected_receivers,
            sound_speed_mps,
            temp_est_c,
        };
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
            row,
            located,
            tool: av.tool.fix.map(|p1| (p1.base_m, p1.spread_m)),
        }
    }

    /// The whole row, with what selection chose.
    pub fn select(self, _rig: &Rig, outcome: &Outcome) -> Row {
        let mut row = self.row;
        let (chosen, q) = match (outcome, self.located) {
            (Outcome::Solved(c), Some(q)) => (c, q),
            (Outcome::Unreachable(_), _) => {
                row.flags.set(Flags::UNREACHABLE, true);
                return row;
            }
            // No wrist fix: nothing was solved.
            _ => return row,
        };
        row.wrist_m = Some(q.wrist_m);
        row.wrist_spread_m = Some(q.spread_m);
        if let Some((p1, spread)) = self.tool {
            row.tool_m = Some(p1);
            row.tool_spread_m = Some(spread);
        }
        row.theta_rad = chosen.theta_rad;
        row.shoulder = Some(chosen.shoulder);
        row.elbow = Some(chosen.elbow);
        row.wrist = chosen.wrist;
        if let [Some(t1), Some(t2), Some(t3), Some(t4), Some(t5), Some(t6)] = chosen.theta_rad {
            let rotation = kinematics::rotation06(&[t1, t2, t3, t4, t5, t6]);
            row.euler_rad = Some(kinematics::euler_zxz(&rotation));
        }
        let notes = chosen.notes;
        row.flags.set(
            Flags::SHOULDER_SINGULAR,
            q.shoulder_singular || notes.shoulder_ambiguous,
        );
        row.flags
            .set(Flags::ELBOW_SINGULAR, q.elbow_singular || notes.elbow_ambiguous);
        row.flags
            .set(Flags::WRIST_SINGULAR, chosen.wrist_singular || notes.wrist_ambiguous);
        row.flags.set(Flags::JOINT_LIMIT, !chosen.feasible);
        row.flags.set(Flags::TOOL_NO_FIX, chosen.wrist.is_none());
        row.flags.set(Flags::THETA6_ASSUMED, chosen.theta6_assumed);
        row.flags.set(Flags::REACQUIRED, notes.reacquired);
        row.flags.set(Flags::INCONSISTENT_RANGES, notes.spread_outlier);
        row.status = if row.flags.warrant_attention() {
            Status::Flagged
        } else {
            Status::Ok
        };
        row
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

/// How a table is written: its columns, units and format.
#[derive(Debug, Clone)]
pub struct Layout {
    fields: Vec<Field>,
    writer: crate::table::Writer,
    length: (f64, usize),
    angle: (f64, usize),
    /// A generous size of one row, bytes (its keys, and a number's worth per field).
    row_bytes: usize,
}

impl Layout {
    pub fn new(table: Table, units: Units, format: crate::table::Format) -> Layout {
        let fields: Vec<Field> = COLUMNS
            .iter()
            .filter(|(_, t)| {
                matches!(
                    (t, table),
                    (In::All, _)
                        | (_, Table::Combined)
                        | (In::Cartesian, Table::Cartesian)
                        | (In::Joints, Table::Joints)
                )
            })
            .map(|(f, _)| *f)
            .collect();
        let names: Vec<String> = fields.iter().map(|f| name(*f, units)).collect();
        let row_bytes =
            names.iter().map(|n| n.len() + 40).sum::<usize>() + FLAG_NAMES.iter().map(|n| n.len() + 1).sum::<usize>();
        Layout {
            fields,
            row_bytes,
            writer: crate::table::Writer::new(format, names),
            length: units.length_scale(),
            angle: units.angle_scale(),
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
        let w = &self.writer;
        let ((ls, ld), (asc, ad)) = (self.length, self.angle);
        let num = |out: &mut Vec<u8>, v: Option<f64>, scale: f64, d: usize| match v {
            Some(v) if v.is_finite() => push_fixed(out, v * scale, d),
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
            // An empty set is an empty field (null), like any value that is not there.
            if set.iter().next().is_none() {
                return w.empty(out);
            }
            w.quote(out);
            for (k, r) in set.iter().enumerate() {
                if k > 0 {
                    out.push(b';');
                }
                push_uint(out, (r + 1) as u64);
            }
            w.quote(out);
        };
        // Room for the whole row at once, so that it grows the buffer once at most.
        out.reserve(self.row_bytes);
        w.start(out);
        for (k, f) in self.fields.iter().enumerate() {
            w.field(out, k);
            match *f {
                Field::Time => num(out, Some(row.time_s), 1.0, 6),
                Field::Wrist(i) => num(out, row.wrist_m.map(|p| p[i]), ls, ld),
                Field::Tool(i) => num(out, row.tool_m.map(|p| p[i]), ls, ld),
                Field::Euler(i) => num(out, row.euler_rad.map(|e| e[i]), asc, ad),
                Field::Theta(i) => num(out, row.theta_rad[i], asc, ad),
                Field::Shoulder => text(out, row.shoulder.map(Shoulder::as_str)),
                Field::Elbow => text(out, row.elbow.map(Elbow::as_str)),
                Field::WristLabel => text(out, row.wrist.map(Wrist::as_str)),
                Field::WristTriples => push_uint(out, u64::from(row.wrist_triples)),
                Field::ToolTriples => push_uint(out, u64::from(row.tool_triples)),
                Field::WristSpread => num(out, row.wrist_spread_m, ls, ld),
                Field::ToolSpread => num(out, row.tool_spread_m, ls, ld),
                Field::Status => text(out, Some(row.status.as_str())),
                Field::Flags => {
                    w.quote(out);
                    row.flags.write(out);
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
}

/// Appends a whole number.
pub(crate) fn push_uint(out: &mut Vec<u8>, n: u64) {
    let mut chunk = Chunk::new();
    let start = chunk.uint(Chunk::END, n);
    chunk.push_to(out, start);
}

/// "00", "01", … "99": two digits a step, half the divisions of one at a time.
static DIGIT_PAIRS: [[u8; 2]; 100] = {
    let mut t = [[0u8; 2]; 100];
    let mut i = 0;
    while i < 100 {
        t[i] = [b'0' + (i / 10) as u8, b'0' + (i % 10) as u8];
        i += 1;
    }
    t
};

/// A number being written right to left, ending at byte 32 of a 64-byte buffer, so that
/// it leaves as one fixed-size copy (a few vector moves, no call to memcpy) whatever its
/// length. At most 32 bytes are written, so the positions stay in the buffer (the masks
/// only tell the compiler so).
struct Chunk {
    buf: [u8; 64],
}

impl Chunk {
    const END: usize = 32;

    #[inline]
    fn new() -> Chunk {
        Chunk { buf: [0; 64] }
    }

    /// Writes `b` before `pos`; returns the new start.
    #[inline]
    fn byte(&mut self, pos: usize, b: u8) -> usize {
        let p = pos.wrapping_sub(1) & 63;
        self.buf[p] = b;
        p
    }

    /// Writes the last two digits of `n` before `pos`; returns the new start.
    #[inline]
    fn pair(&mut self, pos: usize, n: u64) -> usize {
        let [hi, lo] = DIGIT_PAIRS[(n % 100) as usize];
        let p = pos.wrapping_sub(2) & 63;
        self.buf[p] = hi;
        self.buf[(p + 1) & 63] = lo;
        p
    }

    /// Exactly `D` digits of `n < 10^D`, zero-padded, before `pos`.
    #[inline]
    fn digits<const D: usize>(&mut self, mut pos: usize, mut n: u64) -> usize {
        for _ in 0..D / 2 {
            pos = self.pair(pos, n);
            n /= 100;
        }
        if D % 2 == 1 {
            pos = self.byte(pos, b'0' + (n % 10) as u8);
        }
        pos
    }

    /// The digits of `n` (at most 20) before `pos`.
    #[inline]
    fn uint(&mut self, mut pos: usize, mut n: u64) -> usize {
        while n >= 100 {
            pos = self.pair(pos, n);
            n /= 100;
        }
        if n >= 10 {
            self.pair(pos, n)
        } else {
            self.byte(pos, b'0' + n as u8)
        }
    }

    /// Appends the text from `start` to [`Chunk::END`]: 32 bytes in one copy, cut back.
    #[inline]
    fn push_to(&self, out: &mut Vec<u8>, start: usize) {
        let len = out.len();
        let start = start.min(Chunk::END);
        let window: &[u8; 32] = self.buf[start..][..32].try_into().unwrap_or(&[0; 32]);
        out.extend_from_slice(window);
        out.truncate(len + (Chunk::END - start));
    }
}

/// 10^k for the decimals the fast path of [`push_fixed`] takes.
const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// `|v·10^d|` rounded must stay below this for the fast path: its digits fit a chunk and
/// `v·10^d` is an integer exactly where it matters.
const FAST_LIMIT: u64 = 1_000_000_000_000_000;

/// Rounds half away from zero, like `f64::round` (a libm call on the baseline x86-64),
/// for `|x| < 1e15`: the truncation and the remainder `x − trunc(x)` are exact there.
#[inline]
fn round_half_away(x: f64) -> i64 {
    let t = x as i64;
    let frac = x - t as f64;
    if frac >= 0.5 {
        t + 1
    } else if frac <= -0.5 {
        t - 1
    } else {
        t
    }
}

/// [`push_fixed`] for `D` decimals, `|v·10^D| < 1e15`: the sign, the integer part and the
/// `D` fraction digits written into one chunk.
#[inline]
fn push_fixed_fast<const D: usize>(out: &mut Vec<u8>, v: f64) -> bool {
    let x = v * POW10[D];
    // Not below the limit: NaN and infinities too.
    if x.abs().partial_cmp(&(FAST_LIMIT as f64)) != Some(std::cmp::Ordering::Less) {
        return false;
    }
    let n = round_half_away(x);
    let m = n.unsigned_abs();
    if m >= FAST_LIMIT {
        return false;
    }
    let scale = 10u64.pow(D as u32);
    let mut chunk = Chunk::new();
    let mut pos = Chunk::END;
    if D > 0 {
        pos = chunk.digits::<D>(pos, m % scale);
        pos = chunk.byte(pos, b'.');
    }
    pos = chunk.uint(pos, m / scale);
    if n < 0 {
        pos = chunk.byte(pos, b'-');
    }
    chunk.push_to(out, pos);
    true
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
    // Fast path: an integer number of units in the last place, written two digits at a
    // time — the float formatter costs more than the whole pipeline otherwise.
    let done = match decimals {
        0 => push_fixed_fast::<0>(out, v),
        1 => push_fixed_fast::<1>(out, v),
        2 => push_fixed_fast::<2>(out, v),
        3 => push_fixed_fast::<3>(out, v),
        4 => push_fixed_fast::<4>(out, v),
        5 => push_fixed_fast::<5>(out, v),
        6 => push_fixed_fast::<6>(out, v),
        7 => push_fixed_fast::<7>(out, v),
        8 => push_fixed_fast::<8>(out, v),
        9 => push_fixed_fast::<9>(out, v),
        _ => false,
    };
    if done {
        return;
    }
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
        ] {
            for d in 0..12 {
                let (fast, reference) = fixed_both_ways(v, d);
                assert_eq!(fast, reference, "{v:e} at {d}");
            }
        }
    }

    #[test]
    fn whole_numbers_and_flags_are_written_in_full() {
        for n in [0u64, 7, 10, 99, 100, 12345, u64::MAX] {
            let mut a = Vec::new();
            push_uint(&mut a, n);
            assert_eq!(String::from_utf8(a).unwrap(), format!("{n}"));
        }
        for bits in 0..(1u16 << FLAG_NAMES.len()) {
            let mut a = Vec::new();
            Flags(bits).write(&mut a);
            assert_eq!(String::from_utf8(a).unwrap(), Flags(bits).to_string());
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
