//! Pictures of tables (`ulmd plot`): a trajectory table (the output of `run`, or the
//! simulator's truth) as the paper's Figure 17 — x, y, z against time, the wrist path on
//! two planes, θ1…θ6 against time — or a count log as its Figure 19, each receiver's
//! counts against time with the blocked stretches shaded.
//!
//! Three steps, each public: [`read_table`] reads a table through [`crate::input`]
//! (columns matched by name and unit suffix, never by position); [`figure`] lays one or
//! two tables out as a [`Figure`] of panels, lines, shaded stretches and marks (plain
//! data, testable without drawing); [`render`] draws a figure as SVG or PNG bytes.
//!
//! An empty field is a gap in its line, never a zero; no NaN or infinity reaches a
//! picture (numbers are read with [`crate::input::parse_finite`]).

use std::path::Path;

use crate::error::PlotError;

mod draw;
mod layout;
mod read;

pub use layout::figure;
pub use read::read_table;

/// The picture's file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    Svg,
    Png,
}

impl ImageFormat {
    /// The format a file name asks for by its extension (`.svg`, `.png`, any case).
    pub fn from_path(path: &Path) -> Option<ImageFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "svg" => Some(ImageFormat::Svg),
            "png" => Some(ImageFormat::Png),
            _ => None,
        }
    }
}

/// One table read for plotting.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotTable {
    /// The name legends give it (the file's name).
    pub name: String,
    /// The name messages give it (the path as given).
    pub source: String,
    pub data: TableData,
}

/// What a table holds.
#[derive(Debug, Clone, PartialEq)]
pub enum TableData {
    Trajectory(Trajectory),
    Counts(CountLog),
}

impl TableData {
    fn kind(&self) -> &'static str {
        match self {
            TableData::Trajectory(_) => "trajectory table",
            TableData::Counts(_) => "count log",
        }
    }
}

/// Length unit of a trajectory table's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Length {
    M,
    Mm,
}

/// Angle unit of a trajectory table's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Angle {
    Deg,
    Rad,
}

/// A trajectory table's plottable columns, one entry per row; `None` is an empty field
/// (or a column the table lacks). Lengths in metres, angles in degrees, whatever the
/// table's own units (kept in `length`, `angle` for the axes).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// `time_s`, or `None` for every row when the table has no such column.
    pub time_s: Vec<Option<f64>>,
    pub has_time: bool,
    /// Wrist centre Q: x, y, z, metres.
    pub wrist_m: [Vec<Option<f64>>; 3],
    /// Tool point P1: x, y, z, metres.
    pub tool_m: [Vec<Option<f64>>; 3],
    /// θ1…θ6, degrees.
    pub theta_deg: [Vec<Option<f64>>; 6],
    /// Which of the columns above the table has (wrist x, y, z, tool x, y, z, θ1…θ6).
    pub present: [bool; 12],
    /// The unit of the table's first length column, if any.
    pub length: Option<Length>,
    /// The unit of the table's first angle column, if any.
    pub angle: Option<Angle>,
    /// shoulder, elbow, wrist labels; `None` when any is empty or the table has none.
    pub config: Vec<Option<[String; 3]>>,
    /// The row's trouble, if any: `status` flagged or no_fix (with the flags, except
    /// the informational `theta6_assumed`), or flags alone when there is no status.
    pub trouble: Vec<Option<Trouble>>,
}

/// What is wrong with a row.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Trouble {
    /// `flagged`, `no_fix`, or `flags` (a table with flags but no status).
    pub status: String,
    /// Its flags, in the table's order.
    pub flags: Vec<String>,
}

impl Trouble {
    /// `no_fix: unreachable`, `flagged: elbow_singular`, or the status alone.
    pub fn label(&self) -> String {
        if self.flags.is_empty() {
            self.status.clone()
        } else {
            format!("{}: {}", self.status, self.flags.join(", "))
        }
    }
}

/// A count log's receivers, one entry per row: `Some(count)` for an echo, `None` for a
/// blocked receiver (0, empty, at or above the rig's max_count, within the latency).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CountLog {
    pub time_s: Vec<Option<f64>>,
    pub has_time: bool,
    /// Receivers 1..8 of the wrist array; an empty vector for a column the log lacks.
    pub wrist: [Vec<Option<u32>>; 8],
    /// Receivers 1..8 of the tool array.
    pub tool: [Vec<Option<u32>>; 8],
}
/// A colour, 8 bits a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

/// A figure: a title, one legend for every panel, and rows of panels.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    /// Size in pixels (the SVG's user units, the PNG's pixels).
    pub width: u32,
    pub height: u32,
    /// The legend under the title, laid out in lines of entries.
    pub legend: Vec<Vec<LegendEntry>>,
    /// Rows of panels, each row with its height in pixels.
    pub rows: Vec<(u32, Vec<Panel>)>,
}

/// One entry of the legend: a swatch and its label.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    pub label: String,
    pub color: Rgb,
    pub swatch: Swatch,
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Swatch {
    /// A line of this width, pixels.
    Line(u32),
    /// A shaded box, as a stretch.
    Area,
    /// A vertical mark.
    Mark,
}

/// One chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub lines: Vec<Line>,
    /// Shaded stretches of x.
    pub spans: Vec<Span>,
    /// Vertical marks at an x (configuration changes).
    pub marks: Vec<Mark>,
    /// One unit of x is as long as one unit of y (a path on a plane).
    pub equal_aspect: bool,
    /// The least y range shown, so a constant line sits in a readable axis.
    pub min_y_span: f64,
}

/// A plotted series: its points, split at gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// What it is (its legend entry says it by colour).
    pub label: String,
    pub color: Rgb,
    /// Stroke width, pixels.
    pub width: u32,
    /// Runs of points without a gap.
    pub segments: Vec<Vec<(f64, f64)>>,
}

/// A shaded stretch of x; `label` is its legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Span {
    pub x0: f64,
    pub x1: f64,
    pub label: String,
    /// A word written in the stretch where it is wide enough (`no_fix`, `blocked`).
    pub tag: String,
    pub color: Rgb,
}

/// A vertical mark at x.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    pub x: f64,
    /// Written along the mark; empty for none.
    pub label: String,
    pub color: Rgb,
}

/// Draws a figure.
pub fn render(fig: &Figure, format: ImageFormat) -> Result<Vec<u8>, PlotError> {
    draw::render(fig, format)
}
