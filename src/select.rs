//! Selection, the one sequential step (docs/design.md §3): which of the up to eight joint
//! solutions of each sample the arm was in.
//!
//! The stages hand selection plain data: [`observe`] turns one sample's stage outputs
//! into an [`Observation`] (its [`Candidate`]s, whether the row may steer the path, how
//! near the singularities it is). It is pure and runs in parallel with the stages; it
//! never needs the previous selection, so selection never calls back into a stage.
//!
//! Two trackers consume observations in sample order ([`Tracker`]):
//! - [`smooth::Smoother`], the default: a fixed-lag smoother over the candidate lattice
//!   whose cost is joint acceleration (see its module).
//! - [`nearest::Nearest`], the earlier greedy rule, kept for comparison: each sample the
//!   feasible candidate nearest the previous selection.
//!
//! Both are streaming: [`Tracker::push`] takes the next observation and appends the
//! outcomes of the samples that are now decided, in order; [`Tracker::finish`] decides
//! the rest. Decisions depend on the sequence of observations only, never on how it was
//! cut into blocks.

pub mod nearest;
pub mod smooth;

use std::f64::consts::{PI, TAU};

use crate::kinematics::{Configuration, Elbow, Joints, Shoulder, Wrist};
use crate::rig::{Rig, Robot};
use crate::stages::arm::{ArmSolutions, Unreachable, wrap_pi};
use crate::stages::wrist::WristSolution;
use crate::stages::{Sample, Solved};

/// Slack on the joint limits, radians: a value computed a rounding error outside a limit
/// is inside.
pub const LIMIT_SLACK_RAD: f64 = 1e-9;

/// Soft joint limits (docs/tracking.md §2, measure 2): a candidate this far past a limit (radians) is still
/// a possible place for the arm — noise puts a true path that touches a limit just past
/// it — flagged `joint_limit`; farther, it is out of the lattice. 3°.
pub const LIMIT_TOLERANCE_RAD: f64 = 3.0 * PI / 180.0;

/// θ4's extra tolerance times 1/|S5| (θ4's noise grows like 1/|sin θ5|): 1°.
pub const LIMIT_TOLERANCE_THETA4_RAD: f64 = 1.0 * PI / 180.0;

/// A row whose spread (the larger rms spread of the triple estimates of its two fixes) is
/// above this many times the log's typical spread, plus [`SPREAD_OUTLIER_FLOOR_M`], is
/// far above its noise and does not steer the path: count noise up to σ = 2 counts gives
/// 1–3.5 mm on the default rig, one receiver's echo 3% long 20 mm and more.
pub const SPREAD_OUTLIER_FACTOR: f64 = 4.0;

/// See [`SPREAD_OUTLIER_FACTOR`], metres.
pub const SPREAD_OUTLIER_FLOOR_M: f64 = 0.002;

/// The typical spread follows the rows that steer with this weight per row.
pub const SPREAD_TYPICAL_WEIGHT: f64 = 1.0 / 32.0;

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

/// What the tracker adds to a selected candidate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Notes {
    /// The tracker started afresh here (the data no longer supported the branch).
    pub reacquired: bool,
    /// The branch is ambiguous (two candidates within noise of the path): flagged as
    /// the singularity of that kind.
    pub shoulder_ambiguous: bool,
    pub elbow_ambiguous: bool,
    pub wrist_ambiguous: bool,
    /// The row's spread is far above the log's typical spread: inconsistent ranges.
    pub spread_outlier: bool,
}

/// One of the up to eight joint solutions of a sample; also what selection chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub shoulder: Shoulder,
    pub elbow: Elbow,
    /// `None` without an orientation (no tool fix).
    pub wrist: Option<Wrist>,
    /// θ1…θ6, radians, each moved by ±360° into its limits where possible; joint j is
    /// known when bit j of `known` is set, 0 otherwise ([`Candidate::theta`]). θ4–θ6 are
    /// not known without a tool fix, but θ6 is from an encoder. Not `[Option<f64>; 6]`:
    /// half the size, and every sample's eight candidates are copied along the pipeline.
    theta_rad: [f64; 6],
    known: u8,
    /// Every known joint inside its limits.
    pub feasible: bool,
    /// Every known joint within the soft tolerance of its limits
    /// ([`LIMIT_TOLERANCE_RAD`]).
    pub within_tolerance: bool,
    /// S5 of the wrist solution (eqn 65), 0 without one.
    pub s5: f64,
    /// |S5| inside the wrist threshold.
    pub wrist_singular: bool,
    /// θ4 held (inside the wrist threshold), θ5 and θ6 following from it.
    pub theta4_held: bool,
    /// θ6 = −θ4 (docs/equations.md §4) because no encoder gave it.
    pub theta6_assumed: bool,
    pub notes: Notes,
}

impl Candidate {
    /// What fills the unused slots of [`Candidates`]: never read. All its bytes are
    /// zero (`Some(NoFlip)` rather than `None`), so filling is clearing memory.
    const PLACEHOLDER: Candidate = Candidate {
        shoulder: Shoulder::Right,
        elbow: Elbow::Above,
        wrist: Some(Wrist::NoFlip),
        theta_rad: [0.0; 6],
        known: 0,
        feasible: false,
        within_tolerance: false,
        s5: 0.0,
        wrist_singular: false,
        theta4_held: false,
        theta6_assumed: false,
        notes: Notes {
            reacquired: false,
            shoulder_ambiguous: false,
            elbow_ambiguous: false,
            wrist_ambiguous: false,
            spread_outlier: false,
        },
    };

    /// θ(j+1), radians, if known (j = 0…5).
    pub fn theta(&self, j: usize) -> Option<f64> {
        let t = *self.theta_rad.get(j)?;
        (self.known & (1 << j) != 0).then_some(t)
    }

    /// θ1…θ6, radians, those known.
    pub fn joints(&self) -> [Option<f64>; 6] {
        std::array::from_fn(|j| self.theta(j))
    }

    /// Sets θ(j+1), radians (j = 0…5; others are ignored), now known.
    pub fn set_theta(&mut self, j: usize, theta_rad: f64) {
        if let Some(t) = self.theta_rad.get_mut(j) {
            *t = theta_rad;
            self.known |= 1 << j;
        }
    }

    /// The label index 0..8: shoulder, elbow, wrist bits (right, above, noflip = 0).
    pub fn label(&self) -> usize {
        label_index(self.shoulder, self.elbow, self.wrist.unwrap_or(Wrist::NoFlip))
    }

