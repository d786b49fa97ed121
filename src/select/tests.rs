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

use crate::kinematics::{Elbow, Shoulder, Wrist};
use crate::rig::Rig;
use crate::stages::arm::{ArmSolution, wrap_pi};
use crate::stages::wrist::{solve_wrist, solve_wrist_held};

/// A synthetic observation: eight candidates with the given joints (degrees) per label,
/// |k2|, |k6| and a spread; all feasible unless `outside` names a label.
fn obs(t: f64, joints: impl Fn(usize) -> [f64; 6], k2_m: f64, k6_m: f64, outside: Option<usize>) -> Observation {
    let candidates = (0..8)
        .map(|l| {
            let cfg = label_configuration(l);
            let j = joints(l);
            Candidate {
                shoulder: cfg.shoulder,
                elbow: cfg.elbow,
                wrist: Some(cfg.wrist),
                theta_rad: j.map(f64::to_radians),
                known: 0b111_111,
                feasible: outside != Some(l),
                within_tolerance: outside != Some(l),
                s5: j[4].to_radians().sin(),
                wrist_singular: false,
                theta4_held: false,
                theta6_assumed: true,
                notes: Notes::default(),
            }
        })
        .collect();
    let mut o = Observation {
        time_s: t,
        kind: Kind::Solved,
        candidates,
        reliability: Reliability {
            inconsistent_ranges: false,
            receiver_rejected: false,
            steers: true,
        },
        k2_abs_m: k2_m,
        k6_abs_m: k6_m,
        s5_abs_min: 0.7,
        encoder: false,
        spread_m: 0.001,
        by_label: [u8::MAX; 8],
        beyond_tolerance: 0,
        arm_theta_rad: [[f64::NAN; 3]; 4],
    };
    o.index_candidates();
    o
}

/// Eight well separated branches about a smooth path: label l's joints are the path's
/// plus 40° × l on θ1 (so every label is a smooth track of its own).
fn separated(path: [f64; 6]) -> impl Fn(usize) -> [f64; 6] {
    move |l| {
        let mut j = path;
        j[0] += 40.0 * l as f64 - 140.0;
        j
    }
}

fn smooth_path(t: f64) -> [f64; 6] {
    [20.0 * t.sin(), 30.0 + 10.0 * t, -140.0, 30.0, -45.0, -30.0]
}

fn run(tracker: &mut Tracker, observations: Vec<Observation>) -> Vec<Outcome> {
    let mut out = Vec::new();
    for o in &observations {
        tracker.push(o, &mut out);
    }
    tracker.finish(&mut out);
    out
}

fn labels(out: &[Outcome]) -> Vec<usize> {
    out.iter()
        .map(|o| match o {
            Outcome::Solved(c) => c.label(),
            _ => usize::MAX,
        })
        .collect()
}

fn start_label(l: usize) -> Start {
    Start::Configuration(label_configuration(l))
}

#[test]
fn a_sample_is_decided_once_the_lag_has_passed() {
    let rig = Rig::default();
    let rate_hz = 100.0;
    let lag_s = 0.5;
    let mut t = Tracker::with(&rig, Start::default(), TrackerKind::Smooth, lag_s);
    let mut out = Vec::new();
    for k in 0..300 {
        let time = k as f64 / rate_hz;
        t.push(&obs(time, separated(smooth_path(time)), 0.3, 0.3, None), &mut out);
        // Decided: the samples at least the lag before the newest, never more (±1 for
        // the rounding of the times).
        let expect = (k as i64 + 1 - (lag_s * rate_hz).round() as i64).max(0) as usize;
        assert!(
            out.len() + 1 >= expect && out.len() <= expect + 1,
            "after {k}: {} decided, {expect} due",
            out.len()
        );
    }
    t.finish(&mut out);
    assert_eq!(out.len(), 300);
    assert!(labels(&out).iter().all(|&l| l == 0), "the start's label throughout");
}

#[test]
fn the_start_configuration_holds_on_a_clean_path() {
    let rig = Rig::default();
    for l in [0, 3, 5, 6] {
        let mut t = Tracker::with(&rig, start_label(l), TrackerKind::Smooth, 1.0);
        let out = run(
            &mut t,
            (0..200)
                .map(|k| obs(k as f64 * 0.02, separated(smooth_path(k as f64 * 0.02)), 0.3, 0.3, None))
                .collect(),
        );
        assert!(labels(&out).iter().all(|&x| x == l), "start {l}");
    }
}

