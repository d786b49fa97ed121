//! Tracking against the truth: joint trajectories → the library's forward model and count
//! model (`ulmd::simulate`) → the pipeline with a given tracker → labels compared with
//! the true configuration of each row. Shared by the tracking tests and
//! `examples/tracking_figures.rs` (which prints the figures of issue 7).

#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use ulmd::kinematics::{Joints, configuration_of, k2_of, k6_of};
use ulmd::pipeline::{Exec, process_log};
use ulmd::rig::Rig;
use ulmd::select::{Start, Tracker, TrackerKind, label_index};
use ulmd::simulate::{CountModel, Settings, TruthSample, log_header};
use ulmd::stages::Sample;
use ulmd::trajectory::{Row, Status};

/// A label is not defined where the truth is this near its singularity (metres; the
/// rig's flag thresholds): at the shoulder axis, the stretched elbow.
pub const TRUTH_SINGULAR_K_M: f64 = 0.010;

/// … and at the wrist (|S5|, sin 2°).
pub const TRUTH_SINGULAR_S5: f64 = 0.0349;

/// A run of this many wrong rows with status `ok` is "stuck" (issue 7).
pub const STUCK_ROWS: usize = 25;

/// A joint trajectory sampled at `rate_hz` for `duration_s`.
pub fn sampled(f: &dyn Fn(f64) -> Joints, rate_hz: f64, duration_s: f64) -> Vec<(f64, Joints)> {
    ulmd::simulate::times(rate_hz, duration_s).map(|t| (t, f(t))).collect()
}

/// The samples of a count log made from a joint trajectory, with Gaussian count noise σ
/// and the given seed; `edit` may change the counts of any row (outliers).
pub fn samples(
    rig: &Rig,
    traj: &[(f64, Joints)],
    noise_counts: f64,
    seed: u64,
    edit: &dyn Fn(usize, &mut Sample),
) -> Vec<Sample> {
    let settings = Settings {
        temp_c: 20.0,
        temp_drift_c_per_s: 0.0,
        noise_counts,
        blockages: Vec::new(),
        theta6_column: false,
        seed,
        multipath: None,
        log_temp_error_c: 0.0,
    };
    let mut model = CountModel::new(rig, &settings).unwrap();
    let mut text = log_header(&rig.log, false);
    for &(t, j) in traj {
        model.line(&mut text, &TruthSample::from_joints(rig, t, j));
    }
    let mut r = ulmd::log::LogReader::new(text.as_bytes(), "test".into(), rig, false).unwrap();
    let mut out = Vec::new();
    r.read_block(&mut out, usize::MAX).unwrap();
    for (k, s) in out.iter_mut().enumerate() {
        edit(k, s);
    }
    out
}

/// Runs the pipeline with a tracker started from the true first joints.
pub fn track(rig: &Rig, traj: &[(f64, Joints)], samples: &[Sample], kind: TrackerKind) -> Vec<Row> {
    track_lag(rig, traj, samples, kind, ulmd::select::smooth::DEFAULT_LAG_S)
}

/// [`track`] with the smoother's lag, seconds.
pub fn track_lag(rig: &Rig, traj: &[(f64, Joints)], samples: &[Sample], kind: TrackerKind, lag_s: f64) -> Vec<Row> {
    let start = Start::Joints(traj[0].1);
    process_log(rig, samples, Tracker::with(rig, start, kind, lag_s), Exec::Sequential)
}

/// How a row's labels compare with the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Not solved, or every label undefined at the truth.
    Skip,
    Right,
    Wrong,
}

/// Compares the labels that are defined at the truth.
pub fn verdict(rig: &Rig, row: &Row, truth: &Joints) -> Verdict {
    let (Some(s), Some(e)) = (row.shoulder, row.elbow) else {
        return Verdict::Skip;
    };
    let c = configuration_of(&rig.robot, truth);
    let k2 = k2_of(&rig.robot, truth).abs();
    let k6 = k6_of(&rig.robot, truth).abs();
    let s5 = truth[4].sin().abs();
    let mut wrong = false;
    if k2 >= TRUTH_SINGULAR_K_M {
        wrong |= s != c.shoulder;
        if k6 >= TRUTH_SINGULAR_K_M {
            wrong |= e != c.elbow;
        }
    }
    if s5 >= TRUTH_SINGULAR_S5
        && let Some(w) = row.wrist
    {
        wrong |= w != c.wrist;
    }
    if wrong { Verdict::Wrong } else { Verdict::Right }
}

/// The figures of one log or of many.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Figures {
    pub logs: usize,
    /// Solved rows with status ok whose labels could be compared.
    pub unflagged: usize,
    /// … of which on a wrong branch.
    pub wrong_unflagged: usize,
    /// Logs with a run of STUCK_ROWS wrong rows with status ok (issue 7: "stays on a
    /// wrong branch … with status ok"): flagged rows on a wrong branch neither count
    /// nor end a run, a right row ends it.
    pub stuck_logs: usize,
    /// The last solved row on the true branch.
    pub ends_right: usize,
}

