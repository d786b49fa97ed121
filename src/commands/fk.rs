//! `ulmd fk θ1,…,θ6` or `--input poses.csv`: forward kinematics (eqns 19–33), as a table
//! with `run`'s column names, units and formats.

use anyhow::Result;

use crate::cli::FkArgs;
use crate::input::Quantity;
use crate::kinematics::{configuration_of, euler_zxz, forward};
use crate::rig::Rig;
use crate::select::fit_to_limits;
use crate::table::{Cell, Writer};
use crate::trajectory::{Flags, Units};

/// The columns: the joints, the two points, the Euler angles, the labels, the flags.
fn columns(units: Units, with_time: bool) -> Vec<String> {
    let (l, a) = (units.length_suffix(), units.angle_suffix());
    let mut c: Vec<String> = Vec::new();
    if with_time {
        c.push("time_s".into());
    }
    c.extend((1..=6).map(|k| format!("theta{k}_{a}")));
    for p in ["wrist", "tool"] {
        c.extend(["x", "y", "z"].map(|x| format!("{p}_{x}_{l}")));
    }
    c.extend(["phi", "gamma", "psi"].map(|e| format!("{e}_{a}")));
    c.extend(["shoulder", "elbow", "wrist", "flags"].map(String::from));
    c
}

/// One pose's row; `theta` in radians, `None` for a row without one.
fn row(rig: &Rig, w: &Writer, units: Units, out: &mut Vec<u8>, time: Option<Option<f64>>, theta: Option<[f64; 6]>) {
    let (ls, ld) = units.length_scale();
    let (asc, ad) = units.angle_scale();
    let mut cells: Vec<Cell> = Vec::with_capacity(w.names().len());
    if let Some(t) = time {
        cells.push(Cell::opt(t, 6));
    }
    let Some(theta) = theta else {
        cells.resize(w.names().len(), Cell::Empty);
        w.row(out, &cells);
        return;
    };
    let pose = forward(&rig.robot, rig.tool_length_m, &theta);
    let e = euler_zxz(&pose.rotation);
    let c = configuration_of(&rig.robot, &theta);
    let mut flags = Flags::default();
    let outside = theta
        .iter()
        .zip(rig.robot.limits_rad)
        .any(|(t, l)| !fit_to_limits(*t, l, None).1);
    flags.set(Flags::JOINT_LIMIT, outside);
    let flag_text = flags.to_string();
    cells.extend(theta.map(|t| Cell::Fixed(t * asc, ad)));
    for p in [pose.wrist_m, pose.tool_m] {
        cells.extend((0..3).map(|k| Cell::Fixed(p[k] * ls, ld)));
    }
    cells.extend(e.map(|x| Cell::Fixed(x * asc, ad)));
    cells.extend([
        Cell::Text(c.shoulder.as_str()),
        Cell::Text(c.elbow.as_str()),
        Cell::Text(c.wrist.as_str()),
        Cell::Text(&flag_text),
    ]);
    w.row(out, &cells);
}

pub fn run(args: &FkArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    let units = args.output.units.units();
    let format = args.output.format.into();
    let mut out = super::Chunked(Vec::new());
    match &args.input {
        None => {
            let w = Writer::new(format, columns(units, false));
            w.header(&mut out.0);
            row(
                &rig,
                &w,
                units,
                &mut out.0,
                None,
                args.joints.map(|j| j.map(f64::to_radians)),
            );
        }
        Some(path) => {
            let bases = ["theta1", "theta2", "theta3", "theta4", "theta5", "theta6"];
            let mut table = super::Numbers::open(path, &bases, Quantity::Angle)?;
            let with_time = table.has_time();
            let w = Writer::new(format, columns(units, with_time));
            w.header(&mut out.0);
            while let Some((t, v)) = table.next_row()? {
                let theta = v.map(|v| [v[0], v[1], v[2], v[3], v[4], v[5]]);
                row(&rig, &w, units, &mut out.0, with_time.then_some(t), theta);
                out.maybe_flush()?;
            }
        }
    }
    out.done()
}