/// Two elbow branches (labels 0 and 2) meeting at t = 1 s: θ3 on label 0 is −92.5 + |v(t−1)|,
/// on label 2 −92.5 − |v(t−1)|. The arm's θ3 = −92.5 + v(t − 1) passes through: label 2
/// before, label 0 after. The others stay far away.
fn elbow_pass(t: f64, v_deg_s: f64) -> Observation {
    let u = v_deg_s * (t - 1.0);
    let joints = move |l: usize| -> [f64; 6] {
        let mut j = [20.0, 30.0 + 5.0 * t, -92.5, 30.0, -45.0, -30.0];
        match l {
            0 => j[2] += u.abs(),
            2 => j[2] -= u.abs(),
            _ => {
                j[0] += 40.0 * l as f64 - 140.0;
                j[2] += u;
            }
        }
        j
    };
    // |k6| ≈ d4 · |θ3 − θ3_stretched|.
    let k6 = 0.4331 * u.to_radians().abs();
    obs(t, joints, 0.3, k6, None)
}

#[test]
fn a_steady_pass_through_the_stretched_elbow_is_followed_not_reversed() {
    let rig = Rig::default();
    for rate_hz in [20.0, 50.0, 200.0] {
        let observations = |_| {
            (0..(2.0 * rate_hz) as usize)
                .map(|k| elbow_pass(k as f64 / rate_hz, 30.0))
                .collect::<Vec<_>>()
        };
        let mut smooth = Tracker::with(&rig, start_label(2), TrackerKind::Smooth, 1.0);
        let l = labels(&run(&mut smooth, observations(())));
        assert_eq!(l[0], 2);
        assert_eq!(
            *l.last().unwrap(),
            0,
            "{rate_hz} Hz: the smoother ends on the branch after the pass"
        );
        // The greedy rule assumes a turn-back and stays (issue 7): this test can fail.
        let mut nearest = Tracker::with(&rig, start_label(2), TrackerKind::Nearest, 1.0);
        let l = labels(&run(&mut nearest, observations(())));
        assert_eq!(*l.last().unwrap(), 2, "{rate_hz} Hz: nearest turns back");
    }
}

#[test]
fn a_row_that_does_not_steer_is_bridged_and_keeps_its_own_candidate() {
    let rig = Rig::default();
    let mut observations: Vec<Observation> = (0..150)
        .map(|k| obs(k as f64 * 0.02, separated(smooth_path(k as f64 * 0.02)), 0.3, 0.3, None))
        .collect();
    // Row 70: a wild measurement (all candidates 25° off, the label 0 candidate where
    // label 1's would be) from inconsistent ranges.
    let bad = &mut observations[70];
    bad.reliability = Reliability {
        inconsistent_ranges: true,
        receiver_rejected: false,
        steers: false,
    };
    for c in &mut bad.candidates {
        c.theta_rad[0] += 25f64.to_radians();
    }
    bad.index_candidates();
    let mut t = Tracker::with(&rig, start_label(0), TrackerKind::Smooth, 1.0);
    let out = run(&mut t, observations.clone());
    assert!(labels(&out).iter().all(|&l| l == 0));
    let Outcome::Solved(c) = out[70] else { panic!() };
    assert_eq!(
        c.theta(0),
        bad_theta(&observations[70], 0),
        "its own candidate is reported"
    );
}

fn bad_theta(o: &Observation, label: usize) -> Option<f64> {
    o.candidates
        .iter()
        .find(|c| c.label() == label)
        .and_then(|c| c.theta(0))
}

#[test]
fn after_a_long_blackout_the_tracker_reacquires() {
    let rig = Rig::default();
    let mut observations = Vec::new();
    for k in 0..400 {
        let t = k as f64 * 0.02;
        // A slow path: over the blackout the pose moves less than the branches are apart.
        let mut p = smooth_path(t);
        p[0] = 5.0 * t.sin();
        let mut o = obs(t, separated(p), 0.3, 0.3, None);
        if (2.0..5.0).contains(&t) {
            o.kind = Kind::NoWristFix;
            o.candidates.clear();
        }
        observations.push(o);
    }
    let mut t = Tracker::with(&rig, start_label(0), TrackerKind::Smooth, 1.0);
    let out = run(&mut t, observations);
    let first_after = (0..400).find(|&k| k as f64 * 0.02 >= 5.0).unwrap();
    let flagged: Vec<usize> = (first_after..400)
        .filter(|&k| matches!(out[k], Outcome::Solved(c) if c.notes.reacquired))
        .collect();
    // The first row of the new stretch (the zone around the blackout is a few rows).
    assert_eq!(flagged.len(), 1, "{flagged:?}");
    assert!(flagged[0] < first_after + smooth::CLASSIFY_ROWS as usize);
    assert!(
        labels(&out[first_after..]).iter().all(|&l| l == 0),
        "nearest the pose before the blackout"
    );
    assert!(matches!(out[first_after - 1], Outcome::NoWristFix));
}