    /// The candidate with θ4 held at `theta4_rad`: the approach vector stays where it was
    /// measured, so θ5 is the angle it makes once θ4 is turned by δ from the free
    /// solution: tan θ5' = tan θ5 · cos δ (eqns 64–65 with θ4 given); θ6 = −θ4 unless an
    /// encoder gives it (docs/equations.md §4). The wrist label follows the sign of S5.
    pub fn held(&self, theta4_rad: f64, limits: &[[f64; 2]; 6]) -> Candidate {
        let (Some(t4), Some(t5)) = (self.theta(3), self.theta(4)) else {
            return *self;
        };
        let mut c = *self;
        let t5h = (t5.sin() * (theta4_rad - t4).cos()).atan2(t5.cos());
        let (v4, ok4) = fit_to_limits(wrap_pi(theta4_rad), limits[3], Some(theta4_rad));
        c.set_theta(3, v4);
        c.set_theta(4, t5h);
        if self.theta6_assumed {
            let (v6, _) = fit_to_limits(wrap_pi(-theta4_rad), limits[5], self.theta(5));
            c.set_theta(5, v6);
        }
        if t5h != 0.0 {
            c.wrist = Some(if t5h < 0.0 { Wrist::NoFlip } else { Wrist::Flip });
        }
        c.s5 = t5h.sin();
        c.feasible = ok4 && (0..6).all(|j| c.theta(j).is_none_or(|t| fit_to_limits(t, limits[j], None).1));
        c.theta4_held = true;
        c
    }

    /// Moves every joint by ±360° within its limits nearest `reference` (θ6's range spans
    /// more than a turn; outside the limits, nearest the reference).
    pub fn refit(&mut self, limits: &[[f64; 2]; 6], reference: &[Option<f64>; 6]) {
        for j in 0..6 {
            if let Some(t) = self.theta(j) {
                self.theta_rad[j] = fit_to_limits(t, limits[j], reference[j]).0;
            }
        }
    }
}

/// The up to eight candidates of a sample (four arm configurations × two wrist
/// configurations), held inline: a sample's candidates cost no heap allocation. Reads as
/// a slice of the candidates present.
// Its length first (`repr(C)`): read with the fields before it in an observation.
#[derive(Clone, Copy)]
#[repr(C)]
pub struct Candidates {
    len: u8,
    items: [Candidate; 8],
}

impl Candidates {
    /// None yet.
    pub const fn new() -> Candidates {
        Candidates {
            len: 0,
            items: [Candidate::PLACEHOLDER; 8],
        }
    }

    /// Appends a candidate; a ninth has no place and is not kept (a sample has at most
    /// eight labels).
    pub fn push(&mut self, c: Candidate) {
        if let Some(slot) = self.items.get_mut(usize::from(self.len)) {
            *slot = c;
            self.len += 1;
        }
    }

    /// Removes every candidate.
    pub fn clear(&mut self) {
        self.len = 0;
    }
}

impl Default for Candidates {
    fn default() -> Self {
        Candidates::new()
    }
}

impl std::ops::Deref for Candidates {
    type Target = [Candidate];
    fn deref(&self) -> &[Candidate] {
        &self.items[..usize::from(self.len)]
    }
}

impl std::ops::DerefMut for Candidates {
    fn deref_mut(&mut self) -> &mut [Candidate] {
        &mut self.items[..usize::from(self.len)]
    }
}

impl PartialEq for Candidates {
    fn eq(&self, other: &Candidates) -> bool {
        **self == **other
    }
}

impl std::fmt::Debug for Candidates {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<'a> IntoIterator for &'a Candidates {
    type Item = &'a Candidate;
    type IntoIter = std::slice::Iter<'a, Candidate>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<'a> IntoIterator for &'a mut Candidates {
    type Item = &'a mut Candidate;
    type IntoIter = std::slice::IterMut<'a, Candidate>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter_mut()
    }
}

impl IntoIterator for Candidates {
    type Item = Candidate;
    type IntoIter = std::iter::Take<std::array::IntoIter<Candidate, 8>>;
    fn into_iter(self) -> Self::IntoIter {
        self.items.into_iter().take(usize::from(self.len))
    }
}

impl FromIterator<Candidate> for Candidates {
    /// The first eight of `iter` (see [`Candidates::push`]).
    fn from_iter<I: IntoIterator<Item = Candidate>>(iter: I) -> Candidates {
        let mut out = Candidates::new();
        for c in iter {
            out.push(c);
        }
        out
    }
}

/// The label index of a configuration (see [`Candidate::label`]).
pub fn label_index(shoulder: Shoulder, elbow: Elbow, wrist: Wrist) -> usize {
    (usize::from(shoulder == Shoulder::Left) << 2)
        | (usize::from(elbow == Elbow::Below) << 1)
        | usize::from(wrist == Wrist::Flip)
}

/// The configuration of a label index.
pub fn label_configuration(label: usize) -> Configuration {
    Configuration {
        shoulder: if label & 4 == 0 {
            Shoulder::Right
        } else {
            Shoulder::Left
        },
        elbow: if label & 2 == 0 { Elbow::Above } else { Elbow::Below },
        wrist: if label & 1 == 0 { Wrist::NoFlip } else { Wrist::Flip },
    }
}

/// What selection makes of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// No wrist fix: nothing to solve.
    NoWristFix,
    /// The wrist centre is out of the arm's reach.
    Unreachable(Unreachable),
    Solved(Candidate),
}

/// How far one row may be trusted (one function, so that every reason is in one place).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Reliability {
    /// A triple's spheres missed each other beyond the tolerance, |P1 − Q| is off the
    /// tool length by more than it, or a fix's spread is far above its noise.
    pub inconsistent_ranges: bool,
    /// The robust AU rejected a receiver's range as an echo (docs/tracking.md: a row with a
    /// rejected receiver does not steer the path; its own candidate is still reported).
    pub receiver_rejected: bool,
    /// The row may steer the path: both fixes, an orientation for every arm
    /// configuration, nothing inconsistent and no receiver rejected.
    pub steers: bool,
}

