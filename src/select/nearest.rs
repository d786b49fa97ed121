//! Greedy nearest-previous selection, the rule before the smoother (kept for comparison,
//! `--tracker nearest`): the first solved sample takes the start configuration (or the
//! candidate nearest the start joints), every later one the feasible candidate nearest the
//! previous selection. Inside the wrist threshold θ4 holds its previous value.
//!
//! Two refinements keep the arm on a physical path: a feasible candidate much farther
//! than the nearest one is another branch ([`BRANCH_JUMP_RAD`]); and a change of elbow
//! branch is charged ([`ELBOW_BRANCH_CHANGE_RAD`]).
//!
//! Its limits (docs/tracking.md): at a singularity two branches meet and position continuity
//! cannot tell a pass-through from a turn-back; once on a wrong branch nothing brings it
//! back; one bad row can move it onto another branch for good; and its thresholds are
//! per sample, so they mean different things at different rates.

use crate::kinematics::{Elbow, Shoulder, Wrist};
use crate::rig::Rig;
use crate::select::{Candidate, Candidates, Kind, Observation, Outcome, Start};
use crate::stages::arm::wrap_pi;

/// A feasible candidate is preferred to a nearer infeasible one only while its squared
/// distance from the previous selection exceeds the nearest one's by at most this squared
/// (radians): 10°, a few samples' motion at lab rates.
pub const BRANCH_JUMP_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// What a change of elbow branch (eqn 51 ↔ eqn 55, the sign of k6) costs (radians, added
/// in quadrature to the distance): 6°, hysteresis against count noise near the stretched
/// arm. The rule assumes an elbow turns back at the stretched arm.
pub const ELBOW_BRANCH_CHANGE_RAD: f64 = 6.0 * std::f64::consts::PI / 180.0;

/// Candidates whose distances to the reference differ by less than this (squared
/// radians, relative) are tied.
pub const TIE_RAD2: f64 = 1e-12;

/// The elbow's IK branch: true for eqn 51 (+k4, k6 ≤ 0), which is "above" for a right
/// shoulder and "below" for a left one (docs/equations.md §2).
fn elbow_branch(shoulder: Shoulder, elbow: Elbow) -> bool {
    (shoulder == Shoulder::Right) == (elbow == Elbow::Above)
}

/// Sum of squared wrapped differences over the joints both the candidate and the
/// reference have, from `joints`.
fn distance(c: &Candidate, reference: &[Option<f64>; 6], joints: std::ops::Range<usize>) -> f64 {
    joints
        .filter_map(|j| Some(wrap_pi(c.theta(j)? - reference[j]?).powi(2)))
        .sum()
}

/// Greedy configuration tracking across the samples of one log.
#[derive(Debug, Clone)]
pub struct Nearest {
    limits: [[f64; 2]; 6],
    start: Start,
    /// The last selected value of each joint (unwrapped), radians.
    last: [Option<f64>; 6],
    /// The labels of the last selection.
    last_labels: Option<(Shoulder, Elbow, Option<Wrist>)>,
}

impl Nearest {
    pub fn new(rig: &Rig, start: Start) -> Nearest {
        Nearest {
            limits: rig.robot.limits_rad,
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

    /// Continues from a selection made elsewhere (the smoother's).
    pub fn follow(&mut self, c: &Candidate) {
        for j in 0..6 {
            if let Some(t) = c.theta(j) {
                self.last[j] = Some(t);
            }
        }
        self.last_labels = Some((c.shoulder, c.elbow, c.wrist));
    }

    /// Chooses the joints of the next sample and remembers them.
    pub fn select(&mut self, obs: &Observation) -> Outcome {
        match obs.kind {
            Kind::NoWristFix => return Outcome::NoWristFix,
            Kind::Unreachable(u) => return Outcome::Unreachable(u),
            Kind::Solved => {}
        }
        let reference = self.reference();
        let cands: Candidates = obs
            .candidates
            .iter()
            .map(|c| {
                let mut c = match reference[3] {
                    Some(t4) if c.wrist_singular => c.held(t4, &self.limits),
                    _ => *c,
                };
                c.refit(&self.limits, &reference);
                c
            })
            .collect();
        // θ6 counts in the distance only when an encoder gave it.
        let joints = if obs.encoder { 0..6 } else { 0..5 };
        let last_labels = self.last_labels;
        // An exact tie (branches that coincide) keeps the previous labels; a change of
        // elbow branch costs ELBOW_BRANCH_CHANGE_RAD² (hysteresis).
        let same_labels = |c: &Candidate| last_labels.is_none_or(|l| l == (c.shoulder, c.elbow, c.wrist));
        let last_branch = last_labels.map(|(s, e, _)| elbow_branch(s, e));
        let dist = |c: &Candidate| {
            let change = last_branch.is_some_and(|b| b != elbow_branch(c.shoulder, c.elbow));
            distance(c, &reference, joints.clone())
                + if change {
                    ELBOW_BRANCH_CHANGE_RAD * ELBOW_BRANCH_CHANGE_RAD
                } else {
                    0.0
                }
        };
        // Each candidate's distance once (the two passes below and the branch test read
        // them again).
        let dists: [f64; 8] = std::array::from_fn(|k| cands.get(k).map_or(f64::NAN, dist));
        // The index of the nearest candidate of `pool` (indices into `cands`).
        let nearest = |pool: &mut dyn Iterator<Item = usize>| {
            let mut best: Option<(usize, f64)> = None;
            for k in pool {
                let d = dists[k];
                let better = match best {
                    None => true,
                    Some((b, bd)) => {
                        let tie = (d - bd).abs() <= TIE_RAD2 * (1.0 + bd);
                        if tie {
                            same_labels(&cands[k]) && !same_labels(&cands[b])
                        } else {
                            d < bd
                        }
                    }
                };
                if better {
                    best = Some((k, d));
                }
            }
            best.map(|(k, _)| k)
        };
        let arm_tracked = self.last[0].is_some();
        let wrist_tracked = self.last[3].is_some();
        // Until a configuration is tracked it comes from the start: its labels, or the
        // nearest candidate to the start joints (through `reference`).
        let in_pool = |c: &&Candidate| match self.start {
            Start::Configuration(cfg) => {
                (arm_tracked || (c.shoulder == cfg.shoulder && c.elbow == cfg.elbow))
                    && (wrist_tracked || c.wrist.is_none_or(|w| w == cfg.wrist))
            }
            Start::Joints(_) => true,
        };
        let pool = || (0..cands.len()).filter(|&k| in_pool(&&cands[k]));
        let chosen = if arm_tracked {
            // The feasible candidate nearest the previous; none feasible, the nearest
            // anyway (flagged). A feasible candidate much farther than the nearest one is
            // another branch: a measurement just past a limit stays on its branch.
            let any = nearest(&mut pool());
            let feasible = nearest(&mut pool().filter(|&k| cands[k].feasible));
            match (any, feasible) {
                (Some(a), Some(f)) => {
                    if dists[f] <= dists[a] + BRANCH_JUMP_RAD.powi(2) {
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
            nearest(&mut pool())
        };
        let Some(c) = chosen.map(|k| cands[k]) else {
            return Outcome::NoWristFix;
        };
        self.follow(&c);
        Outcome::Solved(c)
    }
}