#[test]
fn a_label_beyond_its_joint_limits_is_left() {
    let rig = Rig::default();
    // Start on label 1, which leaves its limits after 1 s; label 0 is a smooth track
    // that joins it (they meet at 1 s in a wrist zone).
    let mut observations = Vec::new();
    for k in 0..200 {
        let t = k as f64 * 0.02;
        let u = 20.0 * (t - 1.0);
        let joints = move |l: usize| -> [f64; 6] {
            let mut j = [20.0, 30.0 + 5.0 * t, -140.0, 30.0, -45.0 + u, -30.0];
            match l {
                0 => j[4] = -45.0 + u.abs(),
                1 => j[4] = -45.0 - u.abs(),
                _ => j[0] += 40.0 * l as f64 - 140.0,
            }
            j
        };
        let outside = (t > 1.2).then_some(1);
        let mut o = obs(t, joints, 0.3, 0.3, outside);
        o.s5_abs_min = (u.abs().to_radians()).sin();
        // The wrist zone of labels 0 and 1 is where they meet.
        for c in &mut o.candidates {
            if c.label() <= 1 {
                c.s5 = if c.label() == 0 {
                    0.001 + u.abs().to_radians().sin()
                } else {
                    -(0.001 + u.abs().to_radians().sin())
                };
            }
        }
        observations.push(o);
    }
    let mut t = Tracker::with(&rig, start_label(1), TrackerKind::Smooth, 1.0);
    let out = run(&mut t, observations);
    let l = labels(&out);
    assert_eq!(l[0], 1);
    assert_eq!(*l.last().unwrap(), 0, "{l:?}");
}

#[test]
fn time_running_backwards_or_standing_still_is_no_panic() {
    let rig = Rig::default();
    let times = [
        0.0, 0.02, 0.04, 0.04, 0.03, 1.0, 0.5, 0.51, 0.52, 0.53, 0.54, 0.55, 0.56,
    ];
    for kind in [TrackerKind::Smooth, TrackerKind::Nearest] {
        let mut t = Tracker::with(&rig, start_label(0), kind, 1.0);
        let out = run(
            &mut t,
            times
                .iter()
                .map(|&x| obs(x, separated(smooth_path(x)), 0.3, 0.3, None))
                .collect(),
        );
        assert_eq!(out.len(), times.len());
        assert!(labels(&out).iter().all(|&l| l == 0), "{kind:?}");
    }
}

#[test]
fn holding_theta4_keeps_the_approach_vector_the_fju_found() {
    // Candidate::held against the FJU itself (eqns 64–74 with θ4 given).
    let rig = Rig::default();
    let arm = ArmSolution {
        shoulder: Shoulder::Right,
        elbow: Elbow::Above,
        theta_rad: [0.3, 0.6, -2.4],
    };
    for (t4, t5, t6) in [(0.5, -0.03, 0.2), (1.5, 0.02, -1.0), (-2.0, -0.5, 0.4)] {
        let pose = crate::kinematics::t06(&rig.robot, &[0.3, 0.6, -2.4, t4, t5, t6]);
        let r: nalgebra::Matrix3<f64> = pose.fixed_view::<3, 3>(0, 0).into();
        let free = solve_wrist(&arm, &r)[if t5 < 0.0 { 0 } else { 1 }];
        let c = Candidate {
            shoulder: Shoulder::Right,
            elbow: Elbow::Above,
            wrist: Some(free.wrist),
            theta_rad: [0.3, 0.6, -2.4, free.theta_rad[0], free.theta_rad[1], free.theta_rad[2]],
            known: 0b111_111,
            feasible: true,
            within_tolerance: true,
            s5: free.s5,
            wrist_singular: true,
            theta4_held: false,
            theta6_assumed: false,
            notes: Notes::default(),
        };
        for h in [t4 + 0.1, t4 - 0.7, t4 + 2.0] {
            let held = c.held(h, &rig.robot.limits_rad);
            let fju = solve_wrist_held(&arm, &r, h)[0];
            assert!(wrap_pi(held.theta(3).unwrap() - h).abs() < 1e-12);
            assert!(
                wrap_pi(held.theta(4).unwrap() - fju.theta_rad[1]).abs() < 1e-9,
                "θ5 {held:?} vs {fju:?}"
            );
            assert_eq!(held.wrist, Some(if fju.s5 > 0.0 { Wrist::Flip } else { Wrist::NoFlip }));
            assert!(held.theta4_held);
        }
    }
}

