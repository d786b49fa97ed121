//! Selection, the one sequential step (docs/design.md §3): among the up to eight candidates of a
//! sample, each joint moved by ±360° into its limits where possible, the first solved
//! sample takes the start configuration (or the candidate nearest the start joints), every
//! later one the feasible candidate nearest the previous selection. Inside the wrist
//! threshold θ4 holds its previous value.
//!
//! Two refinements keep the arm on a physical path (each with its test): a feasible
//! candidate much farther than the nearest one is another branch, not where the arm went
//! ([`BRANCH_JUMP_RAD`]); and a change of elbow branch is charged
//! ([`ELBOW_BRANCH_CHANGE_RAD`]), because near the stretched arm the two branches are
//! mirror images and count noise alone would choose.

use std::f64::consts::TAU;

use crate::kinematics::{Configuration, Elbow, Joints, Shoulder, Wrist};
use crate::rig::{Rig, Robot, Thresholds};
use crate::stages::arm::{ArmSolutions, Unreachable, wrap_pi};
use crate::stages::rotation::Orientation;
use crate::stages::wrist::{WristSolution, solve_wrist_held};
use crate::stages::{Sample, Solved};

/// Slack on the joint limits, radians: a value computed a rounding error outside a limit
/// is inside.
pub const LIMIT_SLACK_RAD: f64 = 1e-9;

/// A feasible candidate is preferred to a nearer infeasible one only while its squared
/// distance from the previous selection exceeds the nearest one's by at most this squared
/// (radians): 10°, a few samples' motion at lab rates, far less than a change of branch
/// away from the singularities where branches meet.
pub const BRANCH_JUMP_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// What a change of elbow branch (eqn 51 ↔ eqn 55, the sign of k6) costs in selection
/// (radians, added in quadrature to the distance): 6°. Near the stretched arm θ2 and θ3
/// move by |δQ| / |k6|, so within a few millimetres of it count noise alone can make the
/// mirror branch the nearer one; 6° holds the branch there for count noise up to σ = 3
/// counts (the `reach` demo over 50 seeds). Positions cannot tell an elbow that passes
/// through the stretched arm from one that turns back there (the two are mirror images);
/// the tracker assumes it turns back. Only the branch is charged, not the labels: a
/// shoulder crossing (k2 through 0) changes both labels on a continuous joint path, and a
/// wrist crossing (θ5 through 0) the wrist label; plain nearest-neighbour follows those.
pub const ELBOW_BRANCH_CHANGE_RAD: f64 = 6.0 * std::f64::consts::PI / 180.0;

/// The elbow's IK branch: true for eqn 51 (+k4, k6 ≤ 0), which is "above" for a right
/// shoulder and "below" for a left one (docs/equations.md §2).
fn elbow_branch(shoulder: Shoulder, elbow: Elbow) -> bool {
    (shoulder == Shoulder::Right) == (elbow == Elbow::Above)
}

/// Candidates whose distances to the reference differ by less than this (squared
/// radians, relative) are tied.
pub const TIE_RAD2: f64 = 1e-12;

/// How the first solved sample picks its configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// The candidate with these labels (default right, above, noflip).
    Configuration(Configuration),
    /// The candidate nearest this joint vector, radians.
    Joints(Joints),
}

impl Default for Start {
    fn default() -> Self {
        Start::Configuration(Configuration {
            shoulder: Shoulder::Right,
            elbow: Elbow::Above,
            wrist: Wrist::NoFlip,
        })
    }
}

/// The joints chosen for a solved sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chosen {
    pub shoulder: Shoulder,
    pub elbow: Elbow,
    /// `None` when the tool point gave no orientation (θ4, θ5 unknown).
    pub wrist: Option<Wrist>,
    /// θ1…θ6, radians, moved by ±360° into the limits where possible; θ4–θ6 `None` when
    /// not known (θ6 is known from an encoder even without a tool fix).
    pub theta_rad: [Option<f64>; 6],
    /// Some joint is outside its limits whatever multiple of 360° is added.
    pub joint_limit: bool,
    /// |S5| inside the wrist threshold.
    pub wrist_singular: bool,
    /// θ4 held at its previous value.
    pub theta4_held: bool,
    /// θ6 = −θ4 (docs/equations.md §4) because no encoder gave it.
    pub theta6_assumed: bool,
}

/// What selection makes of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// No wrist fix: nothing to solve.
    NoWristFix,
    /// The wrist centre is out of the arm's reach.
    Unreachable(Unreachable),
    Solved(Chosen),
}

/// One of the up to eight joint solutions of a sample, ready for selection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub shoulder: Shoulder,
    pub elbow: Elbow,
    /// `None` without an orientation (no tool fix).
    pub wrist: Option<Wrist>,
    /// θ1…θ6, radians, each moved by ±360° into its limits where possible.
    pub theta_rad: [Option<f64>; 6],
    /// Every known joint inside its limits.
    pub feasible: bool,
    /// |S5| inside the wrist threshold.
    pub wrist_singular: bool,
    /// θ4 held at the reference's value.
    pub held: bool,
}

