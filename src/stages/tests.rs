//! Round trips of the inverse formulas through forward kinematics (docs/equations.md: verify, do not
//! trust). Tolerances: 1e-9 m and 1e-9 rad, far above f64 round-off for arm-sized numbers
//! and far below anything count rounding could produce.

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

use super::arm::{solve_arm, wrap_pi};
use super::rotation::orient;
use super::wrist::solve_wrist;
use crate::kinematics::{Configuration, Joints, Wrist, configuration_of, forward, k2_of, k6_of};
use crate::rig::Rig;

const TOL: f64 = 1e-9;

fn joints_strategy() -> impl Strategy<Value = Joints> {
    let r = Rig::default();
    let l = r.robot.limits_rad;
    (
        l[0][0]..l[0][1],
        l[1][0]..l[1][1],
        l[2][0]..l[2][1],
        l[3][0]..l[3][1],
        l[4][0]..l[4][1],
        l[5][0]..l[5][1],
    )
        .prop_map(|(a, b, c, d, e, f)| [a, b, c, d, e, f])
}

fn away_from_singularities(th: &Joints) -> bool {
    let r = Rig::default().robot;
    k2_of(&r, th).abs() > 0.01 && k6_of(&r, th).abs() > 0.01 && th[4].sin().abs() > 0.05
}

fn same_angle(a: f64, b: f64) -> bool {
    wrap_pi(a - b).abs() < TOL
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, ..ProptestConfig::default() })]

    /// All four IJU candidates reach Q; one of them is the input, with the input's labels.
    #[test]
    fn iju_candidates_reach_the_wrist_centre(th in joints_strategy()) {
        prop_assume!(away_from_singularities(&th));
        let rig = Rig::default();
        let pose = forward(&rig.robot, rig.tool_length_m, &th);
        let arms = solve_arm(&rig.robot, &rig.thresholds, &pose.wrist_m).expect("reachable");
        let mut found = 0;
        for a in &arms.candidates {
            let [t1, t2, t3] = a.theta_rad;
            let back = forward(&rig.robot, rig.tool_length_m, &[t1, t2, t3, 0.0, 0.0, 0.0]).wrist_m;
            prop_assert!((back - pose.wrist_m).norm() < TOL, "{a:?}");
            // The labels mean what docs/equations.md §2 says of the joints.
            let c = configuration_of(&rig.robot, &[t1, t2, t3, 0.0, -0.5, 0.0]);
            prop_assert_eq!((c.shoulder, c.elbow), (a.shoulder, a.elbow));
            if same_angle(t1, th[0]) && same_angle(t2, th[1]) && same_angle(t3, th[2]) {
                found += 1;
                let truth = configuration_of(&rig.robot, &th);
                prop_assert_eq!((truth.shoulder, truth.elbow), (a.shoulder, a.elbow));
            }
        }
        prop_assert_eq!(found, 1);
    }

    /// With the true R_T6, all eight candidates reproduce the whole pose (eqns 59–74), and
    /// the candidate with the input's labels is the input.
    #[test]
    fn eight_candidates_reproduce_the_full_pose(th in joints_strategy()) {
        prop_assume!(away_from_singularities(&th));
        let rig = Rig::default();
        let pose = forward(&rig.robot, rig.tool_length_m, &th);
        let arms = solve_arm(&rig.robot, &rig.thresholds, &pose.wrist_m).unwrap();
        let truth = configuration_of(&rig.robot, &th);
        let mut found = 0;
        for a in &arms.candidates {
            for w in solve_wrist(a, &pose.rotation) {
                let [t1, t2, t3] = a.theta_rad;
                let [t4, t5, t6] = w.theta_rad;
                let cand = [t1, t2, t3, t4, t5, t6];
                let back = forward(&rig.robot, rig.tool_length_m, &cand);
                prop_assert!((back.rotation - pose.rotation).norm() < TOL);
                prop_assert!((back.tool_m - pose.tool_m).norm() < TOL);
                let label = configuration_of(&rig.robot, &cand);
                prop_assert_eq!(label, Configuration { shoulder: a.shoulder, elbow: a.elbow, wrist: w.wrist });
                // Eqn 59 ⇔ S5 < 0: noflip; eqn 63 ⇔ S5 > 0: flip.
                prop_assert_eq!(w.wrist == Wrist::NoFlip, w.s5 < 0.0);
                if label == truth {
                    found += 1;
                    for k in 0..6 {
                        prop_assert!(same_angle(cand[k], th[k]), "joint {}: {} vs {}", k + 1, cand[k], th[k]);
                    }
                }
            }
        }
        prop_assert_eq!(found, 1);
    }

    /// The RU (section 7, corrected) from Q and P1 alone: every candidate puts the tool point
    /// on P1; θ4 and θ5 are the input's for the input's labels; θ6 = −θ4 (docs/equations.md §4).
    #[test]
    fn ru_recovers_the_approach_vector_and_theta6_is_minus_theta4(th in joints_strategy()) {
        prop_assume!(away_from_singularities(&th));
        let rig = Rig::default();
        let pose = forward(&rig.robot, rig.tool_length_m, &th);
        let arms = solve_arm(&rig.robot, &rig.thresholds, &pose.wrist_m).unwrap();
        let truth = configuration_of(&rig.robot, &th);
        for a in &arms.candidates {
            let o = orient(a, rig.tool_length_m, &pose.wrist_m, &pose.tool_m).unwrap();
            prop_assert!((o.tool_offset_m - rig.tool_length_m).abs() < TOL);
            for w in solve_wrist(a, &o.rotation) {
                let [t1, t2, t3] = a.theta_rad;
                let [t4, t5, t6] = w.theta_rad;
                prop_assert!(same_angle(t6, -t4));
                let back = forward(&rig.robot, rig.tool_length_m, &[t1, t2, t3, t4, t5, t6]);
                prop_assert!((back.tool_m - pose.tool_m).norm() < TOL);
                prop_assert!((back.rotation - o.rotation).norm() < TOL);
                prop_assert!((o.gamma_rad() - t5.abs()).abs() < 1e-7);
                if (a.shoulder, a.elbow, w.wrist) == (truth.shoulder, truth.elbow, truth.wrist) {
                    prop_assert!(same_angle(t4, th[3]) && same_angle(t5, th[4]));
                }
            }
        }
    }
}