/// The elbow pass of [`elbow_pass`] at 50 Hz for 2 s, 30°/s: decisions on both sides of
/// a bridge.
fn elbow_pass_log() -> Vec<Observation> {
    (0..100).map(|k| elbow_pass(k as f64 / 50.0, 30.0)).collect()
}

/// Row `k` made unreliable in one of the four ways, with every candidate 25° off on θ1
/// (a wild measurement: label l's candidate lands near label l + 1's track).
fn spoil(o: &mut Observation, how: usize) {
    for c in &mut o.candidates {
        c.theta_rad[0] += 25f64.to_radians();
    }
    match how {
        0 => {
            o.reliability = Reliability {
                inconsistent_ranges: false,
                receiver_rejected: true,
                steers: false,
            }
        }
        1 => {
            o.reliability = Reliability {
                inconsistent_ranges: true,
                receiver_rejected: false,
                steers: false,
            }
        }
        // Far above the log's typical spread (1 mm).
        2 => o.spread_m = 0.05,
        _ => {
            o.kind = Kind::NoWristFix;
            o.candidates.clear();
        }
    }
    o.index_candidates();
}

#[test]
fn a_row_that_does_not_steer_leaves_its_neighbours_decisions_unchanged() {
    let rig = Rig::default();
    let clean = elbow_pass_log();
    let run_smoother = |observations: Vec<Observation>| {
        let mut t = Tracker::with(&rig, start_label(2), TrackerKind::Smooth, 1.0);
        run(&mut t, observations)
    };
    let reference = run_smoother(clean.clone());
    // The pass is followed: the arm starts on label 2 and ends on label 0.
    assert_eq!(labels(&reference)[0], 2);
    assert_eq!(*labels(&reference).last().unwrap(), 0);
    // Rows in clean stretches on both sides, just before the elbow zone and inside it.
    for row in [10, 30, 44, 50, 56, 75, 95] {
        for how in 0..4 {
            let mut observations = clean.clone();
            spoil(&mut observations[row], how);
            let spoiled = observations[row];
            let out = run_smoother(observations);
            for (k, (o, r)) in out.iter().zip(&reference).enumerate() {
                if k != row {
                    assert_eq!(o, r, "row {k}, with row {row} spoiled ({how})");
                }
            }
            match (&out[row], how) {
                (Outcome::NoWristFix, 3) => {}
                (Outcome::Solved(c), 0..=2) => {
                    // Its own candidate; outside the zone, of the label its neighbours are
                    // on (inside, the one nearest the bridge, a wild row's may be another).
                    let own = spoiled.candidate(c.label()).unwrap();
                    assert_eq!(c.theta_rad, own.theta_rad, "row {row} ({how})");
                    let Outcome::Solved(r) = &reference[row] else { panic!() };
                    if !(40..=60).contains(&row) {
                        assert_eq!(c.label(), r.label(), "row {row} ({how})");
                    }
                    assert_eq!(c.notes.spread_outlier, how == 2, "row {row} ({how}): {:?}", c.notes);
                }
                (o, _) => panic!("row {row} ({how}): {o:?}"),
            }
        }
    }
}

#[test]
fn blocks_of_observations_are_decided_as_the_same_rows_pushed_one_at_a_time() {
    let rig = Rig::default();
    // A pass through the elbow zone, then time running backwards into a clean path.
    let mut log = elbow_pass_log();
    log.extend((0..60).map(|k| {
        let x = 0.5 + k as f64 / 50.0;
        obs(x, separated(smooth_path(x)), 0.3, 0.3, None)
    }));
    for kind in [TrackerKind::Smooth, TrackerKind::Nearest] {
        for lag_s in [0.0, 0.1, 1.0] {
            let tracker = || Tracker::with(&rig, start_label(2), kind, lag_s);
            let reference = run(&mut tracker(), log.clone());
            assert_eq!(reference.len(), log.len());
            // Blocks of every size from 1 to past the log's length, and single pushes
            // between them (a block after a single push, and a single push after a block).
            for size in [1, 2, 7, 33, 64, 500] {
                let mut t = tracker();
                let mut out = Vec::new();
                for (k, chunk) in log.chunks(size).enumerate() {
                    if k % 3 == 2 {
                        for o in chunk {
                            t.push(o, &mut out);
                        }
                    } else {
                        t.push_block(chunk.to_vec(), &mut out);
                    }
                }
                t.finish(&mut out);
                assert_eq!(out, reference, "{kind:?}, lag {lag_s} s, blocks of {size}");
            }
        }
    }
}