/// Configuration tracking across the samples of one log.
#[derive(Debug, Clone)]
pub struct Tracker {
    robot: Robot,
    thresholds: Thresholds,
    start: Start,
    /// The last selected value of each joint (unwrapped), radians.
    last: [Option<f64>; 6],
    /// The labels of the last selection.
    last_labels: Option<(Shoulder, Elbow, Option<Wrist>)>,
}

/// Moves `theta` by a multiple of 360° into `[lo, hi]`, nearest `reference` (or the value
/// itself). Returns the value and whether it is inside the limits.
pub fn fit_to_limits(theta: f64, limits: [f64; 2], reference: Option<f64>) -> (f64, bool) {
    let [lo, hi] = limits;
    let target = reference.unwrap_or(theta);
    let mut best: Option<f64> = None;
    for k in -3..=3 {
        let t = theta + f64::from(k) * TAU;
        if t >= lo - LIMIT_SLACK_RAD
            && t <= hi + LIMIT_SLACK_RAD
            && best.is_none_or(|b| (t - target).abs() < (b - target).abs())
        {
            best = Some(t);
        }
    }
    match best {
        Some(t) => (t, true),
        None => match reference {
            Some(r) => (r + wrap_pi(theta - r), false),
            None => (theta, false),
        },
    }
}

/// Sum of squared wrapped differences over the joints both vectors have, from `joints`.
fn distance(a: &[Option<f64>; 6], b: &[Option<f64>; 6], joints: std::ops::Range<usize>) -> f64 {
    joints.filter_map(|j| Some(wrap_pi(a[j]? - b[j]?).powi(2))).sum()
}

impl Tracker {
    pub fn new(rig: &Rig, start: Start) -> Tracker {
        Tracker {
            robot: rig.robot.clone(),
            thresholds: rig.thresholds.clone(),
            start,
            last: [None; 6],
            last_labels: None,
        }
    }

    /// The reference the candidates are compared with: the last selection, with what it
    /// lacks taken from the start joints.
    fn reference(&self) -> [Option<f64>; 6] {
        let mut r = self.last;
        if let Start::Joints(j) = self.start {
            for k in 0..6 {
                r[k] = r[k].or(Some(j[k]));
            }
        }
        r
    }

    /// Chooses the joints of the next sample and remembers them.
    pub fn select(&mut self, sample: &Sample, solved: &Solved) -> Outcome {
        match &solved.arm {
            None => return Outcome::NoWristFix,
            Some(Err(u)) => return Outcome::Unreachable(*u),
            Some(Ok(_)) => {}
        }
        let Some(Ok(arms)) = &solved.arm else {
            return Outcome::NoWristFix;
        };
        let reference = self.reference();
        let cands = candidates(
            &self.robot,
            &self.thresholds,
            sample.theta6_rad,
            arms,
            &solved.orientations,
            &solved.wrists,
            &reference,
        );
        // θ6 counts in the distance only when an encoder gave it.
        let joints = if sample.theta6_rad.is_some() { 0..6 } else { 0..5 };
        let last_labels = self.last_labels;
        // An exact tie (branches that coincide) keeps the previous labels. Near the
        // stretched or folded arm the two elbow branches are mirror images moving at the
        // same speed and count noise decides which is nearer: a change of elbow branch
        // costs ELBOW_BRANCH_CHANGE_RAD² (hysteresis).
        let same_labels = |c: &Candidate| last_labels.is_none_or(|l| l == (c.shoulder, c.elbow, c.wrist));
        let last_branch = last_labels.map(|(s, e, _)| elbow_branch(s, e));
        let dist = |c: &Candidate| {
            let change = last_branch.is_some_and(|b| b != elbow_branch(c.shoulder, c.elbow));
            distance(&c.theta_rad, &reference, joints.clone())
                + if change {
                    ELBOW_BRANCH_CHANGE_RAD * ELBOW_BRANCH_CHANGE_RAD
                } else {
                    0.0
                }
        };
        let nearest = |pool: &mut dyn Iterator<Item = &Candidate>| {
            let mut best: Option<(&Candidate, f64)> = None;
            for c in pool {
                let d = dist(c);
                let better = match best {
                    None => true,
                    Some((b, bd)) => {
                        let tie = (d - bd).abs() <= TIE_RAD2 * (1.0 + bd);
                        if tie { same_labels(c) && !same_labels(b) } else { d < bd }
                    }
                };
                if better {
                    best = Some((c, d));
                }
            }
            best.map(|(c, _)| *c)
        };
        let arm_tracked = self.last[0].is_some();
        let wrist_tracked = self.last[3].is_some();
        // Until a configuration is tracked it comes from the start: its labels, or the
        // nearest candidate to the start joints (through `reference`).
        let pool: Vec<&Candidate> = match self.start {
            Start::Configuration(cfg) => cands
                .iter()
                .filter(|c| {
                    (arm_tracked || (c.shoulder == cfg.shoulder && c.elbow == cfg.elbow))
                        && (wrist_tracked || c.wrist.is_none_or(|w| w == cfg.wrist))
                })
                .collect(),
            Start::Joints(_) => cands.iter().collect(),
        };
        let chosen = if arm_tracked {
            // Later samples: the feasible candidate nearest the previous; none feasible,
            // the nearest anyway (flagged). A feasible candidate much farther than the
            // nearest one is another branch: the arm cannot jump there between two samples,
            // so a measurement just past a limit stays on its branch (flagged) instead.
            let any = nearest(&mut pool.iter().copied());
            let feasible = nearest(&mut pool.iter().copied().filter(|c| c.feasible));
            match (any, feasible) {
                (Some(a), Some(f)) => {
                    if dist(&f) <= dist(&a) + BRANCH_JUMP_RAD.powi(2) {
                        Some(f)
                    } else {
                        Some(a)
                    }
                }
                (a, f) => f.or(a),
            }
        } else {
            // The first solved sample takes the start configuration even when it breaks a
            // limit (flagged).
            nearest(&mut pool.iter().copied())
        };
        let Some(c) = chosen else {
            return Outcome::NoWristFix;
        };
        for j in 0..6 {
            if let Some(t) = c.theta_rad[j] {
                self.last[j] = Some(t);
            }
        }
        self.last_labels = Some((c.shoulder, c.elbow, c.wrist));
        Outcome::Solved(Chosen {
            shoulder: c.shoulder,
            elbow: c.elbow,
            wrist: c.wrist,
            theta_rad: c.theta_rad,
            joint_limit: !c.feasible,
            wrist_singular: c.wrist_singular,
            theta4_held: c.held,
            theta6_assumed: sample.theta6_rad.is_none() && c.wrist.is_some(),
        })
    }
}

