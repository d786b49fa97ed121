//! Laying tables out as a figure: which panels, which lines, what is shaded and marked.
//! Plain data: every decision about a picture's content is made (and tested) here.

use std::collections::BTreeMap;

use super::{
    Angle, CountLog, Figure, LegendEntry, Length, Line, Mark, Panel, PlotTable, Rgb, Span, Swatch, TableData,
    Trajectory, Trouble,
};
use crate::error::PlotError;

/// The figure's width, pixels.
pub(super) const WIDTH: u32 = 1500;
/// The title's height, pixels.
pub(super) const TITLE_HEIGHT: u32 = 40;
/// One line of the legend, pixels.
pub(super) const LEGEND_LINE: u32 = 24;
/// The legend's text size, pixels, and a generous width of one character at that size
/// (the layout is decided before any font is at hand).
pub(super) const LEGEND_FONT: u32 = 13;
const LEGEND_CHAR: u32 = 8;
/// A legend entry's width beside its text: the swatch and the gaps.
pub(super) const LEGEND_SWATCH: u32 = 28;
const LEGEND_GAP: u32 = 22;

/// Series colours of the first table (strong, thick) and the second (dark, thin, drawn
/// on top, so a measured path shows around its truth).
const WRIST: [Rgb; 2] = [Rgb(31, 119, 180), Rgb(10, 30, 70)];
const TOOL: [Rgb; 2] = [Rgb(255, 127, 14), Rgb(110, 50, 0)];
const JOINT: [Rgb; 2] = [Rgb(44, 160, 44), Rgb(0, 60, 0)];
const LINE_WIDTH: [u32; 2] = [3, 1];
const NO_FIX: Rgb = Rgb(214, 39, 40);
const FLAGGED: Rgb = Rgb(255, 170, 30);
const OTHER_TROUBLE: Rgb = Rgb(148, 103, 189);
const CONFIG_MARK: Rgb = Rgb(60, 60, 60);
const BLOCKED_BOTH: Rgb = Rgb(110, 110, 110);
const BLOCKED_WRIST: Rgb = Rgb(110, 170, 230);
const BLOCKED_TOOL: Rgb = Rgb(250, 190, 120);

/// A line with more points than this is thinned, so a million-row log makes a picture
/// of a bounded size; thinning keeps each stretch's least and greatest value.
const MAX_POINTS: usize = 4000;
/// Stretches and marks closer than this fraction of the x range are drawn as one.
const MERGE_FRACTION: f64 = 1.0 / 1500.0;
/// More configuration changes than this are drawn without their labels.
const MAX_MARK_LABELS: usize = 12;
/// The legend's label for configuration marks.
pub const CONFIG_LEGEND: &str = "configuration change";

/// Lays out one table, or two overlaid (the second e.g. the simulator's truth), as a
/// figure; the two must be of one kind.
pub fn figure(tables: &[PlotTable]) -> Result<Figure, PlotError> {
    let first = tables.first().ok_or(PlotError::NoTables)?;
    for t in &tables[1..] {
        if t.data.kind() != first.data.kind() {
            return Err(PlotError::Mixed {
                first: first.source.clone(),
                first_kind: first.data.kind(),
                second: t.source.clone(),
                second_kind: t.data.kind(),
            });
        }
    }
    // Two tables of one file name (a/expected.csv, b/expected.csv) are told apart by path.
    let names: Vec<String> = if tables.len() > 1 && tables.iter().all(|t| t.name == first.name) {
        tables.iter().map(|t| t.source.clone()).collect()
    } else {
        tables.iter().map(|t| t.name.clone()).collect()
    };
    let mut fig = match &first.data {
        TableData::Trajectory(_) => {
            let trajs: Vec<&Trajectory> = tables
                .iter()
                .filter_map(|t| match &t.data {
                    TableData::Trajectory(x) => Some(x),
                    TableData::Counts(_) => None,
                })
                .collect();
            trajectory_figure(&trajs, &names)
        }
        TableData::Counts(_) => {
            let logs: Vec<&CountLog> = tables
                .iter()
                .filter_map(|t| match &t.data {
                    TableData::Counts(x) => Some(x),
                    TableData::Trajectory(_) => None,
                })
                .collect();
            counts_figure(&logs, &names)
        }
    };
    fig.height =
        TITLE_HEIGHT + LEGEND_LINE * fig.legend.len() as u32 + 8 + fig.rows.iter().map(|(h, _)| h).sum::<u32>();
    Ok(fig)
}

