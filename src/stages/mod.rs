//! The paper's five processing units (§9.2), one module each, passing plain data:
//!
//! | stage | function | module | in → out |
//! |---|---|---|---|
//! | MU  | [`mu`]  | [`measure`]  | [`Sample`] → [`Measurement`]: ranges, [`CornerMeasurement`](measure::CornerMeasurement) ×8 |
//! | AU  | [`au`]  | [`average`]  | [`Measurement`] → [`Averaged`](average::Averaged): Q and P1 in the base frame |
//! | IJU | [`iju`] | [`arm`]      | Q → [`Arms`]: θ1–θ3, four configurations, and their sines and cosines |
//! | RU  | [`ru`]  | [`rotation`] | Q, P1, [`Arms`] → [`Orientation`](rotation::Orientation) ×4: R_T6 |
//! | FJU | [`fju`] | [`wrist`]    | [`Arms`], R_T6 → [`WristSolution`](wrist::WristSolution) ×2 ×4: θ4–θ6 |
//!
//! [`solve`] runs them for one sample; it is pure, so samples may run in parallel. The
//! one sequential step, choosing among the candidates, is [`crate::select`].

pub mod arm;
pub mod average;
pub mod measure;
pub mod rotation;
pub mod wrist;

use crate::rig::{RECEIVERS, Rig};
use crate::sensor::{self, Counts, Ranges};

/// One row of a count log, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Sample time, seconds (the row index when the log has no time column).
    pub time_s: f64,
    /// Air temperature, °C.
    pub temp_c: f64,
    pub wrist: Counts,
    pub tool: Counts,
    /// θ6 from an encoder, radians, when the log has it.
    pub theta6_rad: Option<f64>,
    /// Relative humidity, %, when the log has it (else the rig's).
    pub rh_pct: Option<f64>,
}

/// Everything the five stages compute for one sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Solved {
    /// The speed of sound the ranges were computed with (eqn 2 or Cramer at the sample's
    /// air), m/s.
    pub sound_speed_mps: f64,
    pub wrist_ranges: Ranges,
    pub tool_ranges: Ranges,
    /// MU outputs.
    pub corners: [measure::CornerMeasurement; RECEIVERS],
    /// AU output.
    pub averaged: average::Averaged,
    /// IJU output; `None` without a wrist fix.
    pub arm: Option<Result<arm::ArmSolutions, arm::Unreachable>>,
    /// RU output per arm configuration; `None` without a tool fix (or P1 on Q).
    pub orientations: [Option<rotation::Orientation>; 4],
    /// FJU output per arm configuration.
    pub wrists: [Option<[wrist::WristSolution; 2]>; 4],
}

/// What MU computes for one sample: the ranges (eqns 1–2) and each corner's sums.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// The speed of sound the ranges were computed with (eqn 2 or Cramer at the sample's
    /// air), m/s.
    pub sound_speed_mps: f64,
    pub wrist_ranges: Ranges,
    pub tool_ranges: Ranges,
    pub corners: [measure::CornerMeasurement; RECEIVERS],
}

/// What MU and AU compute for one sample: the measured points.
#[derive(Debug, Clone, PartialEq)]
pub struct Located {
    /// The speed of sound the ranges were computed with (eqn 2 or Cramer at the sample's
    /// air), m/s.
    pub sound_speed_mps: f64,
    pub wrist_ranges: Ranges,
    pub tool_ranges: Ranges,
    pub corners: [measure::CornerMeasurement; RECEIVERS],
    pub averaged: average::Averaged,
}

/// IJU's output for one sample: `None` without a wrist fix; else the four arm
/// configurations with the sines and cosines RU and FJU take, or why Q is out of reach.
pub type Arms = Option<Result<(arm::ArmSolutions, [arm::ArmTrig; 4]), arm::Unreachable>>;