/// What one row says about its own reliability (docs/tracking.md §2, measure 3: rows without a fix or with
/// inconsistent ranges are bridged). Whether its spread is far above the noise needs the
/// rows before it: [`steers`].
pub fn reliability(rig: &Rig, solved: &Solved) -> Reliability {
    let av = &solved.averaged;
    let mut inconsistent = av.wrist.rejected > 0 || av.tool.rejected > 0;
    if let (Some(q), Some(p1)) = (av.wrist.fix, av.tool.fix) {
        // The two fixes must be a tool length apart; otherwise some ranges are wrong.
        let offset = (p1.base_m - q.base_m).norm();
        inconsistent |= (offset - rig.tool_length_m).abs() > rig.thresholds.range_tolerance_m;
    }
    let solved_all = matches!(solved.arm, Some(Ok(_))) && solved.wrists.iter().all(Option::is_some);
    let receiver_rejected = av.wrist.rejected_receiver().is_some() || av.tool.rejected_receiver().is_some();
    Reliability {
        inconsistent_ranges: inconsistent,
        receiver_rejected,
        steers: solved_all && !inconsistent && !receiver_rejected,
    }
}

/// Whether a row steers the path: reliable in itself ([`reliability`]) and with a spread
/// not far above `typical_spread_m` (the tracker's running estimate; `None` at the
/// start). The one place that decides it.
pub fn steers(obs: &Observation, typical_spread_m: Option<f64>) -> bool {
    obs.reliability.steers && !spread_outlier(obs.spread_m, typical_spread_m)
}

/// A spread far above the typical one ([`SPREAD_OUTLIER_FACTOR`]).
pub fn spread_outlier(spread_m: f64, typical_spread_m: Option<f64>) -> bool {
    typical_spread_m.is_some_and(|t| spread_m > SPREAD_OUTLIER_FACTOR * t + SPREAD_OUTLIER_FLOOR_M)
}

/// The running typical spread after a row that steered.
pub fn update_typical_spread(typical_spread_m: Option<f64>, spread_m: f64) -> f64 {
    match typical_spread_m {
        Some(t) => t + SPREAD_TYPICAL_WEIGHT * (spread_m - t),
        None => spread_m,
    }
}

/// One sample as selection sees it.
// In this order (`repr(C)`, not as the compiler would lay it out): the tracker reads a
// row once when it comes in and again a lag later when it is written, from memory by
// then (another thread made it); what it reads lies together in the first three of the
// twelve cache lines, before the candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Observation {
    pub time_s: f64,
    /// |k2| and |k6| of the IJU, metres (0 when not solved).
    pub k2_abs_m: f64,
    pub k6_abs_m: f64,
    /// The smallest |S5| over the candidates (1 without a wrist).
    pub s5_abs_min: f64,
    /// The larger rms spread of the two fixes, metres (0 without them).
    pub spread_m: f64,
    /// No fix, unreachable, or solved with these candidates.
    pub kind: Kind,
    /// θ1–θ3 of the four arm configurations (label / 2), radians; NaN where there is no
    /// candidate (every comparison with it is false).
    pub arm_theta_rad: [[f64; 3]; 4],
    /// Index into `candidates` per label (the wrist-less candidate for both wrists;
    /// `u8::MAX`: none), so that the tracker finds a label's candidate without reading
    /// the others ([`Observation::index_candidates`]).
    pub by_label: [u8; 8],
    pub reliability: Reliability,
    /// θ6 came from an encoder.
    pub encoder: bool,
    /// Bit l set: label l's candidate lies beyond the soft joint limits.
    pub beyond_tolerance: u8,
    /// Empty unless solved; one per arm configuration × wrist configuration.
    pub candidates: Candidates,
}

impl Observation {
    /// Fills `by_label` and `beyond_tolerance` from `candidates`.
    pub fn index_candidates(&mut self) {
        self.by_label = [u8::MAX; 8];
        self.beyond_tolerance = 0;
        for (k, c) in self.candidates.iter().enumerate() {
            let l = c.label();
            let labels = if c.wrist.is_none() { [l, l | 1] } else { [l, l] };
            for l in labels {
                self.by_label[l] = u8::try_from(k).unwrap_or(u8::MAX);
                if !c.within_tolerance {
                    self.beyond_tolerance |= 1 << l;
                }
            }
        }
        for (arm, theta) in self.arm_theta_rad.iter_mut().enumerate() {
            let c = self.candidates.get(usize::from(self.by_label[2 * arm]));
            *theta = std::array::from_fn(|j| c.and_then(|c| c.theta(j)).unwrap_or(f64::NAN));
        }
    }

    /// The candidate of label `l`, if any.
    pub fn candidate(&self, l: usize) -> Option<&Candidate> {
        self.candidates.get(usize::from(*self.by_label.get(l)?))
    }
}

/// Whether a sample was solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    NoWristFix,
    Unreachable(Unreachable),
    Solved,
}

impl Default for Observation {
    /// A sample at time 0 without a wrist fix: no candidates, nothing indexed.
    fn default() -> Self {
        Observation {
            time_s: 0.0,
            kind: Kind::NoWristFix,
            candidates: Candidates::new(),
            reliability: Reliability::default(),
            k2_abs_m: 0.0,
            k6_abs_m: 0.0,
            s5_abs_min: 1.0,
            encoder: false,
            spread_m: 0.0,
            by_label: [u8::MAX; 8],
            beyond_tolerance: 0,
            arm_theta_rad: [[f64::NAN; 3]; 4],
        }
    }
}

/// The observation of one sample from its stage outputs (pure).
pub fn observe(rig: &Rig, sample: &Sample, solved: &Solved) -> Observation {
    let mut obs = Observation::default();
    observe_into(rig, sample, solved, &mut obs);
    obs
}

/// [`observe`], written over `obs` whatever it held: a block's observations are made
/// where they are kept (one returned is copied on the way, some 740 bytes). The
/// candidate slots past the new candidates keep what they held (never read).
pub fn observe_into(rig: &Rig, sample: &Sample, solved: &Solved, obs: &mut Observation) {
    let arms = match &solved.arm {
        Some(Ok(arms)) => Some(arms),
        _ => None,
    };
    // Every field, by name: one added to Observation must be written here too.
    let Observation {
        time_s,
        kind,
        candidates,
        reliability: row_reliability,
        k2_abs_m,
        k6_abs_m,
        s5_abs_min,
        encoder,
        spread_m,
        by_label,
        beyond_tolerance,
        arm_theta_rad,
    } = obs;
    *time_s = sample.time_s;
    *kind = match &solved.arm {
        None => Kind::NoWristFix,
        Some(Err(u)) => Kind::Unreachable(*u),
        Some(Ok(_)) => Kind::Solved,
    };
    candidates.clear();
    *row_reliability = reliability(rig, solved);
    *k2_abs_m = arms.map_or(0.0, |a| a.k2_abs_m);
    *k6_abs_m = arms.map_or(0.0, |a| a.k6_abs_m);
    *s5_abs_min = 1.0;
    *encoder = sample.theta6_rad.is_some();
    *spread_m = [solved.averaged.wrist.fix, solved.averaged.tool.fix]
        .iter()
        .flatten()
        .map(|f| f.spread_m)
        .fold(0.0, f64::max);
    *by_label = [u8::MAX; 8];
    *beyond_tolerance = 0;
    *arm_theta_rad = [[f64::NAN; 3]; 4];
    if let Some(arms) = arms {
        push_candidates(
            obs,
            &rig.robot,
            rig.thresholds.wrist_sin,
            sample.theta6_rad,
            arms,
            &solved.wrists,
        );
    }
}