/// Lays legend entries out in lines that fit the figure's width.
fn legend_lines(entries: Vec<LegendEntry>) -> Vec<Vec<LegendEntry>> {
    let mut lines: Vec<Vec<LegendEntry>> = Vec::new();
    let mut used = 0;
    for e in entries {
        let w = LEGEND_SWATCH + LEGEND_CHAR * e.label.chars().count() as u32 + LEGEND_GAP;
        match lines.last_mut() {
            Some(line) if used + w <= WIDTH - 32 => {
                line.push(e);
                used += w;
            }
            _ => {
                lines.push(vec![e]);
                used = w;
            }
        }
    }
    lines
}

/// The x of each row: its time, or its sample number when any table lacks time_s (so
/// overlaid tables share one axis).
fn xs(time_s: &[Option<f64>], use_time: bool) -> Vec<Option<f64>> {
    if use_time {
        time_s.to_vec()
    } else {
        (0..time_s.len()).map(|k| Some(k as f64)).collect()
    }
}

/// How a line is thinned when it has more than [`MAX_POINTS`] points.
#[derive(Debug, Clone, Copy)]
enum Thin {
    /// A curve against time: each stretch keeps its least and greatest y, and gaps
    /// narrower than this much x (under a pixel) are closed.
    Envelope { min_gap: f64 },
    /// A path on a plane: every n-th point.
    Stride,
}

/// Splits (x, y) pairs into runs without a gap, each thinned to its share of
/// [`MAX_POINTS`].
fn segments(x: &[Option<f64>], y: &[Option<f64>], thin: Thin) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut run = Vec::new();
    for (a, b) in x.iter().zip(y) {
        match (a, b) {
            (Some(a), Some(b)) => run.push((*a, *b)),
            _ if !run.is_empty() => out.push(std::mem::take(&mut run)),
            _ => {}
        }
    }
    if !run.is_empty() {
        out.push(run);
    }
    let envelope = matches!(thin, Thin::Envelope { .. });
    if let Thin::Envelope { min_gap } = thin
        && out.len() > 1
        && min_gap > 0.0
    {
        // A gap too narrow to see would only cut the line into invisible pieces (a log
        // with every other sample blocked: a polyline per sample).
        let mut merged: Vec<Vec<(f64, f64)>> = Vec::with_capacity(out.len());
        for seg in out {
            match merged.last_mut() {
                Some(prev) if seg[0].0 - prev[prev.len() - 1].0 <= min_gap => prev.extend(seg),
                _ => merged.push(seg),
            }
        }
        out = merged;
    }
    let total: usize = out.iter().map(Vec::len).sum();
    if total <= MAX_POINTS {
        return out;
    }
    // Each chunk of `n` points gives two (envelope) or one.
    let n = if envelope {
        total.div_ceil(MAX_POINTS / 2)
    } else {
        total.div_ceil(MAX_POINTS)
    };
    out.into_iter()
        .map(|seg| {
            let last = seg[seg.len() - 1];
            let mut thin: Vec<(f64, f64)> = Vec::new();
            for chunk in seg.chunks(n) {
                if envelope {
                    let lo = chunk.iter().enumerate().min_by(|a, b| a.1.1.total_cmp(&b.1.1));
                    let hi = chunk.iter().enumerate().max_by(|a, b| a.1.1.total_cmp(&b.1.1));
                    if let (Some((i, &p)), Some((j, &q))) = (lo, hi) {
                        // In the order they came, so the line does not double back.
                        if i <= j {
                            thin.extend([p, q]);
                        } else {
                            thin.extend([q, p]);
                        }
                    }
                } else {
                    thin.push(chunk[0]);
                }
            }
            if thin.last() != Some(&last) {
                thin.push(last);
            }
            thin.dedup();
            thin
        })
        .collect()
}

