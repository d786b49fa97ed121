//! `ulmd ik --wrist X,Y,Z --tool X,Y,Z`: all eight candidates (IJU → RU → FJU).

use std::io::Write;

use anyhow::{Result, bail};
use nalgebra::Vector3;

use crate::cli::IkArgs;
use crate::select::candidates;
use crate::stages::{self, arm};
use crate::trajectory::{Flags, push_fixed};

pub fn run(args: &IkArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    let q = Vector3::from(args.wrist);
    let p1 = Vector3::from(args.tool);
    let arms = match arm::solve_arm(&rig.robot, &rig.thresholds, &q) {
        Ok(a) => a,
        Err(u) => bail!("unreachable: {u}"),
    };
    // IJU → RU → FJU on the given points, as `run` does after the AU.
    let (orientations, wrists) = stages::orient_and_solve_wrists(&rig, &arms, &q, &p1);
    // The two points must be a tool length apart; otherwise no pose has them both and the
    // candidates only point the tool towards P1.
    let offset_m = (p1 - q).norm();
    let consistent = (offset_m - rig.tool_length_m).abs() <= rig.thresholds.range_tolerance_m;
    if !consistent {
        super::say(&format!(
            "ulmd: warning: the tool point is {offset_m:.4} m from the wrist, the rig's tool is {:.4} m: \
             no pose has both points (flagged inconsistent_ranges)\n",
            rig.tool_length_m
        ));
    }
    let mut out = Vec::new();
    out.extend_from_slice(
        b"shoulder,elbow,wrist,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,feasible,flags\n",
    );
    for c in candidates(
        &rig.robot,
        &rig.thresholds,
        None,
        &arms,
        &orientations,
        &wrists,
        &[None; 6],
    ) {
        let _ = write!(out, "{},{},{}", c.shoulder, c.elbow, c.wrist.map_or("", |w| w.as_str()));
        for t in c.theta_rad {
            out.push(b',');
            if let Some(t) = t {
                push_fixed(&mut out, t.to_degrees(), 4);
            }
        }
        let mut f = Flags::default();
        f.set(Flags::SHOULDER_SINGULAR, arms.shoulder_singular);
        f.set(Flags::ELBOW_SINGULAR, arms.elbow_singular);
        f.set(Flags::WRIST_SINGULAR, c.wrist_singular);
        f.set(Flags::JOINT_LIMIT, !c.feasible);
        f.set(Flags::TOOL_NO_FIX, c.wrist.is_none());
        f.set(Flags::THETA6_ASSUMED, c.wrist.is_some());
        f.set(Flags::INCONSISTENT_RANGES, !consistent);
        let _ = writeln!(out, ",{},{f}", c.feasible && consistent);
    }
    super::print(&out)?;
    Ok(())
}