/// MU: counts → ranges (eqns 1–2) → the eight corners' triples (eqns 3–5), local sums.
pub fn mu(rig: &Rig, sample: &Sample) -> Measurement {
    let mut m = Measurement {
        sound_speed_mps: 0.0,
        wrist_ranges: Ranges([None; RECEIVERS]),
        tool_ranges: Ranges([None; RECEIVERS]),
        corners: [measure::CornerMeasurement::default(); RECEIVERS],
    };
    let Measurement {
        sound_speed_mps,
        wrist_ranges,
        tool_ranges,
        corners,
    } = &mut m;
    mu_into(rig, sample, sound_speed_mps, wrist_ranges, tool_ranges, corners);
    m
}

/// [`mu`] into the places its outputs are kept (every one written).
fn mu_into(
    rig: &Rig,
    sample: &Sample,
    sound_speed_mps: &mut f64,
    wrist_ranges: &mut Ranges,
    tool_ranges: &mut Ranges,
    corners: &mut [measure::CornerMeasurement; RECEIVERS],
) {
    *sound_speed_mps = rig.sensor.speed_mps(sample.temp_c, sample.rh_pct);
    let wrist = sensor::heard(&rig.sensor, *sound_speed_mps, &sample.wrist);
    let tool = sensor::heard(&rig.sensor, *sound_speed_mps, &sample.tool);
    wrist.ranges_into(wrist_ranges);
    tool.ranges_into(tool_ranges);
    measure::measure_into(&rig.geometry, &wrist, &tool, rig.thresholds.range_tolerance_m, corners);
}

/// AU: the corners' sums → Q and P1 (eqn 7), refined by the rig's solver, in the base
/// frame (eqn 6).
pub fn au(rig: &Rig, m: &Measurement) -> average::Averaged {
    let mut out = average::Averaged::default();
    au_into(
        rig,
        m.sound_speed_mps,
        &m.wrist_ranges,
        &m.tool_ranges,
        &m.corners,
        &mut out,
    );
    out
}

/// [`au`] of MU's outputs where they are, into `out`.
fn au_into(
    rig: &Rig,
    sound_speed_mps: f64,
    wrist_ranges: &Ranges,
    tool_ranges: &Ranges,
    corners: &[measure::CornerMeasurement; RECEIVERS],
    out: &mut average::Averaged,
) {
    average::average_into(&rig.geometry, &rig.base_origin_m, corners, out);
    average::refine(
        &rig.geometry,
        &rig.base_origin_m,
        out,
        wrist_ranges,
        tool_ranges,
        &average::Refinement {
            solver: rig.sensor.solver,
            range_sigma_m: rig.sensor.range_sigma_m(sound_speed_mps),
            fit_speed: rig.sensor.fit_sound_speed,
            speed_mps: sound_speed_mps,
        },
    );
}

/// IJU: Q → θ1–θ3 for the four arm configurations (eqns 48–58).
pub fn iju(rig: &Rig, averaged: &average::Averaged) -> Arms {
    averaged
        .wrist
        .fix
        .as_ref()
        .map(|q| arm::solve_arm_trig(&rig.robot, &rig.thresholds, &q.base_m))
}

/// RU: Q, P1 and θ1–θ3 → R_T6 per arm configuration; `None` without both fixes and an
/// arm solution.
pub fn ru(rig: &Rig, averaged: &average::Averaged, arms: &Arms) -> [Option<rotation::Orientation>; 4] {
    let mut out = [None; 4];
    ru_into(rig, averaged, arms, &mut out);
    out
}

/// [`ru`] into `out`.
fn ru_into(rig: &Rig, averaged: &average::Averaged, arms: &Arms, out: &mut [Option<rotation::Orientation>; 4]) {
    match (arms, &averaged.wrist.fix, &averaged.tool.fix) {
        (Some(Ok((_, trig))), Some(q), Some(p1)) => orient(rig, trig, &q.base_m, &p1.base_m, out),
        _ => *out = [None; 4],
    }
}

/// FJU: θ1–θ3 and R_T6 → θ4–θ6, both wrist configurations, per arm configuration.
pub fn fju(arms: &Arms, orientations: &[Option<rotation::Orientation>; 4]) -> [Option<[wrist::WristSolution; 2]>; 4] {
    let mut out = [None; 4];
    fju_into(arms, orientations, &mut out);
    out
}