/// The x extent of rows `i..=j`: halfway to the neighbouring rows.
fn extent(x: &[Option<f64>], i: usize, j: usize) -> Option<(f64, f64)> {
    let (xi, xj) = (x[i]?, x[j]?);
    let before = i.checked_sub(1).and_then(|k| x[k]);
    let after = x.get(j + 1).copied().flatten();
    let half = |a: f64, b: f64| (b - a).abs() / 2.0;
    let step_i = before.map(|b| half(b, xi)).or(after.map(|a| half(xj, a)));
    let step_j = after.map(|a| half(xj, a)).or(step_i);
    let (si, sj) = (step_i.unwrap_or(0.5), step_j.unwrap_or(0.5));
    Some((xi.min(xj) - si, xi.max(xj) + sj))
}

/// Stretches of consecutive rows with the same `key` (not `None`): their x extents.
fn stretches<K: PartialEq + Clone>(x: &[Option<f64>], keys: &[Option<K>]) -> Vec<(f64, f64, K)> {
    let mut out: Vec<(f64, f64, K)> = Vec::new();
    let mut k = 0;
    while k < keys.len() {
        let Some(key) = &keys[k] else {
            k += 1;
            continue;
        };
        let mut j = k;
        while j + 1 < keys.len() && keys[j + 1].as_ref() == Some(key) {
            j += 1;
        }
        // Rows without an x (an empty time) cannot be placed; the rest of the stretch can.
        let placed: Vec<usize> = (k..=j).filter(|&r| x[r].is_some()).collect();
        if let (Some(&a), Some(&b)) = (placed.first(), placed.last())
            && let Some((x0, x1)) = extent(x, a, b)
        {
            out.push((x0, x1, key.clone()));
        }
        k = j + 1;
    }
    out
}

/// The x range of some rows, for merging what is too close to tell apart.
fn x_span(xcols: &[Vec<Option<f64>>]) -> f64 {
    let (lo, hi) = xcols
        .iter()
        .flatten()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if hi > lo { hi - lo } else { 0.0 }
}

/// Spans of one label that touch or nearly do, as one.
fn merge_spans(mut spans: Vec<Span>, tol: f64) -> Vec<Span> {
    let mut out: Vec<Span> = Vec::new();
    spans.sort_by(|a, b| a.label.cmp(&b.label).then(a.x0.total_cmp(&b.x0)));
    for s in spans {
        match out.last_mut() {
            Some(p) if p.label == s.label && s.x0 - p.x1 <= tol => p.x1 = p.x1.max(s.x1),
            _ => out.push(s),
        }
    }
    out
}

fn trouble_color(status: &str) -> Rgb {
    match status {
        "no_fix" => NO_FIX,
        "flagged" => FLAGGED,
        _ => OTHER_TROUBLE,
    }
}

/// One legend label per status: `no_fix: unreachable (37 rows)`, the flags most frequent
/// first (three at most), so a noisy table does not make a legend of every combination;
/// with `table`, `no_fix in run.csv: …`.
fn trouble_labels(rows: &[Option<Trouble>], table: Option<&str>) -> BTreeMap<String, String> {
    let mut per_status: BTreeMap<String, (usize, BTreeMap<String, usize>)> = BTreeMap::new();
    for t in rows.iter().flatten() {
        let e = per_status.entry(t.status.clone()).or_default();
        e.0 += 1;
        for f in &t.flags {
            *e.1.entry(f.clone()).or_default() += 1;
        }
    }
    per_status
        .into_iter()
        .map(|(status, (n, flags))| {
            let mut flags: Vec<(String, usize)> = flags.into_iter().collect();
            flags.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            let mut names: Vec<String> = flags.iter().take(3).map(|f| f.0.clone()).collect();
            if flags.len() > 3 {
                names.push("…".to_string());
            }
            let rows = if n == 1 { "row" } else { "rows" };
            let what = match table {
                Some(t) => format!("{status} in {t}"),
                None => status.clone(),
            };
            let label = if names.is_empty() {
                format!("{what} ({n} {rows})")
            } else {
                format!("{what}: {} ({n} {rows})", names.join(", "))
            };
            (status, label)
        })
        .collect()
}

