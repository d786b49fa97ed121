//! The fixed-lag smoother over the candidate lattice (after the study in
//! docs/tracking.md).
//!
//! **Lattice.** Each solved sample has up to eight candidates, one per label (shoulder ×
//! elbow × wrist). Away from the singularities every label's candidate moves smoothly
//! with the arm, and two labels' candidates are far apart: a physical path changes label
//! only where branches meet — at the shoulder axis (|k2| → 0), the stretched or folded
//! elbow (|k6| → 0) and the wrist (S5 → 0).
//!
//! **Segments and bridges** (docs/tracking.md §2, measure 3). Rows that steer ([`super::reliability`]) and
//! lie outside the singular zones — |k2|, |k6| ≥ [`ZONE_K_M`] and every |S5| ≥
//! [`ZONE_S5`], each widened by the local rate of change ([`ZONE_RATE_FACTOR`]) and by
//! [`ZONE_WIDEN_ROWS`] rows — form clean segments (runs shorter than [`MIN_RUN_ROWS`]
//! are merged into the zones). Inside a segment a change of label is a jump, so the
//! transitions between labels are pruned there; the states that remain are the labels.
//! Rows in a zone are gaps: one acceleration term spans each gap. A row that does not
//! steer (no fix, inconsistent ranges, a rejected receiver, a spread far above the
//! noise) outside the zones, within [`HOLE_MAX_S`] of a row that does, is a hole in the
//! segment around it: no part of its fits, no reason to split it, its own candidate of
//! the segment's label reported; farther from one, it is a gap.
//!
//! **Cost: joint acceleration.** At each end of a segment every label's track is fitted
//! locally by a quadratic in time over [`FIT_WINDOW_S`] (docs/tracking.md §2, measure 4: windows in time,
//! only inside the segment), giving its position p and velocity v. Across a gap of
//! duration T from (p0, v0) to (p1, v1) the cost is the integral of the squared
//! acceleration of the cubic joining them, Σⱼ wⱼ (12 dⱼ² − 12 dⱼ eⱼ T + 4 eⱼ² T²) / T³,
//! dⱼ = p1 − p0 − v0·T (wrapped), eⱼ = v1 − v0, in (deg/s²)²·s: a path that passes
//! through a singularity at steady speed beats one that reverses. Weights (docs/tracking.md §2, measure 1)
//! are [`JOINT_WEIGHTS`], θ4 (and θ6) times sin²θ5; θ6 counts only from an encoder.
//! Joint limits are constraints with a soft tolerance (docs/tracking.md §2, measure 2,
//! [`super::LIMIT_TOLERANCE_RAD`]): every row of a segment whose candidate of a label is
//! beyond it costs that label [`LIMIT_PENALTY`].
//!
//! A segment's start fit needs [`FIT_WINDOW_S`] of its rows; when a gap row before it is
//! due sooner, the segment is costed from the rows that are in, and costed again once the
//! window is full (unless its label is fixed by then).
//!
//! **Viterbi.** cost_s(B) = min_A [cost_{s−1}(A) + bridge(A → B)] + penalty_s(B), with a
//! back-pointer per label. A row is decided as soon as a sample at or after its time
//! plus the lag is in (`--lag 0`: on its own arrival), never later: its segment's label
//! is the one on the best path back from the newest segment, and is then fixed; a gap
//! row takes the candidate nearest the cubic between the decided ends (θ4 held on it
//! inside the wrist threshold). Decisions depend on the sequence of samples only.
//!
//! **Causal decisions.** A row whose class is not yet known when it is due (its zone
//! test looks at up to [`CLASSIFY_ROWS`] rows after it and a clean run waits for
//! [`MIN_SEGMENT_S`]; at lag 0, every row) is decided from the rows up to it: the
//! candidate nearest the decided path carried on at its velocity (the local quadratic
//! fit of the decided rows that steer, over [`FIT_WINDOW_S`]), with the same hysteresis
//! and ambiguity flags as a gap row. A segment that such a row later joins keeps the
//! label written.
//!
//! **Re-acquisition.** When a bridge would need more than [`REACQUIRE_ACCEL_DEG_S2`]
//! (rms), a gap lasts longer than [`MAX_BRIDGE_S`], time runs backwards, or the decided
//! label runs out of its joint limits inside a segment, the tracker starts afresh from
//! the candidates: the labels compete on the new data alone (the nearest pose only breaks
//! ties) and the first row is flagged `reacquired`.
//!
//! **Honest flags.** When the best and the next best label after a bridge differ in cost
//! by less than what [`AMBIGUITY_SIGMAS`] standard deviations of the fits' noise (from
//! their residuals) make of it, the segment's branch is ambiguous: its rows are
//! flagged as the singularity of each label that differs. A gap row whose candidate
//! contradicts both decided ends is flagged the same way. So are the smoother's guesses
//! (docs/tracking.md §4): a segment re-acquired where the data refuted the path (its
//! label out of its limits, no bridge the arm could take, or a gap too long to bridge
//! through a shoulder or elbow zone whose rows all steer), in every bit where a label
//! within its limits differs; and a row the greedy rule decides far from any decided
//! end, for the zones it is in and the shoulder and elbow zones passed since the last
//! segment was scored. A gap row still on the label decided before the gap carries
//! that segment's flags, and every gap row those of the segment after it.

use std::collections::VecDeque;
use std::ops::{Deref, DerefMut};

use crate::rig::Rig;
use crate::select::nearest::Nearest;
use crate::select::{
    Candidate, Kind, Notes, Observation, Outcome, Start, label_index, spread_outlier, steers, update_typical_spread,
};
use crate::stages::arm::wrap_pi;

/// The default lag, seconds: a sample is decided once the samples up to this long after
/// it are in. The feasibility study found 1 s about as good as offline smoothing; the deciding data for
/// a slow turn-back at the stretched elbow can come later (then the row is flagged).
pub const DEFAULT_LAG_S: f64 = 1.0;

/// Singular zones: |k2| or |k6| under this (metres) takes a row out of the programme.
/// Twice the flags' 10 mm: measured |k6| flickers near the threshold.
pub const ZONE_K_M: f64 = 0.020;

/// … and |S5| under this (sin 3°).
pub const ZONE_S5: f64 = 0.0523;

/// A zone also covers rows whose distance from it is under this many times the change of
/// that distance from the previous row: a fast pass can jump over a fixed zone.
pub const ZONE_RATE_FACTOR: f64 = 1.5;

/// Zones are widened by this many rows on each side.
pub const ZONE_WIDEN_ROWS: usize = 2;

/// Clean runs shorter than this (rows) are merged into the zones around them.
pub const MIN_RUN_ROWS: usize = 3;

/// … and so are clean runs shorter than this (seconds): a track's velocity needs some
/// time to be measured.
pub const MIN_SEGMENT_S: f64 = 0.2;

/// How many rows after a sample its zone test looks at (widening and merging; a short
/// clean run also waits for MIN_SEGMENT_S).
pub const CLASSIFY_ROWS: u64 = (ZONE_WIDEN_ROWS + MIN_RUN_ROWS) as u64;

/// The local fit at each end of a segment spans this much time, seconds (docs/tracking.md §2, measure 4:
/// ±0.5 s; 0.2 s was clearly worse).
pub const FIT_WINDOW_S: f64 = 0.5;

/// A row that does not steer, outside the zones, within this long (seconds) after the
/// last row that does is a hole in its segment rather than a gap.
pub const HOLE_MAX_S: f64 = 0.1;

/// At most this many rows enter a local fit (evenly thinned beyond): bounded cost at
/// any rate.
pub const FIT_MAX_ROWS: usize = 48;

/// Cost weights of θ1…θ6 (θ4 and θ6 also times sin²θ5; θ6 only from an encoder).
pub const JOINT_WEIGHTS: [f64; 6] = [1.0, 1.0, 1.0, 0.3, 0.3, 0.3];

/// What a row beyond the soft joint limits costs its label, (deg/s²)²·s.
pub const LIMIT_PENALTY: f64 = 1e9;

/// What a label other than the start's costs at the first segment.
const START_PENALTY: f64 = 1e20;

/// A pinned-out label.
const EXCLUDED: f64 = 1e30;

/// A gap longer than this (seconds) is not bridged by an acceleration term: the tracker
/// re-acquires after it.
pub const MAX_BRIDGE_S: f64 = 1.5;

/// A bridge whose best transition needs a larger rms acceleration than this (deg/s²) is
/// no path the arm took: the tracker re-acquires.
pub const REACQUIRE_ACCEL_DEG_S2: f64 = 20_000.0;

/// Re-acquisition breaks ties by the nearest pose, weighted this little per deg².
const REACQUIRE_POSE_WEIGHT: f64 = 1e-3;

/// Two labels whose costs after a bridge differ by less than this many standard
/// deviations of what the fits' noise makes of the costs are both within noise of the
/// path.
pub const AMBIGUITY_SIGMAS: f64 = 3.0;

/// … plus this fraction of the best bridge's own cost: the cubic is a model, and a path
/// it fits badly (two crossings inside one gap) cannot tell labels apart by less.
pub const AMBIGUITY_MODEL_FRACTION: f64 = 1.0;

/// Inside a segment, a label's θ1–θ3 moving by more than this between two rows (radians)
/// is a jump: the segment is split there and the labels bridged.
pub const SPLIT_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// A sample is due once a sample this little (seconds) short of its time plus the lag is
/// in: sample times are decimal fractions, and t + lag rounds.
pub const LAG_EPSILON_S: f64 = 1e-9;

/// At most this many samples wait for a decision, whatever their times (bounded memory).
pub const MAX_PENDING_ROWS: usize = 1 << 16;