/// Moves `theta` by a multiple of 360° into `[lo, hi]`, nearest `reference` (or the value
/// itself). Returns the value and whether it is inside the limits.
// Inlined: the greedy tracker refits every joint of every candidate with it.
#[inline]
pub fn fit_to_limits(theta: f64, limits: [f64; 2], reference: Option<f64>) -> (f64, bool) {
    let [lo, hi] = limits;
    let target = reference.unwrap_or(theta);
    // Nearly every call: `theta` itself is inside and within half a turn of the target,
    // so no other turn can be nearer (each is at least TAU − |theta − target| away). The
    // `+ 0.0` is the loop's k = 0 term, which turns −0 into +0.
    if theta >= lo - LIMIT_SLACK_RAD && theta <= hi + LIMIT_SLACK_RAD && (theta - target).abs() < 3.0 {
        return (theta + 0.0, true);
    }
    fit_to_limits_search(theta, lo, hi, target, reference)
}

/// [`fit_to_limits`] by trying each turn from −3 to +3.
fn fit_to_limits_search(theta: f64, lo: f64, hi: f64, target: f64, reference: Option<f64>) -> (f64, bool) {
    // Within half a turn of the target, a turn k = −1, 0, 1 inside is nearer (< TAU + 3)
    // than any |k| ≥ 2 (> 2·TAU − 3): those need trying only when these three fail.
    let near = if (theta - target).abs() < 3.0 {
        nearest_turn(theta, lo, hi, target, -1..=1)
    } else {
        None
    };
    match near.or_else(|| nearest_turn(theta, lo, hi, target, -3..=3)) {
        Some(t) => (t, true),
        None => match reference {
            Some(r) => (r + wrap_pi(theta - r), false),
            None => (theta, false),
        },
    }
}

/// The turn `theta + k·TAU`, k in `turns`, inside `[lo, hi]` (with the slack) nearest
/// `target`, the first of equals.
fn nearest_turn(theta: f64, lo: f64, hi: f64, target: f64, turns: std::ops::RangeInclusive<i32>) -> Option<f64> {
    let mut best: Option<f64> = None;
    for k in turns {
        let t = theta + f64::from(k) * TAU;
        if t >= lo - LIMIT_SLACK_RAD
            && t <= hi + LIMIT_SLACK_RAD
            && best.is_none_or(|b| (t - target).abs() < (b - target).abs())
        {
            best = Some(t);
        }
    }
    best
}