#[test]
fn the_paper_figure_18_joints_come_back_from_its_wrist_point() {
    // Figure 18: the selected wrist point (−420, −180, −277) mm, joints (−176.16, −86.60,
    // 14.80)°. The point is printed to 1 mm, so the joints agree to about 0.2°.
    let rig = Rig::default();
    let arms = solve_arm(&rig.robot, &rig.thresholds, &Vector3::new(-0.420, -0.180, -0.277)).unwrap();
    let want = [-176.16f64, -86.60, 14.80];
    let hit = arms.candidates.iter().find(|a| {
        a.theta_rad
            .iter()
            .zip(want)
            .all(|(t, w)| (t.to_degrees() - w).abs() < 0.2)
    });
    let hit = hit.expect("one candidate is the paper's");
    assert_eq!((hit.shoulder.as_str(), hit.elbow.as_str()), ("right", "below"));
}

#[test]
fn out_of_reach_points_are_refused_not_faked() {
    let rig = Rig::default();
    for q in [
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 0.95),
        Vector3::new(0.05, 0.05, 0.2),
    ] {
        assert!(solve_arm(&rig.robot, &rig.thresholds, &q).is_err(), "{q}");
    }
}

#[test]
fn ru_handles_the_frozen_and_the_opposite_tool_point() {
    let rig = Rig::default();
    let th = [0.3, 0.4, -0.5, 0.0, 0.0, 0.0];
    let pose = forward(&rig.robot, rig.tool_length_m, &th);
    let arms = solve_arm(&rig.robot, &rig.thresholds, &pose.wrist_m).unwrap();
    let a = arms
        .candidates
        .iter()
        .find(|a| same_angle(a.theta_rad[0], 0.3) && same_angle(a.theta_rad[1], 0.4))
        .unwrap();
    let o = orient(a, rig.tool_length_m, &pose.wrist_m, &pose.tool_m).unwrap();
    assert!(o.gamma_rad().abs() < 1e-9);
    let opposite = pose.wrist_m - (pose.tool_m - pose.wrist_m);
    let o = orient(a, rig.tool_length_m, &pose.wrist_m, &opposite).unwrap();
    assert!((o.gamma_rad() - std::f64::consts::PI).abs() < 1e-9);
    let a_col: Vector3<f64> = o.rotation.column(2).into();
    assert!((a_col - (opposite - pose.wrist_m) / rig.tool_length_m).norm() < 1e-9);
    assert!(orient(a, rig.tool_length_m, &pose.wrist_m, &pose.wrist_m).is_none());
    let _: Matrix3<f64> = o.rotation;
}

