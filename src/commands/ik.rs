//! `ulmd ik --wrist X,Y,Z --tool X,Y,Z` or `--input points.csv`: all eight candidates
//! (IJU → RU → FJU), as a table with `run`'s column names, units and formats.

use anyhow::{Result, bail};
use nalgebra::Vector3;

use crate::cli::IkArgs;
use crate::input::Quantity;
use crate::rig::Rig;
use crate::select::candidates;
use crate::stages::{self, arm};
use crate::table::{Cell, Writer};
use crate::trajectory::{Flags, Units};

fn columns(units: Units, with_time: bool) -> Vec<String> {
    let a = units.angle_suffix();
    let mut c: Vec<String> = Vec::new();
    if with_time {
        c.push("time_s".into());
    }
    c.extend(["shoulder", "elbow", "wrist"].map(String::from));
    c.extend((1..=6).map(|k| format!("theta{k}_{a}")));
    c.extend(["feasible", "flags"].map(String::from));
    c
}

/// The eight rows of one pair of points, or the reason there are none.
fn rows(
    rig: &Rig,
    w: &Writer,
    units: Units,
    out: &mut Vec<u8>,
    time: Option<Option<f64>>,
    q: Vector3<f64>,
    p1: Vector3<f64>,
) -> Result<(), arm::Unreachable> {
    let arms = arm::solve_arm(&rig.robot, &rig.thresholds, &q)?;
    // IJU → RU → FJU on the given points, as `run` does after the AU.
    let (_, wrists) = stages::orient_and_solve_wrists(rig, &arms, &q, &p1);
    // The two points must be a tool length apart; otherwise no pose has them both and the
    // candidates only point the tool towards P1.
    let consistent = ((p1 - q).norm() - rig.tool_length_m).abs() <= rig.thresholds.range_tolerance_m;
    let (asc, ad) = units.angle_scale();
    for c in candidates(&rig.robot, rig.thresholds.wrist_sin, None, &arms, &wrists) {
        let mut f = Flags::default();
        f.set(Flags::SHOULDER_SINGULAR, arms.shoulder_singular);
        f.set(Flags::ELBOW_SINGULAR, arms.elbow_singular);
        f.set(Flags::WRIST_SINGULAR, c.wrist_singular);
        f.set(Flags::JOINT_LIMIT, !c.feasible);
        f.set(Flags::TOOL_NO_FIX, c.wrist.is_none());
        f.set(Flags::THETA6_ASSUMED, c.wrist.is_some());
        f.set(Flags::INCONSISTENT_RANGES, !consistent);
        let flags = f.to_string();
        let mut cells: Vec<Cell> = Vec::with_capacity(w.names().len());
        if let Some(t) = time {
            cells.push(Cell::opt(t, 6));
        }
        cells.push(Cell::Text(c.shoulder.as_str()));
        cells.push(Cell::Text(c.elbow.as_str()));
        cells.push(c.wrist.map_or(Cell::Empty, |w| Cell::Text(w.as_str())));
        cells.extend(c.joints().map(|t| Cell::opt(t.map(|t| t * asc), ad)));
        cells.push(Cell::Bool(c.feasible && consistent));
        cells.push(Cell::Text(&flags));
        w.row(out, &cells);
    }
    Ok(())
}

pub fn run(args: &IkArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    let units = args.output.units.units();
    let format = args.output.format.into();
    let mut out = super::Chunked(Vec::new());
    match (&args.input, args.wrist, args.tool) {
        (None, Some(q), Some(p1)) => {
            let (q, p1) = (Vector3::from(q), Vector3::from(p1));
            let offset_m = (p1 - q).norm();
            if (offset_m - rig.tool_length_m).abs() > rig.thresholds.range_tolerance_m {
                super::say(&format!(
                    "ulmd: warning: the tool point is {offset_m:.4} m from the wrist, the rig's tool is {:.4} m: \
                     no pose has both points (flagged inconsistent_ranges)\n",
                    rig.tool_length_m
                ));
            }
            let w = Writer::new(format, columns(units, false));
            w.header(&mut out.0);
            if let Err(u) = rows(&rig, &w, units, &mut out.0, None, q, p1) {
                bail!("unreachable: {u}");
            }
        }
        (Some(path), _, _) => {
            let bases = ["wrist_x", "wrist_y", "wrist_z", "tool_x", "tool_y", "tool_z"];
            let mut table = super::Numbers::open(path, &bases, Quantity::Length)?;
            let with_time = table.has_time();
            let w = Writer::new(format, columns(units, with_time));
            w.header(&mut out.0);
            // A row without both points, or with a wrist point out of reach, has no
            // candidates: no rows.
            while let Some((t, v)) = table.next_row()? {
                if let Some(v) = v {
                    let (q, p1) = (Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]));
                    let _ = rows(&rig, &w, units, &mut out.0, with_time.then_some(t), q, p1);
                }
                out.maybe_flush()?;
            }
        }
        _ => crate::commands::usage!("give --wrist and --tool, or --input"),
    }
    out.done()
}