const LABELS: usize = 8;

/// A gap, by the segments before and after it.
type GapKey = (Option<u64>, Option<u64>);

/// A label's track at one end of a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
struct End {
    time_s: f64,
    pos_deg: [f64; 6],
    vel_deg_s: [f64; 6],
    has_vel: bool,
    known: [bool; 6],
    s5_sq: f64,
    /// Standard deviations of the position and the velocity from the fit's residuals.
    pos_sd_deg: [f64; 6],
    vel_sd_deg_s: [f64; 6],
    /// One sample's scatter about the fit (for θ4, θ6 at |S5| = 1).
    row_sd_deg: [f64; 6],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Class {
    Pending,
    Node(u64),
    Gap,
}

/// What the smoother notes of a row waiting for its decision (its observation is kept
/// beside it, in `Smoother::observations`).
#[derive(Debug, Clone)]
struct PendingRow {
    /// The observation's time, seconds (read far more often than the rest of it).
    time_s: f64,
    class: Class,
    /// The raw zone tests (for ambiguity flags of gap rows).
    near_shoulder: bool,
    near_elbow: bool,
    near_wrist: bool,
    spread_outlier: bool,
    /// The shoulder and elbow zones (label bits) passed since the last segment was
    /// scored, when the row came in: the arm it is on is not known.
    arm_zones: usize,
    /// The row steers the path (and so the causal prediction once decided).
    steering: bool,
    /// The label written, when the row was decided before its class was known.
    emitted_label: Option<u8>,
}

#[derive(Debug, Clone)]
struct Segment {
    id: u64,
    first: u64,
    last: u64,
    t_first: f64,
    t_last: f64,
    closed: bool,
    start: Option<[End; LABELS]>,
    end: Option<[End; LABELS]>,
    violations: [u32; LABELS],
    scored: bool,
    /// Scored before a full FIT_WINDOW_S of its rows was in (a gap row before it was
    /// due): scored again once the window is full, unless its label is fixed by then.
    partial: bool,
    /// A chain's first segment, started from `--start`.
    from_start: bool,
    /// Bridge costs from the previous segment's labels (row A, column B).
    bridge: Option<Box<[[f64; LABELS]; LABELS]>>,
    /// What noise alone makes of each bridge cost.
    noise: Option<Box<[[f64; LABELS]; LABELS]>>,
    /// Starts afresh (no bridge from the previous segment).
    reacquire: bool,
    /// … because the data refuted the path (the decided label left its limits, or no
    /// bridge the arm could take joins it): the label it starts on is a guess.
    refuted: bool,
    /// A chain's first segment: what each label costs at the start.
    start_cost: [f64; LABELS],
    cost: [f64; LABELS],
    back: [u8; LABELS],
    committed: Option<usize>,
    ambiguous: Notes,
    /// Which zones (shoulder, elbow, wrist bits as in a label) the gap before it holds.
    zones_before: usize,
    /// The gap before it holds a row that does not steer (no fix, unreliable).
    blind_before: bool,
}

/// The smoother's state over one log.
#[derive(Debug, Clone)]
pub struct Smoother {
    limits: [[f64; 2]; 6],
    wrist_sin: f64,
    lag_s: f64,
    start: Start,
    rows: VecDeque<PendingRow>,
    /// The rows' observations, `observations.get(k)` that of `rows[k]`: apart, and in
    /// the blocks they came in, so that a block handed over is not copied.
    observations: Observations,
    /// Absolute index of `rows[0]`.
    base: u64,
    /// Absolute index of the next row pushed.
    next: u64,
    /// Rows before this one are emitted.
    emitted: u64,
    /// Rows before this one have their final class.
    classified: u64,
    /// Eligibility of the last rows, newest in bit 0.
    eligible_bits: u64,
    widened: u64,
    /// A clean run not yet long enough to be a segment: (first row, length).
    run: Option<(u64, usize)>,
    /// The last row that steers in the open segment or the run (holes come after it).
    last_steering: Option<u64>,
    segments: Queue<Segment>,
    next_segment: u64,
    newest_time_s: f64,
    /// The previous solved row's (|k2|, |k6|, min |S5|) and their last changes.
    prev_k: Option<([f64; 3], [f64; 3])>,
    /// The last emitted candidate (θ6's turn continues from it; re-acquisition after a
    /// reset starts near it).
    last: Option<Candidate>,
    /// The next segment starts a new chain: from the start, or re-acquiring.
    chain_from_start: bool,
    dirty: bool,
    /// The running typical spread of the rows that steer.
    typical_spread_m: Option<f64>,
    /// The next segment starts afresh (the decided label left its limits).
    reacquire_next: bool,
    /// The gap being written (the segments around it) and the label of its last row.
    gap_state: Option<(GapKey, usize)>,
    /// The greedy rule for rows far from any decided end, kept in step with what was
    /// written.
    fallback: Nearest,
    /// The decided path of the rows that steer, within FIT_WINDOW_S of the newest: what
    /// a row decided before its class is known is predicted from.
    history: VecDeque<Decided>,
    /// The last row in a shoulder or elbow zone, until a segment after it is scored.
    arm_uncertain_since: Option<u64>,
    /// Meanwhile, the kinds of those zones (label bits).
    arm_zones: usize,
    /// The zones of the gap rows since the last segment (label bits).
    gap_zones: usize,
    /// … and whether one of them does not steer.
    gap_blind: bool,
}

/// A short queue read by index far more often than it is pushed or popped (the
/// segments): a vector whose popped front is dropped in batches, once it is as long as
/// what is left (a `VecDeque` works out where an index wraps on every read; the rows
/// and the decided path stay in theirs, as a batch of those would be a long copy).
/// Reads as the slice of what is in it.
#[derive(Debug, Clone)]
struct Queue<T> {
    items: Vec<T>,
    /// The items before this one are popped.
    head: usize,
}

impl<T> Queue<T> {
    /// Popped items are dropped once there are at least this many.
    const DROP_MIN: usize = 64;

    fn new() -> Queue<T> {
        Queue {
            items: Vec::new(),
            head: 0,
        }
    }

    fn push_back(&mut self, item: T) {
        self.items.push(item);
    }

    fn front(&self) -> Option<&T> {
        self.first()
    }

    fn back(&self) -> Option<&T> {
        self.last()
    }

    fn pop_front(&mut self) {
        if self.head < self.items.len() {
            self.head += 1;
            if self.head >= Self::DROP_MIN && 2 * self.head >= self.items.len() {
                self.items.drain(..self.head);
                self.head = 0;
            }
        }
    }

    fn clear(&mut self) {
        self.items.clear();
        self.head = 0;
    }
}

impl<T> Deref for Queue<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.items[self.head..]
    }
}

impl<T> DerefMut for Queue<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.items[self.head..]
    }
}

/// The observations of the rows waiting for their decision, in the blocks they came in
/// (one is some 740 bytes: a block handed over is kept, not copied row by row into one
/// queue); the first `retired` of the front block are no longer waiting.
#[derive(Debug, Clone, Default)]
struct Observations {
    /// A few blocks at most (the lag's worth): a vector, read faster than a `VecDeque`.
    blocks: Vec<Vec<Observation>>,
    retired: usize,
    /// A block whose rows are all decided, kept for the solver to write the next
    /// block's observations over ([`Smoother::take_spent`]).
    spent: Option<Vec<Observation>>,
}

impl Observations {
    /// Observations pushed one at a time are kept in blocks of this many.
    const BLOCK_ROWS: usize = 1024;

    /// The observation of the `k`-th waiting row (as `VecDeque`'s index, a row that is
    /// not waiting is a bug).
    fn get(&self, k: usize) -> &Observation {
        let mut k = k + self.retired;
        for block in &self.blocks {
            if let Some(obs) = block.get(k) {
                return obs;
            }
            k -= block.len();
        }
        panic!("the observation of a row that is not waiting")
    }

    /// One more, copied (into the back block while it has room: a block handed over is
    /// not grown).
    fn push(&mut self, obs: &Observation) {
        match self.blocks.last_mut() {
            Some(block) if block.len() < block.capacity() => block.push(*obs),
            _ => {
                let mut block = Vec::with_capacity(Self::BLOCK_ROWS);
                block.push(*obs);
                self.blocks.push(block);
            }
        }
    }

    /// A block more, kept as it is.
    fn push_block(&mut self, block: Vec<Observation>) {
        if !block.is_empty() {
            self.blocks.push(block);
        }
    }

    /// The front row no longer waits; its block is dropped with its last row.
    fn pop_front(&mut self) {
        self.retired += 1;
        if self.blocks.first().is_some_and(|b| self.retired >= b.len()) {
            self.spent = Some(self.blocks.remove(0));
            self.retired = 0;
        }
    }
}

/// A decided row of the path: its time, joints and S5².
#[derive(Debug, Clone, Copy, PartialEq)]
struct Decided {
    time_s: f64,
    /// The candidate's θ1…θ6, radians, joint j known when bit j of `known` is set (θ6
    /// not when assumed): kept as they are, turned into degrees only by the few
    /// predictions that read them.
    theta_rad: [f64; 6],
    known: u8,
    s5_sq: f64,
}

impl Decided {
    /// θ(j+1), degrees, if known.
    fn theta_deg(&self, j: usize) -> Option<f64> {
        (self.known & (1 << j) != 0).then(|| self.theta_rad[j].to_degrees())
    }
}