impl Figures {
    pub fn add(&mut self, o: &Figures) {
        self.logs += o.logs;
        self.unflagged += o.unflagged;
        self.wrong_unflagged += o.wrong_unflagged;
        self.stuck_logs += o.stuck_logs;
        self.ends_right += o.ends_right;
    }

    /// Wrong rows among the unflagged, percent.
    pub fn wrong_pct(&self) -> f64 {
        100.0 * self.wrong_unflagged as f64 / self.unflagged.max(1) as f64
    }
}

/// The figures of one tracked log.
pub fn figures(rig: &Rig, rows: &[Row], traj: &[(f64, Joints)]) -> Figures {
    assert_eq!(rows.len(), traj.len());
    let mut f = Figures {
        logs: 1,
        ..Figures::default()
    };
    let (mut run, mut longest) = (0, 0);
    let mut last = Verdict::Skip;
    for (row, (_, truth)) in rows.iter().zip(traj) {
        let v = verdict(rig, row, truth);
        if v != Verdict::Skip {
            last = v;
        }
        let ok = row.status == Status::Ok;
        match v {
            Verdict::Wrong if ok => run += 1,
            Verdict::Wrong | Verdict::Skip => {}
            Verdict::Right => run = 0,
        }
        longest = longest.max(run);
        if ok && v != Verdict::Skip {
            f.unflagged += 1;
            f.wrong_unflagged += usize::from(v == Verdict::Wrong);
        }
    }
    f.stuck_logs = usize::from(longest >= STUCK_ROWS);
    f.ends_right = usize::from(last == Verdict::Right);
    f
}

/// The label index of the truth at the end of a trajectory.
pub fn true_label(rig: &Rig, j: &Joints) -> usize {
    let c = configuration_of(&rig.robot, j);
    label_index(c.shoulder, c.elbow, c.wrist)
}

/// A random smooth joint trajectory: each joint a sinusoid about a random centre, with a
/// random amplitude, frequency (0.05–0.5 Hz) and phase, inside the joint limits with a
/// 5° margin; free to cross every singularity.
pub fn random_trajectory(rig: &Rig, seed: u64) -> impl Fn(f64) -> Joints + use<> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let margin = 5f64.to_radians();
    let params: [(f64, f64, f64, f64); 6] = std::array::from_fn(|j| {
        let [lo, hi] = rig.robot.limits_rad[j];
        let (lo, hi) = (lo + margin, hi - margin);
        let c: f64 = rng.random_range(lo..hi);
        let room = (c - lo).min(hi - c).min(100f64.to_radians());
        let a: f64 = rng.random_range(0.0..room.max(1e-6));
        let f: f64 = rng.random_range(0.05..0.5);
        let p: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        (c, a, f, p)
    });
    move |t: f64| params.map(|(c, a, f, p)| c + a * (std::f64::consts::TAU * f * t + p).sin())
}

/// A joint trajectory of time.
pub type Path = fn(f64) -> Joints;

fn deg(j: [f64; 6]) -> Joints {
    j.map(f64::to_radians)
}

/// θ3 from −50° to −140° in 3 s: through the stretched elbow (−92.5°) at 30°/s.
pub fn elbow_pass(t: f64) -> Joints {
    deg([20.0 + 3.0 * t, 30.0, -50.0 - 30.0 * t, 30.0, -45.0, 20.0])
}

/// θ2 from 80° to 155° in 3 s at θ3 = −140°: the wrist centre over the shoulder axis
/// (k2 = 0 near θ2 = 114°).
pub fn shoulder_pass(t: f64) -> Joints {
    deg([20.0, 80.0 + 25.0 * t, -140.0, 30.0, -45.0, 20.0])
}

/// θ5 from −25° to +26° in 3 s: through the wrist singularity.
pub fn wrist_pass(t: f64) -> Joints {
    deg([20.0 + 3.0 * t, 30.0, -140.0 + 3.0 * t, 30.0, -25.0 + 17.0 * t, 20.0])
}

/// The verdict of the last row whose labels can be compared.
pub fn ends_right(rig: &Rig, rows: &[Row], traj: &[(f64, Joints)]) -> bool {
    rows.iter()
        .zip(traj)
        .map(|(r, (_, j))| verdict(rig, r, j))
        .rfind(|v| *v != Verdict::Skip)
        == Some(Verdict::Right)
}

/// The three passes of the scenario tests, by name.
pub const SCENARIOS: [(&str, Path); 3] = [
    ("elbow", elbow_pass),
    ("shoulder", shoulder_pass),
    ("wrist", wrist_pass),
];