/// How far (radians) the nearest turn of `theta` lies outside `[lo, hi]`; 0 inside.
pub fn limit_excess(theta: f64, limits: [f64; 2]) -> f64 {
    let [lo, hi] = limits;
    // Inside: the k = 0 term is 0 and none is below 0.
    if theta >= lo && theta <= hi {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for k in -3..=3 {
        let t = theta + f64::from(k) * TAU;
        best = best.min((lo - t).max(t - hi).max(0.0));
    }
    best
}

/// All candidates of a solved sample: four arm configurations × two wrist configurations
/// (one each without an orientation), θ6 from the encoder when given, every joint moved
/// by ±360° into its limits where possible. Pure: no reference, no hold (the trackers
/// hold θ4 with [`Candidate::held`]).
pub fn candidates(
    robot: &Robot,
    wrist_sin: f64,
    theta6_encoder_rad: Option<f64>,
    arms: &ArmSolutions,
    wrist_solutions: &[Option<[WristSolution; 2]>; 4],
) -> Candidates {
    let mut obs = Observation::default();
    push_candidates(&mut obs, robot, wrist_sin, theta6_encoder_rad, arms, wrist_solutions);
    obs.candidates
}

/// A joint moved by ±360° into its limits: the value and whether it is inside, as
/// [`fit_to_limits`] without a reference gives them, and whether it is within
/// `tolerance_rad` of them (inside, or [`limit_excess`] at most that). Outside, one pass
/// over the turns towards the limits answers all three (the two functions take three
/// passes over all seven).
fn fit_joint(theta: f64, limits: [f64; 2], tolerance_rad: impl FnOnce() -> f64) -> (f64, bool, bool) {
    let [lo, hi] = limits;
    // fit_to_limits's first test, its target being `theta` itself.
    if theta >= lo - LIMIT_SLACK_RAD && theta <= hi + LIMIT_SLACK_RAD {
        return (theta + 0.0, true, true);
    }
    let tolerance_rad = tolerance_rad();
    let excess = |t: f64| (lo - t).max(t - hi).max(0.0);
    let inside = |t: f64| t >= lo - LIMIT_SLACK_RAD && t <= hi + LIMIT_SLACK_RAD;
    if lo <= hi && !theta.is_nan() {
        // Below the limits only turns up can come inside or within the tolerance (a turn
        // down is farther below both limits: its excess is larger), and the first turn up
        // that is inside is the nearest one (each is a whole turn farther); above them,
        // likewise down.
        // `theta`'s own excess is needed only when no turn is inside (θ2 below −135°
        // and θ3 above 135° come inside at the first turn).
        // A turn not inside lies past one limit, so its excess is at most the tolerance
        // exactly when its distances past both limits are (the max with 0 adds nothing).
        let within_at = |t: f64| lo - t <= tolerance_rad && t - hi <= tolerance_rad;
        let step = if theta < lo { 1 } else { -1 };
        let mut within = false;
        for k in 1..=3 {
            let t = theta + f64::from(step * k) * TAU;
            if inside(t) {
                return (t, true, true);
            }
            within |= within_at(t);
            // Past the limits: every further turn is farther past them (not inside, its
            // excess no smaller).
            if if step > 0 { t > hi } else { t < lo } {
                break;
            }
        }
        return (theta, false, within || within_at(theta + 0.0));
    }
    // The nearest turn inside (nearest_turn's rule, the first of equals, in the same
    // order; with `theta` as the target, trying k = −1…1 first finds the same turn), and
    // whether any turn is within the tolerance (the minimum excess is at most the
    // tolerance when one turn's is).
    let (mut nearest, mut within) = (None::<f64>, false);
    for k in -3..=3 {
        let t = theta + f64::from(k) * TAU;
        if inside(t) && nearest.is_none_or(|b| (t - theta).abs() < (b - theta).abs()) {
            nearest = Some(t);
        }
        within |= excess(t) <= tolerance_rad;
    }
    match nearest {
        Some(t) => (t, true, true),
        None => (theta, false, within),
    }
}

/// θ4's tolerance of a wrist solution with this S5 (θ4's noise grows like 1/|S5|:
/// [`LIMIT_TOLERANCE_THETA4_RAD`]).
#[inline(always)]
fn theta4_tolerance_rad(s5: f64) -> f64 {
    LIMIT_TOLERANCE_RAD + LIMIT_TOLERANCE_THETA4_RAD / s5.abs().max(1e-3)
}

/// [`fit_joint`] of every joint of a sample: θ1–θ3 of the four arm configurations, θ4–θ6
/// of their wrist solutions (arm a's in lanes 2a and 2a + 1, zero where it has none, lane
/// l at `[l / 4][l % 4]`); bit a (bit lane) of the masks set where all three are inside
/// their limits, within their tolerance. With the encoder, every wrist solution's θ6 is
/// its fit. And the smallest |S5| of the wrist solutions (1 without; NaN passed over).
#[derive(Debug, Clone, Copy)]
struct Fits {
    arm_rad: [[f64; 4]; 3],
    wrist_rad: [[[f64; 4]; 2]; 3],
    arm_inside: u8,
    arm_within: u8,
    wrist_inside: u8,
    wrist_within: u8,
    s5_abs_min: f64,
}

impl Default for Fits {
    /// Nothing fitted.
    fn default() -> Fits {
        Fits {
            arm_rad: [[0.0; 4]; 3],
            wrist_rad: [[[0.0; 4]; 2]; 3],
            arm_inside: 0,
            arm_within: 0,
            wrist_inside: 0,
            wrist_within: 0,
            s5_abs_min: 1.0,
        }
    }
}

impl Fits {
    /// The fits, in the lanes of AVX registers where the CPU has them and every arm
    /// configuration has its wrist solutions, else one by one.
    fn of(
        limits: &[[f64; 2]; 6],
        encoder: Option<(f64, bool, bool)>,
        arms: &ArmSolutions,
        wrist_solutions: &[Option<[WristSolution; 2]>; 4],
    ) -> Fits {
        #[cfg(target_arch = "x86_64")]
        if let [Some(w0), Some(w1), Some(w2), Some(w3)] = wrist_solutions
            && crate::fastmath::avx::available()
        {
            // SAFETY: the CPU has AVX (just tested).
            return unsafe { avx::fits(limits, encoder, arms, [w0, w1, w2, w3]) };
        }
        Fits::one_by_one(limits, encoder, arms, wrist_solutions)
    }

    /// The fits, one joint at a time.
    fn one_by_one(
        limits: &[[f64; 2]; 6],
        encoder: Option<(f64, bool, bool)>,
        arms: &ArmSolutions,
        wrist_solutions: &[Option<[WristSolution; 2]>; 4],
    ) -> Fits {
        let mut fits = Fits::default();
        for (a, (arm, wrists)) in arms.candidates.iter().zip(wrist_solutions).enumerate() {
            let (mut inside, mut within) = (true, true);
            for (j, (&theta, fitted)) in arm.theta_rad.iter().zip(&mut fits.arm_rad).enumerate() {
                let (v, ok, w) = fit_joint(theta, limits[j], || LIMIT_TOLERANCE_RAD);
                fitted[a] = v;
                inside &= ok;
                within &= w;
            }
            fits.arm_inside |= u8::from(inside) << a;
            fits.arm_within |= u8::from(within) << a;
            for (w, solution) in wrists.iter().flatten().enumerate() {
                let lane = 2 * a + w;
                let [t4, t5, t6] = solution.theta_rad;
                let (v4, ok4, within4) = fit_joint(t4, limits[3], || theta4_tolerance_rad(solution.s5));
                let (v5, ok5, within5) = fit_joint(t5, limits[4], || LIMIT_TOLERANCE_RAD);
                let (v6, ok6, within6) = encoder.unwrap_or_else(|| fit_joint(t6, limits[5], || LIMIT_TOLERANCE_RAD));
                for (j, v) in [v4, v5, v6].into_iter().enumerate() {
                    fits.wrist_rad[j][lane / 4][lane % 4] = v;
                }
                fits.wrist_inside |= u8::from(ok4 & ok5 & ok6) << lane;
                fits.wrist_within |= u8::from(within4 & within5 & within6) << lane;
                fits.s5_abs_min = fits.s5_abs_min.min(solution.s5.abs());
            }
        }
        fits
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use super::*;

    /// [`Fits::one_by_one`] with each joint's four or eight values in the lanes of AVX
    /// registers: the same comparisons and sums (no FMA), so the same doubles and bits.
    /// Nearly every value is inside its limits, one turn from inside, or one turn from
    /// past them (the stages give them in (−π, π]): those are fitted without a branch,
    /// which a lane's case would mispredict; any other lane is fitted alone.
    #[target_feature(enable = "avx")]
    pub(super) fn fits(
        limits: &[[f64; 2]; 6],
        encoder: Option<(f64, bool, bool)>,
        arms: &ArmSolutions,
        wrists: [&[WristSolution; 2]; 4],
    ) -> Fits {
        let mut fits = Fits::default();
        let tolerance = _mm256_set1_pd(LIMIT_TOLERANCE_RAD);
        let [a0, a1, a2, a3] = &arms.candidates;
        // The lanes not fitted (bit i of lane i, of any joint).
        let mut open = 0;
        let (mut arm_inside, mut arm_within) = (0xf, 0xf);
        for (j, fitted) in fits.arm_rad.iter_mut().enumerate() {
            let theta = [a0.theta_rad[j], a1.theta_rad[j], a2.theta_rad[j], a3.theta_rad[j]];
            let (inside, within, open_j) = fit_lanes(&theta, limits[j], tolerance, fitted);
            arm_inside &= inside;
            arm_within &= within;
            open |= open_j;
        }
        let (mut wrist_inside, mut wrist_within) = (0, 0);
        let mut s5_abs_min = _mm256_set1_pd(1.0);
        let joints = if encoder.is_some() { 2 } else { 3 };
        for half in 0..2 {
            let (first, second) = (wrists[2 * half], wrists[2 * half + 1]);
            let lanes = [&first[0], &first[1], &second[0], &second[1]];
            // SAFETY: the array is 32 readable bytes; the unaligned load asks no alignment.
            let s5 = unsafe { _mm256_loadu_pd([lanes[0].s5, lanes[1].s5, lanes[2].s5, lanes[3].s5].as_ptr()) };
            let s5_abs = _mm256_andnot_pd(_mm256_set1_pd(-0.0), s5);
            // max_pd and min_pd give their second operand when the first is NaN, as
            // f64::max and f64::min do.
            s5_abs_min = _mm256_min_pd(s5_abs, s5_abs_min);
            let floored = _mm256_max_pd(s5_abs, _mm256_set1_pd(1e-3));
            let theta4_tolerance = _mm256_add_pd(
                tolerance,
                _mm256_div_pd(_mm256_set1_pd(LIMIT_TOLERANCE_THETA4_RAD), floored),
            );
            let (mut half_inside, mut half_within) = (0xf, 0xf);
            for j in 0..joints {
                let theta = [
                    lanes[0].theta_rad[j],
                    lanes[1].theta_rad[j],
                    lanes[2].theta_rad[j],
                    lanes[3].theta_rad[j],
                ];
                let tolerance = if j == 0 { theta4_tolerance } else { tolerance };
                let (inside, within, open_j) =
                    fit_lanes(&theta, limits[3 + j], tolerance, &mut fits.wrist_rad[j][half]);
                half_inside &= inside;
                half_within &= within;
                open |= open_j;
            }
            wrist_inside |= half_inside << (4 * half);
            wrist_within |= half_within << (4 * half);
        }
        if let Some((v6, ok6, within6)) = encoder {
            fits.wrist_rad[2] = [[v6; 4]; 2];
            wrist_inside &= 0u8.wrapping_sub(u8::from(ok6));
            wrist_within &= 0u8.wrapping_sub(u8::from(within6));
        }
        fits.arm_inside = arm_inside;
        fits.arm_within = arm_within;
        fits.wrist_inside = wrist_inside;
        fits.wrist_within = wrist_within;
        // No lane is NaN: the order does not matter.
        fits.s5_abs_min = crate::fastmath::avx::lanes(s5_abs_min).into_iter().fold(1.0, f64::min);
        if open != 0 {
            // A lane the lanes left open: all fitted again one by one (never, with the
            // stages' values and the rig's limits).
            let wrist_solutions = wrists.map(|w| Some(*w));
            return Fits::one_by_one(limits, encoder, arms, &wrist_solutions);
        }
        fits
    }

    /// [`fit_joint`] of four values, lane i's tolerance that of lane i of `tolerance`,
    /// into `out`: the inside and within bits (lane i in bit i), and those of the lanes
    /// left open (not fitted).
    #[target_feature(enable = "avx")]
    #[inline]
    fn fit_lanes(theta: &[f64; 4], [lo, hi]: [f64; 2], tolerance: __m256d, out: &mut [f64; 4]) -> (u8, u8, u8) {
        let c = |v: f64| _mm256_set1_pd(v);
        // SAFETY: `theta` is 32 readable bytes; the unaligned load asks no alignment.
        let t = unsafe { _mm256_loadu_pd(theta.as_ptr()) };
        let (lo_slack, hi_slack) = (
            _mm256_sub_pd(c(lo), c(LIMIT_SLACK_RAD)),
            _mm256_add_pd(c(hi), c(LIMIT_SLACK_RAD)),
        );
        let inside = |x: __m256d| {
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(x, lo_slack),
                _mm256_cmp_pd::<_CMP_LE_OQ>(x, hi_slack),
            )
        };
        let within_at = |x: __m256d| {
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_sub_pd(c(lo), x), tolerance),
                _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_sub_pd(x, c(hi)), tolerance),
            )
        };
        // fit_outside's first turn towards the limits, and whether it is past them.
        let below = _mm256_cmp_pd::<_CMP_LT_OQ>(t, c(lo));
        let turned = _mm256_add_pd(t, _mm256_blendv_pd(c(-TAU), c(TAU), below));
        let past = _mm256_blendv_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(turned, c(lo)),
            _mm256_cmp_pd::<_CMP_GT_OQ>(turned, c(hi)),
            below,
        );
        let (inside_0, inside_1) = (inside(t), inside(turned));
        let value = _mm256_blendv_pd(
            _mm256_blendv_pd(t, turned, inside_1),
            _mm256_add_pd(t, c(0.0)),
            inside_0,
        );
        let ok = _mm256_or_pd(inside_0, inside_1);
        let within = _mm256_or_pd(ok, _mm256_or_pd(within_at(turned), within_at(t)));
        // NaN is settled by none of these; limits the wrong way round, only inside.
        let settled = if lo <= hi { _mm256_or_pd(ok, past) } else { inside_0 };
        // SAFETY: `out` is 32 writable bytes; the unaligned store asks no alignment.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), value) };
        let mask = |v: __m256d| _mm256_movemask_pd(v) as u8;
        (mask(ok), mask(within), !mask(settled) & 0xf)
    }
}