impl Smoother {
    /// A smoother with the given lag (seconds; negative or non-finite values are 0).
    pub fn new(rig: &Rig, start: Start, lag_s: f64) -> Smoother {
        Smoother {
            limits: rig.robot.limits_rad,
            wrist_sin: rig.thresholds.wrist_sin,
            lag_s: if lag_s.is_finite() { lag_s.max(0.0) } else { 0.0 },
            start,
            rows: VecDeque::new(),
            observations: Observations::default(),
            base: 0,
            next: 0,
            emitted: 0,
            classified: 0,
            eligible_bits: u64::MAX,
            widened: 0,
            run: None,
            last_steering: None,
            segments: Queue::new(),
            next_segment: 0,
            newest_time_s: f64::NEG_INFINITY,
            prev_k: None,
            last: None,
            chain_from_start: true,
            dirty: false,
            typical_spread_m: None,
            reacquire_next: false,
            gap_state: None,
            fallback: Nearest::new(rig, start),
            history: VecDeque::new(),
            arm_uncertain_since: None,
            arm_zones: 0,
            gap_zones: 0,
            gap_blind: false,
        }
    }

    /// Takes the next sample; appends the outcomes now decided, in order.
    pub fn push(&mut self, obs: &Observation, out: &mut Vec<Outcome>) {
        self.observations.push(obs);
        self.take_next(out);
    }

    /// Takes the next samples, a block of them kept as it is; appends the outcomes now
    /// decided, in order.
    pub fn push_block(&mut self, observations: Vec<Observation>, out: &mut Vec<Outcome>) {
        let n = observations.len();
        self.observations.push_block(observations);
        for _ in 0..n {
            self.take_next(out);
        }
    }

    /// Makes the row of the next sample, whose observation is stored (after the
    /// waiting rows').
    fn take_next(&mut self, out: &mut Vec<Outcome>) {
        let time_s = self.obs(self.next).time_s;
        if time_s < self.newest_time_s {
            // Time ran backwards (logs joined end to end): decide everything so far and
            // start afresh.
            self.flush(out);
            self.prev_k = None;
        }
        let increasing = time_s > self.newest_time_s;
        self.newest_time_s = self.newest_time_s.max(time_s);
        // What the row's tests take from the observation.
        let obs = self.obs(self.next);
        let solved = obs.kind == Kind::Solved;
        // The wrist zone of the arm configuration being tracked: another arm
        // configuration's wrist singularity is no reason to stop steering. After a
        // shoulder or elbow zone, until a segment beyond it is scored, the arm is not
        // known: every arm configuration's wrist zone counts.
        let zone_k = solved.then(|| {
            let s5 = if self.arm_uncertain_since.is_some() {
                obs.s5_abs_min
            } else {
                let arm = self.arm_hint(obs);
                obs.candidate(arm)
                    .map_or(1.0, |c| if c.wrist.is_some() { c.s5.abs() } else { 1.0 })
            };
            [obs.k2_abs_m, obs.k6_abs_m, s5]
        });
        let spread_outlier = obs.reliability.steers && spread_outlier(obs.spread_m, self.typical_spread_m);
        // A row steers with every candidate (a fix and an orientation for each arm
        // configuration) and when `steers` says so.
        let has_all = solved && obs.candidates.len() == LABELS;
        let steering = has_all && steers(obs, self.typical_spread_m);
        let spread_m = obs.spread_m;
        // The row's tests are made, and the row is built once they are known.
        let (mut near_shoulder, mut near_elbow, mut near_wrist) = (false, false, false);
        let mut arm_zones = 0;
        if let Some(k) = zone_k {
            let (prev, prev_rate) = self.prev_k.unwrap_or((k, [0.0; 3]));
            let mut rate = [0.0; 3];
            for j in 0..3 {
                rate[j] = (k[j] - prev[j]).abs();
            }
            let near = |j: usize, zone: f64| k[j] < zone + ZONE_RATE_FACTOR * rate[j].max(prev_rate[j]);
            near_shoulder = near(0, ZONE_K_M);
            near_elbow = near(1, ZONE_K_M);
            near_wrist = near(2, ZONE_S5.max(self.wrist_sin));
            self.prev_k = Some((k, rate));
            if near_shoulder || near_elbow {
                if self.arm_uncertain_since.is_none() {
                    self.arm_zones = 0;
                }
                self.arm_uncertain_since = Some(self.next);
                self.arm_zones |= usize::from(near_shoulder) << 2 | usize::from(near_elbow) << 1;
            }
            if self.arm_uncertain_since.is_some() {
                arm_zones = self.arm_zones;
            }
        }
        if steering {
            self.typical_spread_m = Some(update_typical_spread(self.typical_spread_m, spread_m));
        }
        self.rows.push_back(PendingRow {
            time_s,
            class: Class::Pending,
            near_shoulder,
            near_elbow,
            near_wrist,
            spread_outlier,
            arm_zones,
            steering,
            emitted_label: None,
        });
        // Zones are widened; a row that does not steer outside them is a hole (see
        // `assemble`), not a zone.
        let eligible = increasing && !(near_shoulder || near_elbow || near_wrist);
        self.next += 1;
        self.eligible_bits = (self.eligible_bits << 1) | u64::from(eligible);
        // A row's widened class needs the ZONE_WIDEN_ROWS rows after it.
        while self.widened + (ZONE_WIDEN_ROWS as u64) < self.next {
            let mask = (1u64 << (2 * ZONE_WIDEN_ROWS + 1)) - 1;
            let clean = self.eligible_bits & mask == mask;
            let r = self.widened;
            self.widened += 1;
            self.assemble(r, clean);
        }
        self.decide(out, false);
    }

    /// The arm configuration (label with the wrist bit clear) the path is on, as far as
    /// is known when `obs` comes in.
    fn arm_hint(&self, obs: &Observation) -> usize {
        let newest = self.segments.iter().rev().find(|s| s.scored);
        let label = match newest {
            Some(s) => s.committed.unwrap_or_else(|| argmin(&s.cost)),
            None => match (&self.last, self.start) {
                (Some(c), _) => c.label(),
                (None, Start::Configuration(cfg)) => label_index(cfg.shoulder, cfg.elbow, cfg.wrist),
                (None, Start::Joints(j)) => nearest_label(obs, &j.map(Some)).unwrap_or(0),
            },
        };
        label & !1
    }

    /// Decides every sample still pending.
    /// A block of observations the smoother no longer needs, if one is spent: its
    /// memory, to be written over (see [`crate::pipeline::solve_block_over`]).
    pub fn take_spent(&mut self) -> Option<Vec<Observation>> {
        self.observations.spent.take()
    }

    pub fn finish(&mut self, out: &mut Vec<Outcome>) {
        self.flush(out);
    }

    fn flush(&mut self, out: &mut Vec<Outcome>) {
        while self.widened < self.next {
            // No rows follow: the missing ones count as clean.
            self.eligible_bits = (self.eligible_bits << 1) | 1;
            let mask = (1u64 << (2 * ZONE_WIDEN_ROWS + 1)) - 1;
            let clean = self.eligible_bits & mask == mask;
            let r = self.widened;
            self.widened += 1;
            self.assemble(r, clean);
        }
        self.end_run();
        self.close_open();
        self.classified = self.next;
        self.decide(out, true);
        self.eligible_bits = u64::MAX;
        // What comes after (time ran backwards) is a new chain, re-acquiring near the
        // last decision.
        self.chain_from_start = self.last.is_none();
        self.segments.clear();
        self.history.clear();
    }

    fn row(&self, r: u64) -> &PendingRow {
        &self.rows[(r - self.base) as usize]
    }

    fn row_mut(&mut self, r: u64) -> &mut PendingRow {
        &mut self.rows[(r - self.base) as usize]
    }

    /// Row `r`'s observation.
    fn obs(&self, r: u64) -> &Observation {
        self.observations.get((r - self.base) as usize)
    }

    /// Row `r`'s candidate of label `label`, if any.
    fn cand(&self, r: u64, label: usize) -> Option<&Candidate> {
        self.obs(r).candidate(label)
    }

    fn seg_pos(&self, id: u64) -> Option<usize> {
        let first = self.segments.front()?.id;
        let k = id.checked_sub(first)? as usize;
        (k < self.segments.len()).then_some(k)
    }

    /// Row `r`'s widened class is known: clean or not. Builds runs and segments.
    fn assemble(&mut self, r: u64, clean: bool) {
        // The start fixes the first solved sample, wherever it is: it is a segment of its
        // own, bridged to the first clean one.
        if self.chain_from_start && self.segments.is_empty() && self.run.is_none() && !self.obs(r).candidates.is_empty()
        {
            self.open_segment(r, 1, false);
            self.classified = r + 1;
            return;
        }
        // A row that does not steer, outside the zones and soon after a row that does, is
        // a hole in the segment or run around it: its own candidate of the segment's
        // label, no part of the fits, no reason to split (docs/tracking.md §2: a single
        // bad row no longer breaks a segment in two too short to be costed).
        let steering = self.row(r).steering;
        let t = self.row(r).time_s;
        let open = self.run.is_some() || self.segments.back().is_some_and(|s| !s.closed);
        let near_steering = self.last_steering.is_some_and(|l| t - self.row(l).time_s <= HOLE_MAX_S);
        if clean && !steering && open && near_steering {
            match &mut self.run {
                Some((_, len)) => *len += 1,
                None => {
                    if let Some(id) = self.segments.back().map(|s| s.id) {
                        self.row_mut(r).class = Class::Node(id);
                        self.classified = r + 1;
                    }
                }
            }
            return;
        }
        if !clean || !steering {
            self.end_run();
            self.close_open();
            self.row_mut(r).class = Class::Gap;
            self.note_gap_zones(r);
            self.classified = r + 1;
            return;
        }
        let prev = self.last_steering.replace(r);
        // An open segment goes on, unless a label jumps or its label leaves its limits.
        if let Some(seg) = self.segments.back()
            && !seg.closed
            && self.run.is_none()
        {
            let (id, last, committed) = (seg.id, seg.last, seg.committed);
            let jump = self.jumps(prev.unwrap_or(last), r);
            let stuck = committed.is_some_and(|l| self.obs(r).beyond_tolerance & (1 << l) != 0);
            if !jump && !stuck {
                self.extend(id, r);
                self.classified = r + 1;
                return;
            }
            self.close_open();
            self.last_steering = Some(r);
            self.run = Some((r, 1));
            self.reacquire_next |= stuck;
            return;
        }
        match &mut self.run {
            Some((first, len)) => {
                let (first, len) = (*first, *len);
                if prev.is_some_and(|p| self.jumps(p, r)) {
                    self.end_run();
                    self.last_steering = Some(r);
                    self.run = Some((r, 1));
                } else {
                    self.run = Some((first, len + 1));
                }
            }
            None => self.run = Some((r, 1)),
        }
        if let Some((first, len)) = self.run
            && len >= MIN_RUN_ROWS
            && self.row(r).time_s - self.row(first).time_s >= MIN_SEGMENT_S
        {
            self.run = None;
            let reacquire = std::mem::take(&mut self.reacquire_next);
            self.open_segment(first, len, reacquire);
            self.classified = r + 1;
        }
    }

