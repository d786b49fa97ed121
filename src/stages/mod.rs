//! The paper's five processing units (§9.2), one module each, passing plain data:
//!
//! | stage | module | in → out |
//! |---|---|---|
//! | MU  | [`measure`]  | [`Ranges`] of both arrays → [`CornerMeasurement`](measure::CornerMeasurement) ×8 |
//! | AU  | [`average`]  | corner sums (and ranges) → [`Averaged`](average::Averaged): Q and P1 in the base frame |
//! | IJU | [`arm`]      | Q → [`ArmSolutions`](arm::ArmSolutions): θ1–θ3, four configurations |
//! | RU  | [`rotation`] | Q, P1, θ1–θ3 → [`Orientation`](rotation::Orientation): R_T6 |
//! | FJU | [`wrist`]    | θ1–θ3, R_T6 → [`WristSolution`](wrist::WristSolution) ×2: θ4–θ6 |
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
#[derive(Debug, Clone, PartialEq)]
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

/// MU → AU for one sample: counts → ranges (eqns 1–2) → the MUs' triples → Q and P1.
pub fn locate(rig: &Rig, sample: &Sample) -> Located {
    let sound_speed_mps = rig.sensor.speed_mps(sample.temp_c, sample.rh_pct);
    let wrist_ranges = sensor::ranges_at(&rig.sensor, sound_speed_mps, &sample.wrist);
    let tool_ranges = sensor::ranges_at(&rig.sensor, sound_speed_mps, &sample.tool);
    let corners = measure::measure(
        &rig.geometry,
        &wrist_ranges,
        &tool_ranges,
        rig.thresholds.range_tolerance_m,
    );
    let eqn7 = average::average(&rig.geometry, &rig.base_origin_m, &corners);
    let averaged = average::refine(
        &rig.geometry,
        &rig.base_origin_m,
        eqn7,
        &wrist_ranges,
        &tool_ranges,
        &average::Refinement {
            solver: rig.sensor.solver,
            range_sigma_m: rig.sensor.range_sigma_m(sound_speed_mps),
            fit_speed: rig.sensor.fit_sound_speed,
            speed_mps: sound_speed_mps,
        },
    );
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
    let Located {
        sound_speed_mps,
        wrist_ranges,
        tool_ranges,
        corners,
        averaged,
    } = locate(rig, sample);
    let arm = averaged
        .wrist
        .fix
        .map(|q| arm::solve_arm_trig(&rig.robot, &rig.thresholds, &q.base_m));
    let (orientations, wrists) = match (&arm, averaged.wrist.fix, averaged.tool.fix) {
        (Some(Ok((_, trig))), Some(q), Some(p1)) => orient_and_solve(rig, trig, &q.base_m, &p1.base_m),
        _ => ([None; 4], [None; 4]),
    };
    let arm = arm.map(|r| r.map(|(arms, _)| arms));
    Solved {
        sound_speed_mps,
        wrist_ranges,
        tool_ranges,
        corners,
        averaged,
        arm,
        orientations,
        wrists,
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
    orient_and_solve(rig, &arms.candidates.map(|a| arm::ArmTrig::of(&a)), q_m, p1_m)
}

/// RU → FJU for the four configurations given by their sines and cosines: the RU's are the
/// FJU's (eqns 60–73 take the same θ1 and θ2 + θ3).
fn orient_and_solve(
    rig: &Rig,
    trig: &[arm::ArmTrig; 4],
    q_m: &nalgebra::Vector3<f64>,
    p1_m: &nalgebra::Vector3<f64>,
) -> (
    [Option<rotation::Orientation>; 4],
    [Option<[wrist::WristSolution; 2]>; 4],
) {
    let orientations = trig.map(|t| rotation::orient_with(&t, rig.tool_length_m, q_m, p1_m));
    let mut wrists = [None; 4];
    for k in 0..4 {
        wrists[k] = orientations[k].map(|o| wrist::solve_wrist_with(&trig[k], &o.rotation));
    }
    (orientations, wrists)
}

#[cfg(test)]
mod tests;