/// [`candidates`], appended to `obs.candidates` (built where they are kept, not copied
/// there) and indexed as they come, as [`Observation::index_candidates`] would index
/// them, with the smallest |S5| (`obs` has none yet). Every joint is fitted first
/// ([`Fits`]): an arm configuration's θ1–θ3 once for the candidates that share them,
/// the encoder's θ6 once for all.
fn push_candidates(
    obs: &mut Observation,
    robot: &Robot,
    wrist_sin: f64,
    theta6_encoder_rad: Option<f64>,
    arms: &ArmSolutions,
    wrist_solutions: &[Option<[WristSolution; 2]>; 4],
) {
    const ARM: u8 = 0b000_111;
    const WRIST: u8 = 0b111_000;
    const THETA6: u8 = 0b100_000;
    let limits = &robot.limits_rad;
    let encoder = theta6_encoder_rad.map(|t| fit_joint(t, limits[5], || LIMIT_TOLERANCE_RAD));
    let fits = Fits::of(limits, encoder, arms, wrist_solutions);
    let Observation {
        candidates,
        by_label,
        beyond_tolerance,
        arm_theta_rad,
        s5_abs_min,
        ..
    } = obs;
    // Each candidate is written straight into its slot (a struct built aside and pushed
    // is copied there), the slots taken in order.
    let mut slots = candidates.items.iter_mut();
    let mut k = 0;
    // What index_candidates makes of the candidate just written to slot `k` for its label
    // `l` (called for both wrists of one without a wrist): the later of equal labels wins.
    let mut index = |k: usize, l: usize, within_tolerance: bool| {
        by_label[l] = k as u8;
        *beyond_tolerance |= u8::from(!within_tolerance) << l;
    };
    for (a, (arm, wrists)) in arms.candidates.iter().zip(wrist_solutions).enumerate() {
        let mut theta_rad = [
            fits.arm_rad[0][a],
            fits.arm_rad[1][a],
            fits.arm_rad[2][a],
            0.0,
            0.0,
            0.0,
        ];
        let (arm_feasible, arm_within) = (fits.arm_inside >> a & 1 != 0, fits.arm_within >> a & 1 != 0);
        let arm_label = label_index(arm.shoulder, arm.elbow, Wrist::NoFlip);
        let Some(wrists) = wrists else {
            let Some(slot) = slots.next() else { break };
            let (mut known, mut feasible, mut within_tolerance) = (ARM, arm_feasible, arm_within);
            if let Some((v6, ok6, within6)) = encoder {
                theta_rad[5] = v6;
                known |= THETA6;
                feasible &= ok6;
                within_tolerance &= within6;
            }
            *slot = Candidate {
                shoulder: arm.shoulder,
                elbow: arm.elbow,
                wrist: None,
                theta_rad,
                known,
                feasible,
                within_tolerance,
                s5: 0.0,
                wrist_singular: false,
                theta4_held: false,
                theta6_assumed: false,
                notes: Notes::default(),
            };
            index(k, arm_label, within_tolerance);
            index(k, arm_label | 1, within_tolerance);
            arm_theta_rad[arm_label / 2] = [theta_rad[0], theta_rad[1], theta_rad[2]];
            k += 1;
            continue;
        };
        for (w, solution) in wrists.iter().enumerate() {
            let Some(slot) = slots.next() else { break };
            let lane = 2 * a + w;
            let s5 = solution.s5;
            for (theta, fitted) in theta_rad[3..].iter_mut().zip(&fits.wrist_rad) {
                *theta = fitted[lane / 4][lane % 4];
            }
            let within_tolerance = arm_within & (fits.wrist_within >> lane & 1 != 0);
            *slot = Candidate {
                shoulder: arm.shoulder,
                elbow: arm.elbow,
                wrist: Some(solution.wrist),
                theta_rad,
                known: ARM | WRIST,
                feasible: arm_feasible & (fits.wrist_inside >> lane & 1 != 0),
                within_tolerance,
                s5,
                wrist_singular: s5.abs() < wrist_sin,
                theta4_held: false,
                theta6_assumed: encoder.is_none(),
                notes: Notes::default(),
            };
            let l = arm_label | usize::from(solution.wrist == Wrist::Flip);
            index(k, l, within_tolerance);
            if l & 1 == 0 {
                arm_theta_rad[l / 2] = [theta_rad[0], theta_rad[1], theta_rad[2]];
            }
            k += 1;
        }
    }
    candidates.len = k as u8;
    *s5_abs_min = fits.s5_abs_min;
}