/// The configuration changes of a table: where the shoulder, elbow or wrist label of a
/// row differs from the last row that had all three; (x, what changed).
fn config_changes(x: &[Option<f64>], config: &[Option<[String; 3]>]) -> Vec<(f64, String)> {
    let mut changes = Vec::new();
    let mut last: Option<(f64, &[String; 3])> = None;
    for (r, c) in config.iter().enumerate() {
        let (Some(c), Some(xr)) = (c, x[r]) else { continue };
        if let Some((xp, prev)) = last
            && prev != c
        {
            let changed: Vec<String> = ["shoulder", "elbow", "wrist"]
                .iter()
                .zip(prev.iter().zip(c))
                .filter(|(_, (a, b))| a != b)
                .map(|(name, (a, b))| format!("{name} {a}→{b}"))
                .collect();
            changes.push(((xp + xr) / 2.0, changed.join(", ")));
        }
        last = Some((xr, c));
    }
    changes
}

/// The marks of every table's changes. Marks closer than `tol` are one (a label
/// flickering at a boundary); the same change in two tables close together is labelled
/// once, "(both)" (measured and truth, a sample apart, would print over each other).
fn config_marks(mut changes: Vec<(f64, String, usize)>, names: Option<&[String]>, tol: f64, near: f64) -> Vec<Mark> {
    changes.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
    changes.dedup_by(|b, a| b.0 - a.0 <= tol);
    let mut marks: Vec<Mark> = Vec::new();
    // The last labelled mark: its index, change, x and tables.
    let mut open: Option<(usize, String, f64, Vec<usize>)> = None;
    let label = |change: &str, tables: &[usize]| match names {
        // Short, as it runs along a mark in a panel a few hundred pixels high.
        Some(_) if tables.len() > 1 => format!("{change} (both)"),
        Some(n) => format!("{change} ({})", n[tables[0]]),
        None => change.to_string(),
    };
    for (x, change, k) in changes {
        if let Some((i, c, x0, tables)) = &mut open
            && *c == change
            && x - *x0 <= near
            && !tables.contains(&k)
        {
            tables.push(k);
            marks[*i].label = label(c, tables);
            marks.push(Mark {
                x,
                label: String::new(),
                color: CONFIG_MARK,
            });
            continue;
        }
        open = Some((marks.len(), change.clone(), x, vec![k]));
        marks.push(Mark {
            x,
            label: label(&change, &[k]),
            color: CONFIG_MARK,
        });
    }
    if marks.iter().filter(|m| !m.label.is_empty()).count() > MAX_MARK_LABELS {
        for m in &mut marks {
            m.label.clear();
        }
    }
    marks
}