    /// A too-short run ends: its rows are gaps.
    fn end_run(&mut self) {
        if self.run.is_some() {
            self.last_steering = None;
        }
        if let Some((first, len)) = self.run.take() {
            for r in first..first + len as u64 {
                self.row_mut(r).class = Class::Gap;
                self.note_gap_zones(r);
            }
            self.classified = first + len as u64;
        }
    }

    /// Whether some label's θ1–θ3 jump between rows `a` and `b`.
    fn jumps(&self, a: u64, b: u64) -> bool {
        let (ra, rb) = (&self.obs(a).arm_theta_rad, &self.obs(b).arm_theta_rad);
        // Nearly always every joint moved by less than SPLIT_RAD (< π), which the test
        // below passes without unwrapping: one pass without branches over the twelve
        // says so (NaN passes both).
        let mut moved = false;
        for (x, y) in ra.iter().zip(rb) {
            for j in 0..3 {
                moved |= (y[j] - x[j]).abs() > SPLIT_RAD;
            }
        }
        if !moved {
            return false;
        }
        // θ1–θ3 are the same for both wrist labels: one per arm configuration (NaN, no
        // candidate: never a jump).
        ra.iter().zip(rb).any(|(x, y)| {
            (0..3).any(|j| {
                // Both inside (or near) their limits: within two turns of each other.
                let mut d = (y[j] - x[j]).abs();
                while d > std::f64::consts::PI {
                    d = (d - std::f64::consts::TAU).abs();
                }
                d > SPLIT_RAD
            })
        })
    }

    fn open_segment(&mut self, first: u64, len: usize, reacquire: bool) {
        let id = self.next_segment;
        self.next_segment += 1;
        let t = self.row(first).time_s;
        self.segments.push_back(Segment {
            id,
            first,
            last: first,
            t_first: t,
            t_last: t,
            closed: false,
            start: None,
            end: None,
            violations: [0; LABELS],
            scored: false,
            partial: false,
            from_start: false,
            bridge: None,
            noise: None,
            reacquire,
            refuted: reacquire,
            start_cost: [0.0; LABELS],
            cost: [0.0; LABELS],
            back: [0; LABELS],
            committed: None,
            ambiguous: Notes::default(),
            zones_before: std::mem::take(&mut self.gap_zones),
            blind_before: std::mem::take(&mut self.gap_blind),
        });
        self.count_violations(id, first);
        self.row_mut(first).class = Class::Node(id);
        self.pin(id, first);
        for r in first + 1..first + len as u64 {
            self.extend(id, r);
        }
    }

    fn note_gap_zones(&mut self, r: u64) {
        let row = self.row(r);
        let blind = !row.steering;
        self.gap_zones |=
            usize::from(row.near_shoulder) << 2 | usize::from(row.near_elbow) << 1 | usize::from(row.near_wrist);
        self.gap_blind |= blind;
    }

    /// A segment whose row `r` was already written (decided causally) keeps its label.
    fn pin(&mut self, id: u64, r: u64) {
        let Some(l) = self.row(r).emitted_label else { return };
        let Some(k) = self.seg_pos(id) else { return };
        if self.segments[k].committed.is_none() {
            self.segments[k].committed = Some(usize::from(l));
            self.dirty = true;
        }
    }

    /// Adds a decided row to the path the causal prediction is fitted to.
    fn remember(&mut self, t: f64, c: &Candidate) {
        let assumed = if c.theta6_assumed { 1 << 5 } else { 0 };
        self.history.push_back(Decided {
            time_s: t,
            theta_rad: c.theta_rad,
            known: c.known & !assumed,
            s5_sq: c.s5 * c.s5,
        });
        while self.history.front().is_some_and(|d| t - d.time_s > FIT_WINDOW_S) {
            self.history.pop_front();
        }
    }

    /// The decided path carried on to time `t`: the local quadratic fit of the decided
    /// rows (the last FIT_WINDOW_S), its value and velocity at the newest, extrapolated
    /// at that velocity; with the spread of the prediction. `None` without a decided
    /// past near enough.
    fn predict(&self, t: f64) -> Option<([f64; 6], [bool; 6], [f64; 6])> {
        let newest = self.history.back()?;
        let t_eval = newest.time_s;
        if !(t >= t_eval && t - t_eval <= MAX_BRIDGE_S) {
            return None;
        }
        let n = self.history.len();
        let idx: Vec<usize> = if n > FIT_MAX_ROWS {
            (0..FIT_MAX_ROWS).map(|k| k * (n - 1) / (FIT_MAX_ROWS - 1)).collect()
        } else {
            (0..n).collect()
        };
        let taus: Vec<f64> = idx
            .iter()
            .map(|&k| (self.history[k].time_s - t_eval) / FIT_WINDOW_S)
            .collect();
        let kernel: Vec<f64> = taus
            .iter()
            .map(|x| (1.0 - x.abs().min(1.0).powi(3)).powi(3).max(1e-3))
            .collect();
        let plain = fit_weights(&taus, Some(&kernel));
        let wk: Vec<f64> = idx
            .iter()
            .zip(&kernel)
            .map(|(&k, w)| w * self.history[k].s5_sq)
            .collect();
        let wrist = fit_weights(&taus, Some(&wk));
        let dt = (t - t_eval).min(FIT_WINDOW_S);
        let mut pos = [0.0; 6];
        let mut known = [false; 6];
        let mut sd = [0.0; 6];
        for j in 0..6 {
            if newest.theta_deg(j).is_none() {
                continue;
            }
            let (weights, w) = if j == 3 || j == 5 {
                (&wrist, &wk)
            } else {
                (&plain, &kernel)
            };
            let fit = fit_track(
                idx.iter().map(|&k| self.history[k].theta_deg(j)),
                &taus,
                |k| w[k],
                weights,
                wrap_deg,
            );
            let vel = if weights.1.is_some() {
                fit.slope / FIT_WINDOW_S
            } else {
                0.0
            };
            pos[j] = fit.value + vel * dt;
            known[j] = true;
            // One row's scatter, growing with the extrapolation.
            sd[j] = fit.residual_var.sqrt() * (1.0 + dt / FIT_WINDOW_S);
        }
        Some((pos, known, sd))
    }

    /// The outcome of row `r` when it has no candidates to choose from.
    fn unsolved(&self, r: u64) -> Option<Outcome> {
        let obs = self.obs(r);
        match obs.kind {
            Kind::NoWristFix => Some(Outcome::NoWristFix),
            Kind::Unreachable(u) => Some(Outcome::Unreachable(u)),
            Kind::Solved if obs.candidates.is_empty() => Some(Outcome::NoWristFix),
            Kind::Solved => None,
        }
    }

    /// The greedy rule's choice for row `r`, which has candidates (its first if none is
    /// feasible).
    fn greedy(&mut self, r: u64) -> Candidate {
        let obs = self.observations.get((r - self.base) as usize);
        match self.fallback.select(obs) {
            Outcome::Solved(c) => c,
            _ => obs.candidates[0],
        }
    }

    /// Row `r` decided from the rows up to it: the candidate nearest the decided path
    /// carried on at its velocity (the greedy rule without a decided past).
    fn emit_causal(&mut self, r: u64) -> Outcome {
        if let Some(o) = self.unsolved(r) {
            return o;
        }
        let t = self.row(r).time_s;
        let current = self.last.map(|c| c.label());
        let mut chosen = match (self.predict(t), current) {
            (Some((pos, known, sd)), Some(current)) => {
                let hold4 = known[3].then_some(pos[3]);
                self.nearest_to_curve(r, &pos, &known, &sd, current, hold4)
            }
            _ => self.greedy(r),
        };
        chosen.notes.spread_outlier = self.row(r).spread_outlier;
        if let (Some(t6), Some(r6)) = (chosen.theta(5), self.last.and_then(|l| l.theta(5))) {
            chosen.set_theta(5, super::fit_to_limits(t6, self.limits[5], Some(r6)).0);
        }
        Outcome::Solved(chosen)
    }