#[test]
fn wrap_pi_maps_into_the_half_open_turn() {
    use std::f64::consts::PI;
    for (a, w) in [
        (0.0, 0.0),
        (PI, PI),
        (-PI, PI),
        (3.0 * PI, PI),
        (-3.0 * PI, PI),
        (2.5 * PI, 0.5 * PI),
        (-0.5, -0.5),
        (7.0, 7.0 - 2.0 * PI),
    ] {
        assert!((wrap_pi(a) - w).abs() < 1e-12, "{a} → {} not {w}", wrap_pi(a));
    }
    let mut x = -100.0;
    while x < 100.0 {
        let w = wrap_pi(x);
        assert!(w > -PI && w <= PI && ((x - w) / (2.0 * PI) - ((x - w) / (2.0 * PI)).round()).abs() < 1e-9);
        x += 0.0137;
    }
}

#[test]
fn wrap_pi_is_the_formula_bit_for_bit() {
    use std::f64::consts::PI;
    // The formula wrap_pi skips for |a| < 3: a − 2π·⌊(a + π)/2π⌋, then into (−π, π].
    let formula = |a: f64| {
        let w = a - 2.0 * PI * ((a + PI) / (2.0 * PI)).floor();
        if w <= -PI { w + 2.0 * PI } else { w.min(PI) }
    };
    let mut seed = 3u64;
    for _ in 0..100_000 {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let a = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 6.0;
        assert_eq!(wrap_pi(a).to_bits(), formula(a).to_bits(), "{a}");
    }
    for a in [0.0, -0.0, 2.999_999_999_999_999_6, -2.999_999_999_999_999_6, 1e-310] {
        assert_eq!(wrap_pi(a).to_bits(), formula(a).to_bits(), "{a}");
    }
    // And every angle the formula itself takes (its floor is not libm's): several turns
    // either way, turns and half turns exactly, and far out.
    for _ in 0..100_000 {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let a = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 60.0;
        assert_eq!(wrap_pi(a).to_bits(), formula(a).to_bits(), "{a}");
    }
    for k in -20..=20 {
        for a in [f64::from(k) * PI, f64::from(k) * 2.0 * PI, f64::from(k) * PI + 1e-15] {
            for a in [a, -a, a.next_up(), a.next_down()] {
                assert_eq!(wrap_pi(a).to_bits(), formula(a).to_bits(), "{a}");
            }
        }
    }
    // Where a + π is a few ulps from a whole turn (the comparisons' edges: a ≈ −π and π,
    // each double there), and at the edge of the comparisons' range, ±9.
    for centre in [-PI, PI, 9.0, -9.0] {
        let mut a = centre;
        for _ in 0..64 {
            a = a.next_down();
        }
        for _ in 0..128 {
            assert_eq!(wrap_pi(a).to_bits(), formula(a).to_bits(), "{a}");
            a = a.next_up();
        }
    }
    for a in [
        1e15,
        -1e15,
        4.6e15,
        -4.6e15,
        3e16,
        -3e16,
        1e300,
        -1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
    ] {
        assert_eq!(wrap_pi(a).to_bits(), formula(a).to_bits(), "{a}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// The sines and cosines the IJU hands to the RU and FJU (from normalised pairs and
    /// angle sums) are those of the candidates' θ1 and θ2 + θ3 to round-off, and the
    /// stages' RU → FJU from them is the one from the candidates' angles alone.
    #[test]
    fn the_shared_sines_and_cosines_are_the_candidates(th in joints_strategy()) {
        let rig = Rig::default();
        let pose = forward(&rig.robot, rig.tool_length_m, &th);
        let Ok((arms, trig)) = super::arm::solve_arm_trig(&rig.robot, &rig.thresholds, &pose.wrist_m) else {
            return Ok(());
        };
        for (a, t) in arms.candidates.iter().zip(&trig) {
            let want = super::arm::ArmTrig::of(a);
            for (got, want) in [(t.s1, want.s1), (t.c1, want.c1), (t.s23, want.s23), (t.c23, want.c23)] {
                prop_assert!((got - want).abs() < 1e-14, "{a:?}: {t:?} vs {want:?}");
            }
        }
        // The pose's counts (rounded), so that the whole chain runs as on a log.
        let speed = rig.sensor.speed_mps(20.0, None);
        let counts = |p: Vector3<f64>| {
            crate::sensor::Counts(rig.geometry.positions_m.map(|r| {
                crate::sensor::count_for_range_at(&rig.sensor, speed, (p + rig.base_origin_m - r).norm()).round() as u32
            }))
        };
        let sample = super::Sample {
            time_s: 0.0,
            temp_c: 20.0,
            wrist: counts(pose.wrist_m),
            tool: counts(pose.tool_m),
            theta6_rad: None,
            rh_pct: None,
        };
        let solved = super::solve(&rig, &sample);
        if let (Some(Ok(arms)), Some(q), Some(p1)) = (&solved.arm, solved.averaged.wrist.fix, solved.averaged.tool.fix) {
            let (o, w) = super::orient_and_solve_wrists(&rig, arms, &q.base_m, &p1.base_m);
            for k in 0..4 {
                match (o[k], solved.orientations[k], w[k], solved.wrists[k]) {
                    (Some(o), Some(so), Some(w), Some(sw)) => {
                        prop_assert!((o.rotation - so.rotation).norm() < 1e-12);
                        for (a, b) in w.iter().zip(&sw) {
                            prop_assert_eq!(a.wrist, b.wrist);
                            for j in 0..3 {
                                prop_assert!(wrap_pi(a.theta_rad[j] - b.theta_rad[j]).abs() < 1e-9);
                            }
                        }
                    }
                    (None, None, None, None) => {}
                    other => prop_assert!(false, "{other:?}"),
                }
            }
        }
    }
}

/// Each orientation's doubles, for comparing bit for bit.
fn orientation_bits(o: &Option<super::rotation::Orientation>) -> Option<([u64; 9], [u64; 3])> {
    o.map(|o| {
        (
            std::array::from_fn(|i| o.rotation[i].to_bits()),
            [o.gamma_sin_cos_m2.0, o.gamma_sin_cos_m2.1, o.tool_offset_m].map(f64::to_bits),
        )
    })
}

/// Each wrist solution's doubles, for comparing bit for bit.
fn wrists_bits(w: &Option<[super::wrist::WristSolution; 2]>) -> Option<[(Wrist, [u64; 4]); 2]> {
    w.map(|w| {
        w.map(|s| {
            let [a, b, c] = s.theta_rad;
            (s.wrist, [a, b, c, s.s5].map(f64::to_bits))
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// The RU and FJU of four configurations side by side (AVX lanes where the CPU has
    /// them) give each configuration the doubles it gets alone: any angles, any points,
    /// with lanes whose tool point lies along the frozen approach (no axis: done alone),
    /// or on Q.
    #[test]
    fn four_configurations_side_by_side_are_each_alone(
        angles in prop::array::uniform4((-7.0..7.0f64, -7.0..7.0f64)),
        q in prop::array::uniform3(-2.0..2.0f64),
        p1 in prop::array::uniform3(-2.0..2.0f64),
        tool_length_m in 0.01..0.5f64,
        along in 0..6usize,
    ) {
        let trig = angles.map(|(t1, t23)| {
            let ((s1, c1), (s23, c23)) = (t1.sin_cos(), t23.sin_cos());
            super::arm::ArmTrig { s1, c1, s23, c23 }
        });
        let q_m = Vector3::from(q);
        // Lane `along` (if below 4): P1 on the frozen approach, opposite it for odd lanes;
        // 4: P1 on Q; 5: anywhere.
        let p1_m = match along {
            k @ 0..4 => {
                let t = &trig[k];
                let a = Vector3::new(-t.c1 * t.s23, -t.s1 * t.s23, t.c23);
                q_m + a * tool_length_m * if k % 2 == 0 { 1.0 } else { -0.7 }
            }
            4 => q_m,
            _ => Vector3::from(p1),
        };
        let mut each = [None; 4];
        super::rotation::orient_each(&trig, tool_length_m, &q_m, &p1_m, &mut each);
        let mut wrists = [None; 4];
        super::wrist::solve_wrists_with(&trig, each.each_ref().map(|o| o.as_ref().map(|o| &o.rotation)), &mut wrists);
        for k in 0..4 {
            let alone = super::rotation::orient_with(&trig[k], tool_length_m, &q_m, &p1_m);
            prop_assert_eq!(orientation_bits(&each[k]), orientation_bits(&alone), "configuration {}", k);
            let wrist_alone = alone.map(|o| super::wrist::solve_wrist_with(&trig[k], &o.rotation));
            prop_assert_eq!(wrists_bits(&wrists[k]), wrists_bits(&wrist_alone), "configuration {}", k);
        }
    }
}