fn trajectory_figure(trajs: &[&Trajectory], names: &[String]) -> Figure {
    let use_time = trajs.iter().all(|t| t.has_time);
    let x_label = if use_time { "time (s)" } else { "sample" }.to_string();
    // Lengths and angles in the first table's units; the second is converted.
    let (lu, lscale, lmin) = match trajs.iter().find_map(|t| t.length).unwrap_or(Length::M) {
        Length::M => ("m", 1.0, 0.01),
        Length::Mm => ("mm", 1000.0, 10.0),
    };
    let (au, ascale, amin) = match trajs.iter().find_map(|t| t.angle).unwrap_or(Angle::Deg) {
        Angle::Deg => ("°", 1.0, 1.0),
        Angle::Rad => ("rad", std::f64::consts::PI / 180.0, 0.02),
    };
    let xcols: Vec<Vec<Option<f64>>> = trajs.iter().map(|t| xs(&t.time_s, use_time)).collect();
    let tol = x_span(&xcols) * MERGE_FRACTION;
    let envelope = Thin::Envelope { min_gap: tol };
    let scaled = |v: &[Option<f64>], s: f64| v.iter().map(|x| x.map(|x| x * s)).collect::<Vec<_>>();
    let suffix = |k: usize| {
        if trajs.len() > 1 {
            format!(" ({})", names[k])
        } else {
            String::new()
        }
    };
    let mut legend = Vec::new();

    // Shaded trouble and configuration marks: the same in every panel against time.
    let mut spans = Vec::new();
    let mut changes = Vec::new();
    let mut trouble_legend = Vec::new();
    for (k, t) in trajs.iter().enumerate() {
        let labels = trouble_labels(&t.trouble, (trajs.len() > 1).then_some(names[k].as_str()));
        for (x0, x1, tr) in stretches(&xcols[k], &t.trouble) {
            spans.push(Span {
                x0,
                x1,
                label: labels[&tr.status].clone(),
                tag: tr.status.clone(),
                color: trouble_color(&tr.status),
            });
        }
        for (status, label) in &labels {
            trouble_legend.push(LegendEntry {
                label: label.clone(),
                color: trouble_color(status),
                swatch: Swatch::Area,
            });
        }
        changes.extend(config_changes(&xcols[k], &t.config).into_iter().map(|(x, c)| (x, c, k)));
    }
    let spans = merge_spans(spans, tol);
    let marks = config_marks(changes, (trajs.len() > 1).then_some(names), tol, tol * 60.0);

    let mut rows = Vec::new();
    let has = |idx: usize| trajs.iter().any(|t| t.present[idx]);
    if (0..6).any(has) {
        for (k, t) in trajs.iter().enumerate() {
            if t.present[..3].iter().any(|p| *p) {
                legend.push(line_entry(format!("wrist centre Q{}", suffix(k)), WRIST, k));
            }
            if t.present[3..6].iter().any(|p| *p) {
                legend.push(line_entry(format!("tool point P1{}", suffix(k)), TOOL, k));
            }
        }
        let mut panels = Vec::new();
        for (axis, name) in ["x", "y", "z"].iter().enumerate() {
            let mut lines = Vec::new();
            for (k, t) in trajs.iter().enumerate() {
                for (point, series, colors, idx) in [
                    ("wrist", &t.wrist_m[axis], WRIST, axis),
                    ("tool", &t.tool_m[axis], TOOL, axis + 3),
                ] {
                    if t.present[idx] {
                        lines.push(Line {
                            label: format!("{point} {name}{}", suffix(k)),
                            color: colors[k.min(1)],
                            width: LINE_WIDTH[k.min(1)],
                            segments: segments(&xcols[k], &scaled(series, lscale), envelope),
                        });
                    }
                }
            }
            panels.push(Panel {
                title: format!("{name} of Q and P1 against time"),
                x_label: x_label.clone(),
                y_label: format!("{name} ({lu})"),
                lines,
                spans: spans.clone(),
                marks: marks.clone(),
                equal_aspect: false,
                min_y_span: lmin,
            });
        }
        unlabel_marks_after_the_first(&mut panels);
        rows.push((290, panels));
        let mut paths = Vec::new();
        for (a, b) in [(0, 1), (0, 2)] {
            let (na, nb) = (["x", "y", "z"][a], ["x", "y", "z"][b]);
            let mut lines = Vec::new();
            for (k, t) in trajs.iter().enumerate() {
                if t.present[a] && t.present[b] {
                    lines.push(Line {
                        label: format!("wrist path{}", suffix(k)),
                        color: WRIST[k.min(1)],
                        width: LINE_WIDTH[k.min(1)],
                        segments: segments(
                            &scaled(&t.wrist_m[a], lscale),
                            &scaled(&t.wrist_m[b], lscale),
                            Thin::Stride,
                        ),
                    });
                }
            }
            paths.push(Panel {
                title: format!("Path of the wrist centre Q on the {na}–{nb} plane"),
                x_label: format!("{na} ({lu})"),
                y_label: format!("{nb} ({lu})"),
                lines,
                equal_aspect: true,
                min_y_span: lmin,
                ..Panel::default()
            });
        }
        rows.push((360, paths));
    }
    if (6..12).any(has) {
        for (k, t) in trajs.iter().enumerate() {
            if t.present[6..].iter().any(|p| *p) {
                legend.push(line_entry(format!("joint angles θ1…θ6{}", suffix(k)), JOINT, k));
            }
        }
        let mut panels = Vec::new();
        for j in 0..6 {
            let mut lines = Vec::new();
            for (k, t) in trajs.iter().enumerate() {
                if t.present[6 + j] {
                    lines.push(Line {
                        label: format!("θ{}{}", j + 1, suffix(k)),
                        color: JOINT[k.min(1)],
                        width: LINE_WIDTH[k.min(1)],
                        segments: segments(&xcols[k], &scaled(&t.theta_deg[j], ascale), envelope),
                    });
                }
            }
            panels.push(Panel {
                title: format!("θ{} against time", j + 1),
                x_label: x_label.clone(),
                y_label: format!("θ{} ({au})", j + 1),
                lines,
                spans: spans.clone(),
                marks: marks.clone(),
                equal_aspect: false,
                min_y_span: amin,
            });
        }
        let mut second = panels.split_off(3);
        unlabel_marks_after_the_first(&mut panels);
        unlabel_marks_after_the_first(&mut second);
        rows.push((260, panels));
        rows.push((260, second));
    }
    legend.extend(trouble_legend);
    if !marks.is_empty() {
        legend.push(LegendEntry {
            label: CONFIG_LEGEND.to_string(),
            color: CONFIG_MARK,
            swatch: Swatch::Mark,
        });
    }
    Figure {
        title: format!("Trajectory: {}", names.join(" vs ")),
        width: WIDTH,
        height: 0,
        legend: legend_lines(legend),
        rows,
    }
}