/// [`fju`] into `out`.
fn fju_into(
    arms: &Arms,
    orientations: &[Option<rotation::Orientation>; 4],
    out: &mut [Option<[wrist::WristSolution; 2]>; 4],
) {
    match arms {
        Some(Ok((_, trig))) => wrists(trig, orientations, out),
        _ => *out = [None; 4],
    }
}

/// MU → AU for one sample: counts → ranges (eqns 1–2) → the MUs' triples → Q and P1.
pub fn locate(rig: &Rig, sample: &Sample) -> Located {
    let m = mu(rig, sample);
    let averaged = au(rig, &m);
    let Measurement {
        sound_speed_mps,
        wrist_ranges,
        tool_ranges,
        corners,
    } = m;
    Located {
        sound_speed_mps,
        wrist_ranges,
        tool_ranges,
        corners,
        averaged,
    }
}

/// MU → AU → IJU → RU → FJU for one sample.
pub fn solve(rig: &Rig, sample: &Sample) -> Solved {
    let mut s = Solved::default();
    solve_into(rig, sample, &mut s);
    s
}

/// [`solve`] into `s` (every field written), each stage's output where it is kept: built
/// aside and moved in, and the whole returned by value, the outputs were copied twice,
/// some 4 KB a sample.
pub fn solve_into(rig: &Rig, sample: &Sample, s: &mut Solved) {
    mu_into(
        rig,
        sample,
        &mut s.sound_speed_mps,
        &mut s.wrist_ranges,
        &mut s.tool_ranges,
        &mut s.corners,
    );
    au_into(
        rig,
        s.sound_speed_mps,
        &s.wrist_ranges,
        &s.tool_ranges,
        &s.corners,
        &mut s.averaged,
    );
    let arms = iju(rig, &s.averaged);
    ru_into(rig, &s.averaged, &arms, &mut s.orientations);
    fju_into(&arms, &s.orientations, &mut s.wrists);
    // Each case written where it is kept (a match's value was built aside and copied in).
    match &arms {
        Some(Ok((a, _))) => s.arm = Some(Ok(*a)),
        Some(Err(e)) => s.arm = Some(Err(*e)),
        None => s.arm = None,
    }
}

/// RU → FJU for each of the four arm configurations, from Q and P1 in the base frame.
pub fn orient_and_solve_wrists(
    rig: &Rig,
    arms: &arm::ArmSolutions,
    q_m: &nalgebra::Vector3<f64>,
    p1_m: &nalgebra::Vector3<f64>,
) -> (
    [Option<rotation::Orientation>; 4],
    [Option<[wrist::WristSolution; 2]>; 4],
) {
    let trig = arms.candidates.map(|a| arm::ArmTrig::of(&a));
    let mut orientations = [None; 4];
    orient(rig, &trig, q_m, p1_m, &mut orientations);
    let mut out = [None; 4];
    wrists(&trig, &orientations, &mut out);
    (orientations, out)
}

/// RU for the four configurations given by their sines and cosines, into `out` (each
/// configuration's by reference: mapped by value, each was copied three times).
fn orient(
    rig: &Rig,
    trig: &[arm::ArmTrig; 4],
    q_m: &nalgebra::Vector3<f64>,
    p1_m: &nalgebra::Vector3<f64>,
    out: &mut [Option<rotation::Orientation>; 4],
) {
    rotation::orient_each(trig, rig.tool_length_m, q_m, p1_m, out);
}

/// FJU for the four configurations, into `out`: the RU's sines and cosines are the FJU's
/// (eqns 60–73 take the same θ1 and θ2 + θ3).
fn wrists(
    trig: &[arm::ArmTrig; 4],
    orientations: &[Option<rotation::Orientation>; 4],
    out: &mut [Option<[wrist::WristSolution; 2]>; 4],
) {
    wrist::solve_wrists_with(
        trig,
        orientations.each_ref().map(|o| o.as_ref().map(|o| &o.rotation)),
        out,
    );
}

#[cfg(test)]
mod tests;