/// All candidates of a solved sample: four arm configurations × two wrist configurations
/// (one each without an orientation), θ6 from the encoder when given, every joint moved by
/// ±360° into its limits nearest the `reference`. Inside the wrist threshold, when the
/// reference has a θ4, θ4 is held at it.
pub fn candidates(
    robot: &Robot,
    thresholds: &Thresholds,
    theta6_encoder_rad: Option<f64>,
    arms: &ArmSolutions,
    orientations: &[Option<Orientation>; 4],
    wrist_solutions: &[Option<[WristSolution; 2]>; 4],
    reference: &[Option<f64>; 6],
) -> Vec<Candidate> {
    let limits = robot.limits_rad;
    let mut out = Vec::with_capacity(8);
    for (k, arm) in arms.candidates.iter().enumerate() {
        let [t1, t2, t3] = arm.theta_rad;
        // (wrist solution, singular, held) for each wrist configuration.
        let (wrists, n): ([(Option<WristSolution>, bool, bool); 2], usize) = match (wrist_solutions[k], orientations[k])
        {
            (Some(free), Some(o)) => {
                let singular = free[0].s5.abs() < thresholds.wrist_sin;
                match reference[3] {
                    Some(t4) if singular => (solve_wrist_held(arm, &o.rotation, t4).map(|w| (Some(w), true, true)), 2),
                    _ => (free.map(|w| (Some(w), singular, false)), 2),
                }
            }
            _ => ([(None, false, false); 2], 1),
        };
        for &(w, wrist_singular, held) in &wrists[..n] {
            let mut theta = [Some(t1), Some(t2), Some(t3), None, None, None];
            if let Some(w) = w {
                theta[3] = Some(w.theta_rad[0]);
                theta[4] = Some(w.theta_rad[1]);
                theta[5] = Some(w.theta_rad[2]);
            }
            if let Some(t6) = theta6_encoder_rad {
                theta[5] = Some(t6);
            }
            let mut feasible = true;
            for j in 0..6 {
                if let Some(t) = theta[j] {
                    let (v, ok) = fit_to_limits(t, limits[j], reference[j]);
                    theta[j] = Some(v);
                    feasible &= ok;
                }
            }
            out.push(Candidate {
                shoulder: arm.shoulder,
                elbow: arm.elbow,
                wrist: w.map(|w| w.wrist),
                theta_rad: theta,
                feasible,
                wrist_singular,
                held,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_move_by_a_turn_into_their_limits_nearest_the_reference() {
        let d = |x: f64| x.to_radians();
        let lim6 = [d(-266.0), d(266.0)];
        let (v, ok) = fit_to_limits(d(100.0), lim6, Some(d(-250.0)));
        assert!(ok && (v - d(-260.0)).abs() < 1e-12);
        let (v, ok) = fit_to_limits(d(100.0), lim6, None);
        assert!(ok && (v - d(100.0)).abs() < 1e-12);
        // θ2 ∈ [−45, 225]: −170° is 190°.
        let (v, ok) = fit_to_limits(d(-170.0), [d(-45.0), d(225.0)], None);
        assert!(ok && (v - d(190.0)).abs() < 1e-12);
        // θ1 ∈ [−160, 160]: 170° fits nowhere.
        let (_, ok) = fit_to_limits(d(170.0), [d(-160.0), d(160.0)], None);
        assert!(!ok);
    }
}