/// Marks are named in a row's first panel only: the same words in every panel are clutter.
fn unlabel_marks_after_the_first(panels: &mut [Panel]) {
    for p in panels.iter_mut().skip(1) {
        for m in &mut p.marks {
            m.label.clear();
        }
    }
}

fn line_entry(label: String, colors: [Rgb; 2], k: usize) -> LegendEntry {
    LegendEntry {
        label,
        color: colors[k.min(1)],
        swatch: Swatch::Line(LINE_WIDTH[k.min(1)]),
    }
}

/// Which arrays of a receiver are blocked at a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Blocked {
    Wrist,
    Tool,
    Both,
}

impl Blocked {
    fn label(self) -> &'static str {
        match self {
            Blocked::Wrist => "wrist array blocked",
            Blocked::Tool => "tool array blocked",
            Blocked::Both => "both arrays blocked",
        }
    }
    fn color(self) -> Rgb {
        match self {
            Blocked::Wrist => BLOCKED_WRIST,
            Blocked::Tool => BLOCKED_TOOL,
            Blocked::Both => BLOCKED_BOTH,
        }
    }
}

fn counts_figure(logs: &[&CountLog], names: &[String]) -> Figure {
    let use_time = logs.iter().all(|l| l.has_time);
    let x_label = if use_time { "time (s)" } else { "sample" }.to_string();
    let xcols: Vec<Vec<Option<f64>>> = logs.iter().map(|l| xs(&l.time_s, use_time)).collect();
    let tol = x_span(&xcols) * MERGE_FRACTION;
    let envelope = Thin::Envelope { min_gap: tol };
    let suffix = |k: usize| {
        if logs.len() > 1 {
            format!(" ({})", names[k])
        } else {
            String::new()
        }
    };
    let mut legend = Vec::new();
    for (k, l) in logs.iter().enumerate() {
        if l.wrist.iter().any(|s| !s.is_empty()) {
            legend.push(line_entry(format!("wrist array{}", suffix(k)), WRIST, k));
        }
        if l.tool.iter().any(|s| !s.is_empty()) {
            legend.push(line_entry(format!("tool array{}", suffix(k)), TOOL, k));
        }
    }
    let mut blocked_seen: Vec<(usize, Blocked)> = Vec::new();
    let mut panels = Vec::new();
    for r in 0..8 {
        let mut lines = Vec::new();
        let mut spans = Vec::new();
        for (k, l) in logs.iter().enumerate() {
            for (array, series, colors) in [("wrist", &l.wrist[r], WRIST), ("tool", &l.tool[r], TOOL)] {
                if series.is_empty() {
                    continue;
                }
                let ys: Vec<Option<f64>> = series.iter().map(|c| c.map(f64::from)).collect();
                lines.push(Line {
                    label: format!("{array}{}{}", r + 1, suffix(k)),
                    color: colors[k.min(1)],
                    width: LINE_WIDTH[k.min(1)].min(2),
                    segments: segments(&xcols[k], &ys, envelope),
                });
            }
            let rows = l.time_s.len();
            let blocked_at = |s: &Vec<Option<u32>>, i: usize| !s.is_empty() && s[i].is_none();
            let keys: Vec<Option<Blocked>> = (0..rows)
                .map(|i| match (blocked_at(&l.wrist[r], i), blocked_at(&l.tool[r], i)) {
                    (true, true) => Some(Blocked::Both),
                    (true, false) => Some(Blocked::Wrist),
                    (false, true) => Some(Blocked::Tool),
                    (false, false) => None,
                })
                .collect();
            for (x0, x1, b) in stretches(&xcols[k], &keys) {
                if !blocked_seen.contains(&(k, b)) {
                    blocked_seen.push((k, b));
                }
                spans.push(Span {
                    x0,
                    x1,
                    label: format!("{}{}", b.label(), suffix(k)),
                    tag: "blocked".to_string(),
                    color: b.color(),
                });
            }
        }
        panels.push(Panel {
            title: format!("Receiver {}", r + 1),
            x_label: x_label.clone(),
            y_label: "count".to_string(),
            lines,
            spans: merge_spans(spans, tol),
            min_y_span: 10.0,
            ..Panel::default()
        });
    }
    blocked_seen.sort();
    for (k, b) in blocked_seen {
        legend.push(LegendEntry {
            label: format!("{}{}", b.label(), suffix(k)),
            color: b.color(),
            swatch: Swatch::Area,
        });
    }
    let mut rows = Vec::new();
    while !panels.is_empty() {
        let rest = panels.split_off(2.min(panels.len()));
        rows.push((230, std::mem::replace(&mut panels, rest)));
    }
    Figure {
        title: format!("Receiver counts: {}", names.join(" vs ")),
        width: WIDTH,
        height: 0,
        legend: legend_lines(legend),
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::CsvInput;
    use crate::rig::Rig;

    fn table(name: &str, text: &str) -> PlotTable {
        let csv = CsvInput::new(text.as_bytes(), name.to_string(), b',');
        PlotTable {
            name: name.to_string(),
            source: name.to_string(),
            data: super::super::read::read_any(csv, &Rig::default()).unwrap(),
        }
    }

    fn legend(fig: &Figure) -> Vec<String> {
        fig.legend.iter().flatten().map(|e| e.label.clone()).collect()
    }

    #[test]
    fn stretches_and_configuration_changes_are_found() {
        let t = table(
            "t.csv",
            "time_s,theta1_deg,shoulder,elbow,wrist,status,flags\n\
             0,1,right,above,noflip,ok,\n1,2,right,above,noflip,flagged,elbow_singular\n\
             2,3,right,above,noflip,flagged,elbow_singular;theta6_assumed\n3,4,right,below,flip,ok,\n",
        );
        let fig = figure(&[t]).unwrap();
        let p = &fig.rows[0].1[0];
        assert_eq!(p.spans.len(), 1);
        assert_eq!((p.spans[0].x0, p.spans[0].x1), (0.5, 2.5));
        assert_eq!(p.spans[0].label, "flagged: elbow_singular (2 rows)");
        assert_eq!(p.marks.len(), 1);
        assert_eq!(p.marks[0].x, 2.5);
        assert_eq!(p.marks[0].label, "elbow above→below, wrist noflip→flip");
        assert_eq!(
            legend(&fig),
            ["joint angles θ1…θ6", "flagged: elbow_singular (2 rows)", CONFIG_LEGEND]
        );
        // Only θ columns: no Cartesian panels.
        assert_eq!(fig.rows.len(), 2);
        assert_eq!(fig.rows[0].1.len(), 3);
    }

    #[test]
    fn two_tables_overlay_with_their_names_and_the_first_tables_units() {
        let a = table(
            "run.csv",
            "time_s,wrist_x_mm,wrist_y_mm,wrist_z_mm,status\n0,1000,0,0,ok\n1,1100,0,0,no_fix\n",
        );
        let b = table(
            "truth.csv",
            "time_s,wrist_x_m,wrist_y_m,wrist_z_m\n0,1,0,0\n1,1.2,0,0\n",
        );
        let fig = figure(&[a, b]).unwrap();
        assert_eq!(fig.title, "Trajectory: run.csv vs truth.csv");
        assert_eq!(
            legend(&fig),
            [
                "wrist centre Q (run.csv)",
                "wrist centre Q (truth.csv)",
                "no_fix in run.csv (1 row)"
            ]
        );
        let x = &fig.rows[0].1[0];
        assert_eq!(x.y_label, "x (mm)");
        assert_eq!(x.lines[1].segments, vec![vec![(0.0, 1000.0), (1.0, 1200.0)]]);
        assert_eq!(fig.rows[1].1.len(), 2);
        assert!(fig.rows[1].1[0].equal_aspect);
    }

    #[test]
    fn the_same_change_in_two_tables_is_labelled_once() {
        // Table a flips between 1 s and 2 s, table b between 2 s and 3 s; `end` sets the
        // length of the time axis.
        let text = |w: &str, end: u32| {
            format!(
                "time_s,theta1_deg,shoulder,elbow,wrist\n0,1,right,above,noflip\n1,1,right,above,noflip\n\
                 2,1,right,above,{w}\n3,1,right,above,flip\n{end},1,right,above,flip\n"
            )
        };
        let marks = |end: u32| -> Vec<(f64, String)> {
            let fig = figure(&[table("a.csv", &text("flip", end)), table("b.csv", &text("noflip", end))]).unwrap();
            // Only the first panel of a row names them.
            assert!(fig.rows[0].1[1].marks.iter().all(|m| m.label.is_empty()));
            fig.rows[0].1[0].marks.iter().map(|m| (m.x, m.label.clone())).collect()
        };
        // A second apart on a 4 s axis: two changes, each named with its table.
        assert_eq!(
            marks(4),
            [
                (1.5, "wrist noflip→flip (a.csv)".into()),
                (2.5, "wrist noflip→flip (b.csv)".into())
            ]
        );
        // A second apart on a 100 s axis: one label for both lines.
        assert_eq!(
            marks(100),
            [(1.5, "wrist noflip→flip (both)".into()), (2.5, String::new())]
        );
    }

    #[test]
    fn count_logs_mark_blocked_receivers() {
        let t = table(
            "log.csv",
            "time_s,wrist1,tool1,wrist3\n0,100,100,100\n1,0,0,100\n2,70000,100,\n3,100,100,100\n",
        );
        let fig = figure(&[t]).unwrap();
        let r1 = &fig.rows[0].1[0];
        assert_eq!(r1.lines.len(), 2);
        let spans: Vec<(f64, f64, &str)> = r1.spans.iter().map(|s| (s.x0, s.x1, s.label.as_str())).collect();
        assert_eq!(
            spans,
            [(0.5, 1.5, "both arrays blocked"), (1.5, 2.5, "wrist array blocked")]
        );
        assert_eq!(r1.lines[0].segments, vec![vec![(0.0, 100.0)], vec![(3.0, 100.0)]]);
        let r3 = &fig.rows[1].1[0];
        assert_eq!(r3.lines.len(), 1);
        assert_eq!(r3.spans[0].label, "wrist array blocked");
        assert!(fig.rows[0].1[1].lines.is_empty());
        assert_eq!(
            legend(&fig),
            [
                "wrist array",
                "tool array",
                "wrist array blocked",
                "both arrays blocked"
            ]
        );
    }

    #[test]
    fn tables_of_two_kinds_do_not_overlay() {
        let a = table("a.csv", "time_s,wrist1\n0,1\n");
        let b = table("b.csv", "time_s,theta1_deg\n0,1\n");
        assert!(matches!(figure(&[a, b]), Err(PlotError::Mixed { .. })));
        assert!(matches!(figure(&[]), Err(PlotError::NoTables)));
    }

    #[test]
    fn long_lines_are_thinned_keeping_their_extremes() {
        let n = 100_000;
        let x: Vec<Option<f64>> = (0..n).map(|k| Some(k as f64)).collect();
        let y: Vec<Option<f64>> = (0..n)
            .map(|k| Some(if k == 54_321 { 99.0 } else { (k % 7) as f64 }))
            .collect();
        let s = segments(&x, &y, Thin::Envelope { min_gap: 0.0 });
        let pts: Vec<(f64, f64)> = s.concat();
        assert!(pts.len() <= MAX_POINTS + 1, "{}", pts.len());
        assert!(pts.contains(&(54_321.0, 99.0)));
        assert_eq!(pts.last(), Some(&((n - 1) as f64, ((n - 1) % 7) as f64)));
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0));
        // Every other sample missing: gaps under min_gap close, wider ones stay.
        let holey: Vec<Option<f64>> = (0..n).map(|k| (k % 2 == 0).then_some(1.0)).collect();
        assert_eq!(segments(&x, &holey, Thin::Envelope { min_gap: 2.0 }).len(), 1);
        assert_eq!(
            segments(&x[..10], &holey[..10], Thin::Envelope { min_gap: 1.5 }).len(),
            5
        );
        // A path keeps every n-th point, in order.
        let path = segments(&y, &x, Thin::Stride).concat();
        assert!(path.len() <= MAX_POINTS + 1 && path.windows(2).all(|w| w[0].1 < w[1].1));
    }
}