    /// The candidate of row `r` nearest a curve point (`pos`, spread `sd`, degrees), with
    /// hysteresis: it keeps `current` unless another label is nearer by more than the
    /// curve's noise; θ4 held at `hold4` inside the wrist threshold; in a zone, another
    /// label within noise flags the row ambiguous.
    fn nearest_to_curve(
        &self,
        r: u64,
        pos: &[f64; 6],
        known: &[bool; 6],
        sd: &[f64; 6],
        current: usize,
        hold4: Option<f64>,
    ) -> Candidate {
        let (row, obs) = (self.row(r), self.obs(r));
        let noise_of = |c: &Candidate| -> f64 {
            (0..6)
                .filter(|&j| known[j])
                .map(|j| weight(j, c.s5 * c.s5) * sd[j] * sd[j])
                .sum()
        };
        let mut label = current;
        let held_d = obs
            .candidate(label)
            .map_or(f64::INFINITY, |c| curve_distance(c, pos, known));
        let mut best = (held_d, label);
        for o in &obs.candidates {
            let d = curve_distance(o, pos, known);
            if d < best.0 {
                best = (d, o.label());
            }
        }
        if best.1 != label
            && (held_d.is_infinite()
                || best.0
                    < held_d
                        - AMBIGUITY_SIGMAS
                            * AMBIGUITY_SIGMAS
                            * noise_of(obs.candidate(best.1).unwrap_or(&obs.candidates[0])))
        {
            label = best.1;
        }
        let mut c = *obs.candidate(label).unwrap_or(&obs.candidates[0]);
        if c.wrist_singular
            && let Some(h) = hold4
        {
            c = c.held(h.to_radians(), &self.limits);
        }
        if row.near_shoulder || row.near_elbow || row.near_wrist {
            let noise = noise_of(&c);
            let dc = curve_distance(&c, pos, known);
            for o in &obs.candidates {
                let d = o.label() ^ c.label();
                if d != 0 && curve_distance(o, pos, known) - dc < AMBIGUITY_SIGMAS * AMBIGUITY_SIGMAS * noise {
                    c.notes.shoulder_ambiguous |= d & 4 != 0;
                    c.notes.elbow_ambiguous |= d & 2 != 0;
                    c.notes.wrist_ambiguous |= d & 1 != 0 && c.wrist.is_some();
                }
            }
        }
        c
    }

    fn count_violations(&mut self, id: u64, r: u64) {
        let beyond = self.obs(r).beyond_tolerance;
        let Some(k) = self.seg_pos(id) else { return };
        let seg = &mut self.segments[k];
        // The labels beyond the soft limits, one set bit each: a few a row at most.
        let mut bits = beyond;
        while bits != 0 {
            if let Some(n) = seg.violations.get_mut(bits.trailing_zeros() as usize) {
                *n += 1;
            }
            bits &= bits - 1;
        }
        if beyond != 0 && seg.scored {
            self.dirty = true;
        }
    }

    fn extend(&mut self, id: u64, r: u64) {
        let t = self.row(r).time_s;
        self.row_mut(r).class = Class::Node(id);
        if !self.row(r).steering {
            // A hole (see `assemble`).
            return;
        }
        self.pin(id, r);
        self.count_violations(id, r);
        let Some(k) = self.seg_pos(id) else { return };
        let seg = &mut self.segments[k];
        seg.last = r;
        seg.t_last = t;
        let full = seg.t_last - seg.t_first >= FIT_WINDOW_S;
        if full && (!seg.scored || seg.partial && seg.committed.is_none()) {
            self.score(id);
        }
    }

    fn close_open(&mut self) {
        let Some(seg) = self.segments.back() else { return };
        if seg.closed {
            return;
        }
        self.last_steering = None;
        let id = seg.id;
        let (first, last, t_last) = (seg.first, seg.last, seg.t_last);
        let end = self.fit(first, last, t_last, false);
        let k = self.segments.len() - 1;
        self.segments[k].end = Some(end);
        self.segments[k].closed = true;
        if !self.segments[k].scored {
            self.score(id);
        }
    }

    /// The local quadratic fit of every label's track over the rows of `first..=last`
    /// within FIT_WINDOW_S of `t_eval` (at the segment's start or end).
    fn fit(&self, first: u64, last: u64, t_eval: f64, at_start: bool) -> [End; LABELS] {
        let mut idx: Vec<u64> = Vec::new();
        if at_start {
            let mut r = first;
            while r <= last && r >= self.base && self.row(r).time_s - t_eval <= FIT_WINDOW_S {
                // Holes (rows that do not steer) are no part of the fit.
                if r == first || self.row(r).steering {
                    idx.push(r);
                }
                r += 1;
            }
        } else {
            let mut r = last;
            loop {
                if r < self.base || t_eval - self.row(r).time_s > FIT_WINDOW_S {
                    break;
                }
                if r == first || self.row(r).steering {
                    idx.push(r);
                }
                if r == first {
                    break;
                }
                r -= 1;
            }
            idx.reverse();
        }
        if idx.is_empty() {
            // Every row of the end was already dropped (the pending-row cap): no track.
            return [End {
                time_s: t_eval,
                pos_deg: [0.0; 6],
                vel_deg_s: [0.0; 6],
                has_vel: false,
                known: [false; 6],
                s5_sq: 0.0,
                pos_sd_deg: [0.0; 6],
                vel_sd_deg_s: [0.0; 6],
                row_sd_deg: [0.0; 6],
            }; LABELS];
        }
        if idx.len() > FIT_MAX_ROWS {
            let n = idx.len();
            let keep: Vec<u64> = (0..FIT_MAX_ROWS)
                .map(|k| idx[k * (n - 1) / (FIT_MAX_ROWS - 1)])
                .collect();
            idx = keep;
        }
        // The fit's value and slope at t_eval are linear in the samples: weights α, β
        // from the times alone, shared by every label and θ1–θ3, θ5. θ4's (and θ6's)
        // noise grows like 1/|S5|: their samples are weighted by S5² (per arm
        // configuration, the same for both wrists).
        let taus: Vec<f64> = idx
            .iter()
            .map(|&r| (self.row(r).time_s - t_eval) / FIT_WINDOW_S)
            .collect();
        // A tricube kernel in time: a local fit, so that a track bending towards a
        // singularity does not bias the value and velocity at the end.
        let kernel: Vec<f64> = taus
            .iter()
            .map(|t| (1.0 - t.abs().min(1.0).powi(3)).powi(3).max(1e-3))
            .collect();
        let plain = fit_weights(&taus, Some(&kernel));
        // θ4's (and θ6's) noise grows like 1/|S5|: their samples are weighted by S5² (per
        // arm configuration, the same for both wrists).
        let wrist_w: Vec<Vec<f64>> = (0..LABELS)
            .step_by(2)
            .map(|l| {
                idx.iter()
                    .map(|&r| self.cand(r, l).map_or(0.0, |c| c.s5 * c.s5))
                    .collect()
            })
            .collect();
        let wrist_weighted: Vec<_> = wrist_w
            .iter()
            .map(|w| {
                let kw: Vec<f64> = w.iter().zip(&kernel).map(|(a, b)| a * b).collect();
                fit_weights(&taus, Some(&kw))
            })
            .collect();
        // The noise weights of joint j of label l (None: all 1).
        let noise_w = |j: usize, l: usize| (j == 3 || j == 5).then(|| &wrist_w[l / 2][..]);
        let eval_row = if at_start { idx[0] } else { *idx.last().unwrap_or(&last) };
        std::array::from_fn(|l| {
            let mut end = End {
                time_s: t_eval,
                pos_deg: [0.0; 6],
                vel_deg_s: [0.0; 6],
                has_vel: plain.1.is_some(),
                known: [false; 6],
                s5_sq: 0.0,
                pos_sd_deg: [0.0; 6],
                vel_sd_deg_s: [0.0; 6],
                row_sd_deg: [0.0; 6],
            };
            if let Some(c) = self.cand(eval_row, l) {
                end.s5_sq = c.s5 * c.s5;
                for j in 0..6 {
                    end.known[j] = c.theta(j).is_some() && (j < 5 || !c.theta6_assumed);
                }
            }
            for j in 0..6 {
                if !end.known[j] {
                    continue;
                }
                let weights = if j == 3 || j == 5 {
                    &wrist_weighted[l / 2]
                } else {
                    &plain
                };
                let extra = |k: usize| noise_w(j, l).map_or(1.0, |w| weights_of(w, k));
                let fit = fit_track(
                    idx.iter().map(|&r| self.cand(r, l).and_then(|c| c.theta(j))),
                    &taus,
                    |k| kernel[k] * extra(k),
                    weights,
                    wrap_pi,
                );
                let (p, v) = (fit.value, fit.slope);
                // The residuals' variance (weighted like the fit) → the spread of p and v.
                if idx.len() > 3 {
                    let var = fit.residual_var;
                    let (sa, sb) = (
                        norm_sq_over(&weights.0, noise_w(j, l)),
                        weights.1.as_ref().map_or(0.0, |b| norm_sq_over(b, noise_w(j, l))),
                    );
                    end.pos_sd_deg[j] = (var * sa).sqrt().to_degrees();
                    end.row_sd_deg[j] = var.sqrt().to_degrees();
                    end.vel_sd_deg_s[j] = ((var * sb).sqrt() / FIT_WINDOW_S).to_degrees();
                }
                end.pos_deg[j] = p.to_degrees();
                end.vel_deg_s[j] = (v / FIT_WINDOW_S).to_degrees();
            }
            end
        })
    }