/// Which tracker `run` uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrackerKind {
    /// The fixed-lag smoother over the candidate lattice (default).
    #[default]
    Smooth,
    /// Greedy nearest-previous selection (the earlier rule, for comparison).
    Nearest,
}

impl std::str::FromStr for TrackerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<TrackerKind, String> {
        match s {
            "smooth" => Ok(TrackerKind::Smooth),
            "nearest" => Ok(TrackerKind::Nearest),
            _ => Err(format!("expected smooth or nearest, found {s:?}")),
        }
    }
}

/// A tracker over one log: push observations in sample order, collect decided outcomes.
#[derive(Debug, Clone)]
pub enum Tracker {
    Smooth(Box<smooth::Smoother>),
    Nearest(Box<nearest::Nearest>),
}

impl Tracker {
    /// The default tracker (the smoother with [`smooth::DEFAULT_LAG_S`]).
    pub fn new(rig: &Rig, start: Start) -> Tracker {
        Tracker::with(rig, start, TrackerKind::Smooth, smooth::DEFAULT_LAG_S)
    }

    /// A tracker of the given kind; `lag_s` is the smoother's lag.
    pub fn with(rig: &Rig, start: Start, kind: TrackerKind, lag_s: f64) -> Tracker {
        match kind {
            TrackerKind::Smooth => Tracker::Smooth(Box::new(smooth::Smoother::new(rig, start, lag_s))),
            TrackerKind::Nearest => Tracker::Nearest(Box::new(nearest::Nearest::new(rig, start))),
        }
    }

    /// Takes the next observation; appends to `out` the outcomes that are now decided,
    /// in sample order. By reference: a tracker copies what it keeps.
    pub fn push(&mut self, obs: &Observation, out: &mut Vec<Outcome>) {
        match self {
            Tracker::Smooth(s) => s.push(obs, out),
            Tracker::Nearest(n) => out.push(n.select(obs)),
        }
    }

    /// [`Tracker::push`] of each of a block's observations, the block kept as it is by a
    /// tracker that keeps them (not copied row by row). Returns a block of observations
    /// no longer needed, this one or an earlier one, if there is one: its memory, for the
    /// next block's to be written over.
    pub fn push_block(&mut self, observations: Vec<Observation>, out: &mut Vec<Outcome>) -> Option<Vec<Observation>> {
        match self {
            Tracker::Smooth(s) => {
                s.push_block(observations, out);
                s.take_spent()
            }
            Tracker::Nearest(n) => {
                out.extend(observations.iter().map(|obs| n.select(obs)));
                Some(observations)
            }
        }
    }