    /// The Viterbi step of segment `id`: its start fit, its bridge from the previous
    /// segment, its costs.
    fn score(&mut self, id: u64) {
        let Some(k) = self.seg_pos(id) else { return };
        let (first, last, t_first) = {
            let s = &self.segments[k];
            (s.first, s.last, s.t_first)
        };
        if self.arm_uncertain_since.is_some_and(|u| first > u) {
            self.arm_uncertain_since = None;
        }
        let start = self.fit(first, last, t_first, true);
        let prev_end = if k > 0 { self.segments[k - 1].end } else { None };
        let mut reacquire = self.segments[k].reacquire || prev_end.is_none();
        let mut bridge = Box::new([[0.0; LABELS]; LABELS]);
        let mut noise = Box::new([[0.0; LABELS]; LABELS]);
        if let Some(pe) = &prev_end {
            let gap = t_first - pe[0].time_s;
            if gap > 0.0 && gap <= MAX_BRIDGE_S {
                for a in 0..LABELS {
                    for b in 0..LABELS {
                        bridge[a][b] = bridge_cost(&pe[a], &start[b]);
                        noise[a][b] = bridge_noise(&pe[a], &start[b]);
                    }
                }
                // The committed (or best) predecessor's best continuation.
                let pc = &self.segments[k - 1].cost;
                let pbest = (0..LABELS).min_by(|&x, &y| pc[x].total_cmp(&pc[y])).unwrap_or(0);
                let best = bridge[pbest].iter().copied().fold(f64::INFINITY, f64::min);
                if (best / gap).sqrt() > REACQUIRE_ACCEL_DEG_S2 {
                    reacquire = true;
                    self.segments[k].refuted = true;
                }
            } else {
                reacquire = true;
                // A gap too long to bridge, every row of it seen and steering, through a
                // shoulder or elbow zone: the arm passed a singularity (or two) the
                // programme cannot bridge, and the label after it is a guess. After a
                // blackout the pose the arm was left in is trusted.
                let seg = &mut self.segments[k];
                seg.refuted |= gap > MAX_BRIDGE_S && seg.zones_before & 6 != 0 && !seg.blind_before;
            }
            if reacquire {
                for a in 0..LABELS {
                    for b in 0..LABELS {
                        bridge[a][b] = REACQUIRE_POSE_WEIGHT * pose_distance(&pe[a], &start[b]);
                    }
                }
            }
        }
        let rescore = self.segments[k].scored;
        let from_start = if rescore {
            self.segments[k].from_start
        } else {
            prev_end.is_none() && self.chain_from_start
        };
        if from_start {
            self.chain_from_start = false;
        }
        let start_cost: [f64; LABELS] = if prev_end.is_none() {
            self.chain_start_cost(first, from_start)
        } else {
            [0.0; LABELS]
        };
        let seg = &mut self.segments[k];
        seg.start = Some(start);
        seg.bridge = prev_end.map(|_| bridge);
        seg.noise = prev_end.map(|_| noise);
        seg.reacquire = reacquire && !from_start;
        seg.scored = true;
        seg.from_start = from_start;
        seg.partial = !seg.closed && seg.t_last - seg.t_first < FIT_WINDOW_S;
        seg.start_cost = start_cost;
        self.dirty = true;
        self.recompute();
    }

    /// The first segment of a chain: the start configuration or joints, or (after a
    /// reset) the nearest pose to the last decision.
    fn chain_start_cost(&self, first: u64, from_start: bool) -> [f64; LABELS] {
        let mut cost = [START_PENALTY; LABELS];
        if from_start {
            match self.start {
                Start::Configuration(cfg) => cost[label_index(cfg.shoulder, cfg.elbow, cfg.wrist)] = 0.0,
                Start::Joints(j) => {
                    let reference = j.map(Some);
                    if let Some(l) = nearest_label(self.obs(first), &reference) {
                        cost[l] = 0.0;
                    }
                }
            }
        } else if let Some(last) = &self.last {
            for (l, c) in cost.iter_mut().enumerate() {
                if let Some(cand) = self.cand(first, l) {
                    *c = REACQUIRE_POSE_WEIGHT * plain_distance_deg2(&cand.joints(), &last.joints());
                }
            }
        } else {
            cost = [0.0; LABELS];
        }
        cost
    }

    /// Costs and back-pointers of every scored segment from its predecessor (committed
    /// labels pinned), and the ambiguity of each bridge.
    fn recompute(&mut self) {
        if !self.dirty {
            return;
        }
        self.dirty = false;
        for k in 0..self.segments.len() {
            if !self.segments[k].scored {
                break;
            }
            let mut cost = self.segments[k].start_cost;
            let mut back = [0u8; LABELS];
            if let (Some(bridge), true) = (&self.segments[k].bridge, k > 0) {
                let pc = self.segments[k - 1].cost;
                for b in 0..LABELS {
                    let (mut best, mut arg) = (f64::INFINITY, 0usize);
                    for a in 0..LABELS {
                        if pc[a] >= EXCLUDED {
                            continue;
                        }
                        let c = pc[a] + bridge[a][b];
                        if c < best {
                            (best, arg) = (c, a);
                        }
                    }
                    cost[b] = best;
                    back[b] = arg as u8;
                }
            }
            let carried = if k > 0 {
                let a = self.segments[k - 1].ambiguous;
                usize::from(a.shoulder_ambiguous) << 2
                    | usize::from(a.elbow_ambiguous) << 1
                    | usize::from(a.wrist_ambiguous)
            } else {
                0
            };
            let seg = &mut self.segments[k];
            for (c, &v) in cost.iter_mut().zip(&seg.violations) {
                *c = (*c + LIMIT_PENALTY * f64::from(v)).min(EXCLUDED);
            }
            if let Some(c) = seg.committed {
                for (b, x) in cost.iter_mut().enumerate() {
                    if b != c {
                        *x = EXCLUDED;
                    }
                }
            }
            if seg.committed.is_none() {
                // Ambiguity: the best label and any other within noise of it after a
                // bridge (what noise makes of both bridges, plus a fraction of the best
                // bridge's own cost: the cubic is a model).
                let b1 = argmin(&cost);
                let mut amb = 0usize;
                if let (Some(noise), Some(br), false) = (&seg.noise, &seg.bridge, seg.reacquire) {
                    let n1 = noise[usize::from(back[b1])][b1];
                    let bridge_best = br[usize::from(back[b1])][b1];
                    for b in (0..LABELS).filter(|&b| b != b1) {
                        let yardstick = n1 + noise[usize::from(back[b])][b];
                        if cost[b] - cost[b1]
                            < AMBIGUITY_SIGMAS * AMBIGUITY_SIGMAS * yardstick + AMBIGUITY_MODEL_FRACTION * bridge_best
                        {
                            amb |= b ^ b1;
                        }
                    }
                }
                // Starting afresh where the data refuted the path, the labels compete on
                // the new data alone, and a singularity-free stretch fits every label's
                // track as well as any other: only the joint limits refute a label, the
                // nearest pose is a guess (after a blackout it is the pose the arm was
                // left in, and is trusted).
                if seg.reacquire && seg.refuted {
                    for b in (0..LABELS).filter(|&b| b != b1) {
                        if cost[b] - cost[b1] < 0.5 * LIMIT_PENALTY {
                            amb |= b ^ b1;
                        }
                    }
                }
                // A branch left ambiguous before stays so until a zone of its kind is
                // bridged again: the mirror path explains the data as well as ever.
                if seg.bridge.is_some() && !seg.reacquire {
                    amb |= carried & !seg.zones_before;
                }
                seg.ambiguous = Notes {
                    shoulder_ambiguous: amb & 4 != 0,
                    elbow_ambiguous: amb & 2 != 0,
                    wrist_ambiguous: amb & 1 != 0,
                    ..Notes::default()
                };
            }
            seg.cost = cost;
            seg.back = back;
        }
    }

    /// The label of segment position `k` on the best path back from the newest scored
    /// segment.
    fn traced(&mut self, k: usize) -> usize {
        self.recompute();
        let mut newest = k;
        while newest + 1 < self.segments.len() && self.segments[newest + 1].scored {
            newest += 1;
        }
        let mut label = argmin(&self.segments[newest].cost);
        let mut j = newest;
        while j > k {
            label = usize::from(self.segments[j].back[label]);
            j -= 1;
        }
        label
    }

    /// Fixes segment position `k`'s label (its rows are being written).
    fn commit(&mut self, k: usize) -> usize {
        if let Some(c) = self.segments[k].committed {
            return c;
        }
        if !self.segments[k].scored {
            let id = self.segments[k].id;
            self.score(id);
        }
        let label = self.traced(k);
        self.segments[k].committed = Some(label);
        self.dirty = true;
        self.recompute();
        label
    }

    /// Emits every due row.
    fn decide(&mut self, out: &mut Vec<Outcome>, all: bool) {
        while self.emitted < self.next {
            let r = self.emitted;
            let t = self.row(r).time_s;
            let due = all || self.newest_time_s >= t + self.lag_s - LAG_EPSILON_S || self.rows.len() > MAX_PENDING_ROWS;
            if !due {
                break;
            }
            // Exactly the lag: a row whose class is not known yet (its zone test wants
            // rows that are not in) is decided causally.
            let outcome = if r < self.classified {
                self.emit(r)
            } else {
                self.emit_causal(r)
            };
            if let Outcome::Solved(c) = &outcome {
                self.last = Some(*c);
                self.fallback.follow(c);
                let causal = r >= self.classified;
                let row = self.row_mut(r);
                if causal {
                    row.emitted_label = Some(c.label() as u8);
                }
                // Rows in a zone do not steer the prediction either: across a zone it is
                // carried on from the clean rows before it, like a bridge.
                if row.steering && !(row.near_shoulder || row.near_elbow || row.near_wrist) {
                    self.remember(t, c);
                }
            }
            out.push(outcome);
            self.emitted += 1;
            self.retire();
        }
    }