    /// Decides every sample still pending.
    pub fn finish(&mut self, out: &mut Vec<Outcome>) {
        match self {
            Tracker::Smooth(s) => s.finish(out),
            Tracker::Nearest(_) => {}
        }
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod fit_tests {
    use proptest::prelude::*;

    use super::*;

    /// The loop over every turn: the definition the fast paths must equal bit for bit.
    fn excess_by_search(theta: f64, [lo, hi]: [f64; 2]) -> f64 {
        (-3..=3)
            .map(|k| theta + f64::from(k) * TAU)
            .fold(f64::INFINITY, |best, t| best.min((lo - t).max(t - hi).max(0.0)))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]
        #[test]
        fn the_fast_paths_equal_the_search_bit_for_bit(
            theta in prop_oneof![-4.0f64..4.0, -20.0f64..20.0, Just(0.0), Just(-0.0), Just(PI), Just(-PI)],
            lo in -5.0f64..1.0,
            width in 0.0f64..9.5,
            reference in proptest::option::of(-8.0f64..8.0),
        ) {
            let limits = [lo, lo + width];
            let target = reference.unwrap_or(theta);
            let (v, ok) = fit_to_limits(theta, limits, reference);
            let (w, ok2) = match nearest_turn(theta, limits[0], limits[1], target, -3..=3) {
                Some(t) => (t, true),
                None => (reference.map_or(theta, |r| r + wrap_pi(theta - r)), false),
            };
            prop_assert_eq!((v.to_bits(), ok), (w.to_bits(), ok2));
            prop_assert_eq!(limit_excess(theta, limits).to_bits(), excess_by_search(theta, limits).to_bits());
        }

        /// The AVX lanes give what one joint at a time gives, to the bit: values in
        /// (−π, π] as the stages give them, and NaN, infinities, values several turns
        /// out, edges of the slack and limits the wrong way round, which the lanes leave
        /// to the joints one by one.
        #[cfg(target_arch = "x86_64")]
        #[test]
        fn the_avx_fits_are_the_fits_one_by_one_bit_for_bit(
            values in proptest::collection::vec(
                prop_oneof![
                    8 => -PI..=PI,
                    1 => -20.0f64..20.0,
                    1 => prop_oneof![Just(-0.0), Just(0.0), Just(PI), Just(-PI)],
                ],
                36,
            ),
            // At most one value the lanes cannot fit (most cases have none).
            special in proptest::option::of((0usize..36, prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1e17)])),
            s5 in proptest::collection::vec(prop_oneof![-1.0f64..1.0, Just(0.0), Just(-0.0), Just(f64::NAN)], 8),
            limits in proptest::collection::vec((-4.0f64..1.0, prop_oneof![40 => 0.0f64..10.0, 1 => -1.0f64..0.0]), 6),
            edge in proptest::option::of((0usize..36, 0usize..2, prop_oneof![Just(0.0), -1e-12f64..1e-12])),
            encoder in proptest::option::of(prop_oneof![-5.0f64..5.0, Just(f64::NAN)]),
        ) {
            if !crate::fastmath::avx::available() {
                return Ok(());
            }
            let limits: [[f64; 2]; 6] = std::array::from_fn(|j| [limits[j].0, limits[j].0 + limits[j].1]);
            let mut values = values;
            if let Some((k, v)) = special {
                values[k] = v;
            }
            // One value at an edge of its slack: where `>=` and `<` must agree.
            if let Some((k, side, eps)) = edge {
                let j = if k < 12 { k % 3 } else { 3 + (k - 12) % 3 };
                values[k] = if side == 0 { limits[j][0] - LIMIT_SLACK_RAD } else { limits[j][1] + LIMIT_SLACK_RAD } + eps;
            }
            let arms = ArmSolutions {
                candidates: std::array::from_fn(|a| crate::stages::arm::ArmSolution {
                    shoulder: if a < 2 { Shoulder::Right } else { Shoulder::Left },
                    elbow: if a % 2 == 0 { Elbow::Above } else { Elbow::Below },
                    theta_rad: [values[3 * a], values[3 * a + 1], values[3 * a + 2]],
                }),
                k2_abs_m: 0.1,
                k6_abs_m: 0.1,
                shoulder_singular: false,
                elbow_singular: false,
            };
            let wrists: [[WristSolution; 2]; 4] = std::array::from_fn(|a| {
                std::array::from_fn(|w| {
                    let lane = 2 * a + w;
                    WristSolution {
                        wrist: if w == 0 { Wrist::NoFlip } else { Wrist::Flip },
                        theta_rad: [values[12 + 3 * lane], values[13 + 3 * lane], values[14 + 3 * lane]],
                        s5: s5[lane],
                    }
                })
            });
            let encoder = encoder.map(|t| fit_joint(t, limits[5], || LIMIT_TOLERANCE_RAD));
            let bits = |f: &Fits| {
                let arm: Vec<u64> = f.arm_rad.iter().flatten().map(|v| v.to_bits()).collect();
                let wrist: Vec<u64> = f.wrist_rad.iter().flatten().flatten().map(|v| v.to_bits()).collect();
                (arm, wrist, [f.arm_inside, f.arm_within, f.wrist_inside, f.wrist_within], f.s5_abs_min.to_bits())
            };
            // SAFETY: the CPU has AVX (just tested).
            let lanes = unsafe { avx::fits(&limits, encoder, &arms, [&wrists[0], &wrists[1], &wrists[2], &wrists[3]]) };
            let one_by_one = Fits::one_by_one(&limits, encoder, &arms, &wrists.map(Some));
            prop_assert_eq!(bits(&lanes), bits(&one_by_one));
        }

        #[test]
        fn fit_joint_is_fit_to_limits_and_limit_excess_bit_for_bit(
            theta in prop_oneof![
                -4.0f64..4.0,
                -40.0f64..40.0,
                Just(0.0),
                Just(-0.0),
                Just(f64::NAN),
                Just(f64::INFINITY),
                Just(f64::NEG_INFINITY),
                Just(1e17),
                Just(-1e17),
            ],
            lo in -5.0f64..1.0,
            // Up to more than two turns (k = −1 and 1 both inside), and limits the wrong
            // way round.
            width in prop_oneof![0.0f64..14.0, -1.0f64..0.0],
            // θ4's tolerance grows to 1°/1e-3.
            tolerance in prop_oneof![0.0f64..0.3, 0.0f64..20.0, Just(LIMIT_TOLERANCE_RAD), Just(f64::NAN)],
            // Or theta a few turns off the edge of the tolerance (or of the slack).
            edge in proptest::option::of((-3i32..=3, prop_oneof![Just(0.0), -1e-12f64..1e-12], any::<bool>(), any::<bool>())),
        ) {
            let limits = [lo, lo + width];
            let theta = match edge {
                Some((k, eps, at_hi, slack)) => {
                    let m = if slack { LIMIT_SLACK_RAD } else { tolerance };
                    (if at_hi { limits[1] + m } else { limits[0] - m }) + eps - f64::from(k) * TAU
                }
                None => theta,
            };
            let (v, ok, within) = fit_joint(theta, limits, || tolerance);
            let (w, ok2) = fit_to_limits(theta, limits, None);
            let within2 = ok2 || limit_excess(theta, limits) <= tolerance;
            prop_assert_eq!((v.to_bits(), ok, within), (w.to_bits(), ok2, within2));
        }
    }
}