    /// Drops rows and segments no longer needed.
    fn retire(&mut self) {
        while let Some(front) = self.rows.front() {
            // A row not yet classified is still needed by the zone test.
            if self.base >= self.emitted || self.base >= self.classified {
                break;
            }
            let needed = match front.class {
                Class::Node(id) => self.seg_pos(id).is_some_and(|k| {
                    let s = &self.segments[k];
                    // The start fit, and the end fit of an open segment, need their rows.
                    !s.scored || !s.closed && s.t_last - front.time_s <= FIT_WINDOW_S
                }),
                _ => false,
            };
            if needed && self.rows.len() <= MAX_PENDING_ROWS {
                break;
            }
            self.rows.pop_front();
            self.observations.pop_front();
            self.base += 1;
        }
        while self.segments.len() >= 2 && self.segments[1].committed.is_some() && self.segments[0].last < self.base {
            self.segments.pop_front();
        }
    }

    /// The outcome of row `r`.
    fn emit(&mut self, r: u64) -> Outcome {
        if let Some(o) = self.unsolved(r) {
            return o;
        }
        let (class, spread_outlier) = {
            let row = self.row(r);
            (row.class, row.spread_outlier)
        };
        let mut chosen = match class {
            Class::Node(id) => match self.seg_pos(id) {
                Some(k) => {
                    let label = self.commit(k);
                    let seg = &self.segments[k];
                    let mut notes = seg.ambiguous;
                    notes.reacquired = seg.reacquire && r == seg.first;
                    let obs = self.obs(r);
                    let mut c = *obs.candidate(label).unwrap_or(&obs.candidates[0]);
                    c.notes = notes;
                    c
                }
                None => self.gap_choice(r),
            },
            _ => self.gap_choice(r),
        };
        chosen.notes.spread_outlier = spread_outlier;
        // θ6's range spans more than a turn: continue from the last row's (every other
        // joint's range is less than a turn, its value in it unique).
        if let (Some(t6), Some(r6)) = (chosen.theta(5), self.last.and_then(|l| l.theta(5))) {
            chosen.set_theta(5, super::fit_to_limits(t6, self.limits[5], Some(r6)).0);
        }
        Outcome::Solved(chosen)
    }

    /// A gap row: the candidate nearest the cubic between the decided ends.
    fn gap_choice(&mut self, r: u64) -> Candidate {
        let t = self.row(r).time_s;
        // The segments before and after the row.
        let mut before = None;
        let mut after = None;
        for (k, s) in self.segments.iter().enumerate() {
            if s.last < r {
                before = Some(k);
            } else if s.first > r && after.is_none() {
                after = Some(k);
            }
        }
        if let Some(k) = after
            && !self.segments[k].scored
        {
            let id = self.segments[k].id;
            self.score(id);
        }
        let a = before.map(|k| {
            let l = self.commit(k);
            (l, self.segments[k].end.map(|e| e[l]))
        });
        let b = after.map(|k| {
            let l = self.traced(k);
            let s = &self.segments[k];
            (l, s.start.map(|e| e[l]), s.ambiguous, s.reacquire)
        });
        // The curve, and θ4 where it is held: inside the wrist threshold θ4 is what the
        // ends say, interpolated linearly (their velocities say little about θ4 there).
        // The curve, its spread, and θ4 where it is held: inside the wrist threshold θ4 is
        // what the ends say, interpolated linearly (their velocities say little about θ4
        // there).
        let spread = |e: &End, t: f64| -> [f64; 6] {
            std::array::from_fn(|j| {
                let dt = (t - e.time_s).abs();
                (e.pos_sd_deg[j] + e.vel_sd_deg_s[j] * dt).hypot(e.row_sd_deg[j])
            })
        };
        type Curve = ([f64; 6], [bool; 6], [f64; 6]);
        let (curve, hold4): (Option<Curve>, Option<f64>) = match (a.and_then(|x| x.1), b.and_then(|x| x.1)) {
            (Some(e0), Some(e1)) if e1.time_s - e0.time_s <= MAX_BRIDGE_S && !b.is_some_and(|x| x.3) => {
                let u = ((t - e0.time_s) / (e1.time_s - e0.time_s)).clamp(0.0, 1.0);
                let h = e0.pos_deg[3] + u * wrap_deg(e1.pos_deg[3] - e0.pos_deg[3]);
                let (s0, s1) = (spread(&e0, t), spread(&e1, t));
                let (pos, known) = hermite(&e0, &e1, t);
                (
                    Some((pos, known, std::array::from_fn(|j| s0[j].min(s1[j])))),
                    (e0.known[3] && e1.known[3]).then_some(h),
                )
            }
            // No bridge: carry on the nearer end, if it is near.
            (Some(e0), Some(e1)) if e1.time_s - t < t - e0.time_s && e1.time_s - t <= FIT_WINDOW_S => {
                let (pos, known) = extrapolate(&e1, t);
                (Some((pos, known, spread(&e1, t))), e1.known[3].then_some(e1.pos_deg[3]))
            }
            (Some(e0), _) if t - e0.time_s <= FIT_WINDOW_S => {
                let (pos, known) = extrapolate(&e0, t);
                (Some((pos, known, spread(&e0, t))), e0.known[3].then_some(e0.pos_deg[3]))
            }
            (None, Some(e1)) if e1.time_s - t <= FIT_WINDOW_S => {
                let (pos, known) = extrapolate(&e1, t);
                (Some((pos, known, spread(&e1, t))), e1.known[3].then_some(e1.pos_deg[3]))
            }
            _ => (None, None),
        };
        let mut new_gap_state = None;
        let mut chosen = match curve {
            Some((pos, known, sd)) => {
                // The candidate nearest the curve, with hysteresis: a gap row keeps the
                // label of the row before it (at first the decided label before the gap)
                // unless another is nearer by more than the curve's noise — branches
                // that are close inside a zone do not flicker.
                let key = (before.map(|k| self.segments[k].id), after.map(|k| self.segments[k].id));
                let current = match self.gap_state {
                    Some((k, l)) if k.0 == key.0 => Some(l),
                    _ => a.map(|x| x.0).or(b.map(|x| x.0)),
                };
                let c = self.nearest_to_curve(r, &pos, &known, &sd, current.unwrap_or(0), hold4);
                new_gap_state = Some((key, c.label()));
                c
            }
            // Far from any decided end (a long zone, a blackout, the start): the greedy
            // rule, following what was written. In a zone, or after a shoulder or elbow
            // zone that no bridge has crossed yet, that is a guess between the branches
            // that meet there: no path to tell them apart.
            None => {
                let mut c = self.greedy(r);
                let row = &self.rows[(r - self.base) as usize];
                c.notes.shoulder_ambiguous |= row.near_shoulder || row.arm_zones & 4 != 0;
                c.notes.elbow_ambiguous |= row.near_elbow || row.arm_zones & 2 != 0;
                c.notes.wrist_ambiguous |= row.near_wrist && c.wrist.is_some();
                c
            }
        };
        if new_gap_state.is_some() {
            self.gap_state = new_gap_state;
        }
        // A row still on the branch decided before the gap is as ambiguous as that
        // branch; the segment after it says what the branch it leads to is.
        let before_amb = before
            .zip(a)
            .filter(|(_, (l, _))| *l == chosen.label())
            .map(|(k, _)| self.segments[k].ambiguous);
        for amb in before_amb.into_iter().chain(b.map(|x| x.2)) {
            chosen.notes.shoulder_ambiguous |= amb.shoulder_ambiguous;
            chosen.notes.elbow_ambiguous |= amb.elbow_ambiguous;
            chosen.notes.wrist_ambiguous |= amb.wrist_ambiguous;
        }
        chosen
    }
}

/// The label of the smallest cost.
fn argmin(cost: &[f64; LABELS]) -> usize {
    (0..LABELS).min_by(|&x, &y| cost[x].total_cmp(&cost[y])).unwrap_or(0)
}

/// Weights α (value), β (slope, per unit of τ) and γ (curvature) at τ = 0 of the
/// (weighted) least-squares quadratic through samples at `taus` (a line with two, a
/// constant with one).
fn fit_weights(taus: &[f64], weights: Option<&[f64]>) -> FitWeights {
    let n = taus.len();
    let w = |k: usize| weights.map_or(1.0, |w| w[k]);
    let phi = |t: f64| nalgebra::Vector3::new(1.0, t, t * t);
    let used = (0..n).filter(|&k| w(k) > 0.0).count();
    if used >= 3 {
        let mut m = nalgebra::Matrix3::<f64>::zeros();
        for (k, &t) in taus.iter().enumerate() {
            m += w(k) * phi(t) * phi(t).transpose();
        }
        // Samples bunched in time make the quadratic ill-posed: then a line.
        if m.determinant().abs() > 1e-12 * m.norm().powi(3)
            && let Some(inv) = m.try_inverse()
            && inv.iter().all(|x| x.is_finite())
        {
            let (r0, r1, r2) = (inv.row(0).transpose(), inv.row(1).transpose(), inv.row(2).transpose());
            let alpha = taus.iter().enumerate().map(|(k, &t)| w(k) * r0.dot(&phi(t))).collect();
            let beta = taus.iter().enumerate().map(|(k, &t)| w(k) * r1.dot(&phi(t))).collect();
            let gamma = taus.iter().enumerate().map(|(k, &t)| w(k) * r2.dot(&phi(t))).collect();
            return (alpha, Some(beta), gamma);
        }
    }
    if used >= 2 {
        let sw: f64 = (0..n).map(w).sum();
        let mean = taus.iter().enumerate().map(|(k, t)| w(k) * t).sum::<f64>() / sw;
        let sxx: f64 = taus.iter().enumerate().map(|(k, t)| w(k) * (t - mean).powi(2)).sum();
        if sxx > 1e-12 {
            let alpha = taus
                .iter()
                .enumerate()
                .map(|(k, &t)| w(k) * (1.0 / sw - mean * (t - mean) / sxx))
                .collect();
            let beta = taus.iter().enumerate().map(|(k, &t)| w(k) * (t - mean) / sxx).collect();
            return (alpha, Some(beta), vec![0.0; n]);
        }
    }
    // One sample (or all at one time): the nearest sample's value, no slope.
    let k = (0..n)
        .filter(|&k| w(k) > 0.0 || used == 0)
        .min_by(|&a, &b| taus[a].abs().total_cmp(&taus[b].abs()))
        .unwrap_or(0);
    let mut alpha = vec![0.0; n];
    if n > 0 {
        alpha[k] = 1.0;
    }
    (alpha, None, vec![0.0; n])
}

/// The weights α, β, γ of [`fit_weights`].
type FitWeights = (Vec<f64>, Option<Vec<f64>>, Vec<f64>);

/// One joint's local quadratic fit at τ = 0 (docs/tracking.md §2, measure 4).
struct TrackFit {
    value: f64,
    /// Per unit of τ; 0 without a slope.
    slope: f64,
    /// The residuals' variance per unit weight (0 with three samples or fewer).
    residual_var: f64,
}

/// Fits the samples `values` (one per τ of `taus`; unwrapped along the track with `wrap`,
/// a missing value repeating the last) with the fit weights `fw`; the residuals are
/// weighted by `w`.
fn fit_track(
    values: impl Iterator<Item = Option<f64>>,
    taus: &[f64],
    w: impl Fn(usize) -> f64,
    fw: &FitWeights,
    wrap: fn(f64) -> f64,
) -> TrackFit {
    let (alpha, beta, gamma) = fw;
    let mut ys = [0.0; FIT_MAX_ROWS];
    let (mut prev, mut p, mut v, mut c2) = (None::<f64>, 0.0, 0.0, 0.0);
    for (k, x) in values.take(FIT_MAX_ROWS).enumerate() {
        let x = x.or(prev).unwrap_or(0.0);
        let y = match prev {
            Some(q) => q + wrap(x - q),
            None => x,
        };
        prev = Some(y);
        ys[k] = y;
        p += alpha[k] * y;
        c2 += gamma[k] * y;
        if let Some(b) = beta {
            v += b[k] * y;
        }
    }
    let n = taus.len().min(FIT_MAX_ROWS);
    let mut residual_var = 0.0;
    if n > 3 {
        let wsum: f64 = (0..n).map(&w).sum();
        let mut ss = 0.0;
        for (k, &tau) in taus.iter().take(n).enumerate() {
            ss += w(k) * (ys[k] - p - v * tau - c2 * tau * tau).powi(2);
        }
        residual_var = ss / wsum.max(1e-300) * n as f64 / (n - 3) as f64;
    }
    TrackFit {
        value: p,
        slope: v,
        residual_var,
    }
}

fn weights_of(w: &[f64], k: usize) -> f64 {
    w.get(k).copied().unwrap_or(0.0)
}

/// Σ c²/w over the samples: the variance factor of a weighted estimate c·y whose
/// samples have variance σ²/w (`w` the samples' noise weights, `None`: all 1).
fn norm_sq_over(c: &[f64], w: Option<&[f64]>) -> f64 {
    c.iter()
        .enumerate()
        .map(|(k, &x)| {
            let w = w.map_or(1.0, |w| weights_of(w, k));
            if w > 0.0 { x * x / w } else { 0.0 }
        })
        .sum()
}

/// The weight of joint `j` between two track ends.
fn weight(j: usize, s5_sq: f64) -> f64 {
    match j {
        3 | 5 => JOINT_WEIGHTS[j] * s5_sq,
        _ => JOINT_WEIGHTS[j],
    }
}

/// ∫ a² dt of the cubic joining two track ends, summed over the joints with weights
/// (deg, s).
fn bridge_cost(e0: &End, e1: &End) -> f64 {
    let t = e1.time_s - e0.time_s;
    if t <= 0.0 {
        return 0.0;
    }
    let s5_sq = 0.5 * (e0.s5_sq + e1.s5_sq);
    let mut cost = 0.0;
    for j in 0..6 {
        if !(e0.known[j] && e1.known[j]) {
            continue;
        }
        let dp = wrap_deg(e1.pos_deg[j] - e0.pos_deg[j]);
        let chord = dp / t;
        let v0 = if e0.has_vel { e0.vel_deg_s[j] } else { chord };
        let v1 = if e1.has_vel { e1.vel_deg_s[j] } else { chord };
        let d = dp - v0 * t;
        let e = v1 - v0;
        cost += weight(j, s5_sq) * (12.0 * d * d - 12.0 * d * e * t + 4.0 * e * e * t * t) / (t * t * t);
    }
    cost
}

/// What noise alone makes [`bridge_cost`] of, from the ends' spreads: the yardstick
/// of ambiguity.
fn bridge_noise(e0: &End, e1: &End) -> f64 {
    let t = e1.time_s - e0.time_s;
    if t <= 0.0 {
        return 0.0;
    }
    let s5_sq = 0.5 * (e0.s5_sq + e1.s5_sq);
    let mut cost = 0.0;
    for j in 0..6 {
        if !(e0.known[j] && e1.known[j]) {
            continue;
        }
        let sv0 = if e0.has_vel { e0.vel_sd_deg_s[j] } else { 0.0 };
        let sv1 = if e1.has_vel { e1.vel_sd_deg_s[j] } else { 0.0 };
        let sd2 = e0.pos_sd_deg[j].powi(2) + e1.pos_sd_deg[j].powi(2) + (sv0 * t).powi(2);
        let se2 = sv0 * sv0 + sv1 * sv1;
        cost += weight(j, s5_sq) * (12.0 * sd2 + 4.0 * se2 * t * t) / (t * t * t);
    }
    cost
}

/// Weighted squared distance of two track ends' positions, deg².
fn pose_distance(e0: &End, e1: &End) -> f64 {
    let s5_sq = 0.5 * (e0.s5_sq + e1.s5_sq);
    (0..6)
        .filter(|&j| e0.known[j] && e1.known[j])
        .map(|j| weight(j, s5_sq) * wrap_deg(e1.pos_deg[j] - e0.pos_deg[j]).powi(2))
        .sum()
}

fn wrap_deg(x: f64) -> f64 {
    wrap_pi(x.to_radians()).to_degrees()
}

/// The cubic joining two track ends, at time `t` (degrees), per joint.
fn hermite(e0: &End, e1: &End, t: f64) -> ([f64; 6], [bool; 6]) {
    let span = e1.time_s - e0.time_s;
    let u = if span > 0.0 {
        ((t - e0.time_s) / span).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (h00, h10, h01, h11) = (
        2.0 * u * u * u - 3.0 * u * u + 1.0,
        u * u * u - 2.0 * u * u + u,
        -2.0 * u * u * u + 3.0 * u * u,
        u * u * u - u * u,
    );
    let mut pos = [0.0; 6];
    let mut known = [false; 6];
    for j in 0..6 {
        known[j] = e0.known[j] && e1.known[j];
        if !known[j] {
            continue;
        }
        let p0 = e0.pos_deg[j];
        let p1 = p0 + wrap_deg(e1.pos_deg[j] - p0);
        let chord = if span > 0.0 { (p1 - p0) / span } else { 0.0 };
        let v0 = if e0.has_vel { e0.vel_deg_s[j] } else { chord };
        let v1 = if e1.has_vel { e1.vel_deg_s[j] } else { chord };
        pos[j] = h00 * p0 + h10 * span * v0 + h01 * p1 + h11 * span * v1;
    }
    (pos, known)
}

/// A track end carried on at its velocity for at most FIT_WINDOW_S, then held.
fn extrapolate(e: &End, t: f64) -> ([f64; 6], [bool; 6]) {
    let dt = (t - e.time_s).clamp(-FIT_WINDOW_S, FIT_WINDOW_S);
    let mut pos = e.pos_deg;
    if e.has_vel {
        for (p, v) in pos.iter_mut().zip(e.vel_deg_s) {
            *p += v * dt;
        }
    }
    (pos, e.known)
}

/// Weighted squared distance of a candidate from a point of the curve, deg².
fn curve_distance(c: &Candidate, pos: &[f64; 6], known: &[bool; 6]) -> f64 {
    let s5_sq = c.s5 * c.s5;
    (0..6)
        .filter(|&j| known[j])
        .filter_map(|j| Some(weight(j, s5_sq) * wrap_deg(c.theta(j)?.to_degrees() - pos[j]).powi(2)))
        .sum()
}

/// Plain squared wrapped distance over θ1–θ5 (θ6 only from an encoder), deg².
fn plain_distance_deg2(a: &[Option<f64>; 6], b: &[Option<f64>; 6]) -> f64 {
    (0..5)
        .filter_map(|j| Some(wrap_pi(a[j]? - b[j]?).to_degrees().powi(2)))
        .sum()
}

/// The label of the candidate nearest `reference` (θ1–θ5, θ6 too with an encoder).
fn nearest_label(obs: &Observation, reference: &[Option<f64>; 6]) -> Option<usize> {
    let n = if obs.encoder { 6 } else { 5 };
    obs.candidates
        .iter()
        .map(|c| {
            let d: f64 = (0..n)
                .filter_map(|j| Some(wrap_pi(c.theta(j)? - reference[j]?).powi(2)))
                .sum();
            (d, c.label())
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map(|x| x.1)
}
