//! End to end against a forward model written here, from the paper alone (eqns 26–31,
//! eqn 2, the default rig of docs/design.md §1), not from the crate: joints → Q and P1 → exact
//! ranges → counts → `ulmd run` → joints.
//!
//! Error bounds. Rounding a count moves a range by at most 0.5 count · c / clock =
//! 0.17 mm. The trilateration's geometry inside the 2 m box amplifies that by less than
//! about 3 per triple, and the mean of 24 triples does not add to it: we allow 1 mm on Q
//! and P1. θ1–θ3 move by |δQ| over the lever arm, at least 0.15 m on these paths (|k2|,
//! |k6| ≥ 0.15 m): 1 mm / 0.15 m = 0.4°. The approach vector moves by at most
//! (|δQ| + |δP1|) / l_tool = 2 mm / 100 mm = 1.15°, which bounds θ5; θ4 gets that divided by
//! |S5| (≥ sin 15° here): 4.5°.

use super::common::{Table, angle_diff_deg, ok};

const A2: f64 = 0.4318;
const A3: f64 = -0.0191;
const D3: f64 = -0.1505;
const D4: f64 = 0.4331;
const TOOL: f64 = 0.10;

/// Eqns 29–31 and 26–28 with d3 = −0.1505 m (docs/equations.md §1): Q and the approach vector a.
fn wrist_and_approach(th: [f64; 6]) -> ([f64; 3], [f64; 3]) {
    let [t1, t2, t3, t4, t5, _] = th.map(f64::to_radians);
    let (s1, c1) = t1.sin_cos();
    let (s2, c2) = t2.sin_cos();
    let (s23, c23) = (t2 + t3).sin_cos();
    let (s4, c4) = t4.sin_cos();
    let (s5, c5) = t5.sin_cos();
    let q = [
        c1 * c23 * A3 - c1 * s23 * D4 + c1 * A2 * c2 + s1 * D3,
        s1 * c23 * A3 - s1 * s23 * D4 + s1 * A2 * c2 - c1 * D3,
        c23 * D4 + s23 * A3 + A2 * s2,
    ];
    let a = [
        s5 * s1 * s4 - c1 * c23 * c4 * s5 - c1 * s23 * c5,
        -s1 * c23 * c4 * s5 - s5 * c1 * s4 - s1 * s23 * c5,
        c23 * c5 - s23 * c4 * s5,
    ];
    (q, a)
}

/// Counts of a point in the base frame: default rig (2 m cube, base at (1,1,1), 1 MHz),
/// speed of sound by eqn 2.
fn counts(p: [f64; 3], temp_c: f64) -> Vec<u32> {
    let c = 331.4 * ((temp_c + 273.15) / 273.0f64).sqrt();
    let corners = [
        [0., 0., 0.],
        [2., 0., 0.],
        [2., 2., 0.],
        [0., 2., 0.],
        [0., 0., 2.],
        [2., 0., 2.],
        [2., 2., 2.],
        [0., 2., 2.],
    ];
    corners
        .iter()
        .map(|r| {
            let d = ((p[0] + 1.0 - r[0]).powi(2) + (p[1] + 1.0 - r[1]).powi(2) + (p[2] + 1.0 - r[2]).powi(2)).sqrt();
            (d / c * 1.0e6).round() as u32
        })
        .collect()
}

fn log_for(traj: &[[f64; 6]], temp_c: f64, encoder: bool, blocked: &[usize]) -> String {
    let mut s = String::from("time_s,temp_c");
    for a in ["wrist", "tool"] {
        for k in 1..=8 {
            s += &format!(",{a}{k}");
        }
    }
    if encoder {
        s += ",theta6_deg";
    }
    s += "\n";
    for (i, th) in traj.iter().enumerate() {
        let (q, a) = wrist_and_approach(*th);
        let p1 = [q[0] + TOOL * a[0], q[1] + TOOL * a[1], q[2] + TOOL * a[2]];
        s += &format!("{:.3},{temp_c}", i as f64 * 0.01);
        for p in [q, p1] {
            for (k, n) in counts(p, temp_c).into_iter().enumerate() {
                s += &format!(",{}", if blocked.contains(&k) { 0 } else { n });
            }
        }
        if encoder {
            s += &format!(",{}", th[5]);
        }
        s += "\n";
    }
    s
}

/// A joint path in right/above/noflip, away from every singularity.
fn path(n: usize) -> Vec<[f64; 6]> {
    (0..n)
        .map(|i| {
            let u = i as f64 / n as f64 * std::f64::consts::TAU;
            [
                25.0 + 35.0 * u.sin(),
                35.0 + 20.0 * (1.3 * u).sin(),
                -135.0 + 25.0 * (0.7 * u).cos(),
                20.0 + 40.0 * (0.9 * u).sin(),
                -50.0 + 30.0 * (1.1 * u).cos(),
                10.0 + 80.0 * (0.5 * u).sin(),
            ]
        })
        .collect()
}

fn check(out: &Table, traj: &[[f64; 6]], theta6_from_encoder: bool) {
    assert_eq!(out.rows.len(), traj.len());
    for (i, th) in traj.iter().enumerate() {
        let (q, a) = wrist_and_approach(*th);
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            let got = out.num(i, &format!("wrist_{axis}_m")).unwrap();
            assert!((got - q[k]).abs() < 1e-3, "row {i} wrist {axis}: {got} vs {}", q[k]);
            let got = out.num(i, &format!("tool_{axis}_m")).unwrap();
            assert!((got - (q[k] + TOOL * a[k])).abs() < 1e-3, "row {i} tool {axis}");
        }
        let s5 = th[4].to_radians().sin().abs();
        let tol = [0.4, 0.4, 0.4, 1.15 / s5, 1.15];
        for (k, t) in tol.iter().enumerate() {
            let got = out.num(i, &format!("theta{}_deg", k + 1)).unwrap();
            assert!(
                angle_diff_deg(got, th[k]) < *t,
                "row {i} θ{}: {got} vs {}",
                k + 1,
                th[k]
            );
        }
        let t4 = out.num(i, "theta4_deg").unwrap();
        let t6 = out.num(i, "theta6_deg").unwrap();
        if theta6_from_encoder {
            assert!(
                angle_diff_deg(t6, th[5]) < 0.6e-4,
                "row {i}: θ6 {t6} is the encoder's {}",
                th[5]
            );
            assert!(!out.text(i, "flags").contains("theta6_assumed"));
        } else {
            // docs/equations.md §4: θ6 is unobservable from the two arrays; θ6 = −θ4, flagged.
            assert!(angle_diff_deg(t6, -t4) < 1e-3, "row {i}: θ6 {t6} vs −θ4 {t4}");
            assert!(out.text(i, "flags").contains("theta6_assumed"));
        }
        assert_eq!(
            [out.text(i, "shoulder"), out.text(i, "elbow"), out.text(i, "wrist")],
            ["right", "above", "noflip"],
            "row {i}"
        );
        assert_eq!(out.text(i, "status"), "ok", "row {i}: {}", out.text(i, "flags"));
    }
}

#[test]
fn joints_come_back_within_what_count_rounding_allows() {
    let traj = path(120);
    let out = Table::parse(&ok(&["run"], Some(log_for(&traj, 20.0, false, &[]).as_bytes())));
    check(&out, &traj, false);
    assert!(
        out.rows
            .iter()
            .all(|r| r["wrist_triples"] == "24" && r["tool_triples"] == "24")
    );
}

#[test]
fn the_encoder_column_gives_theta6() {
    let traj = path(40);
    let out = Table::parse(&ok(&["run"], Some(log_for(&traj, 20.0, true, &[]).as_bytes())));
    check(&out, &traj, true);
}

#[test]
fn a_temperature_of_35_c_is_corrected_for() {
    // At 35 °C sound is 2.5% faster than at 20 °C: 40 mm over 1.7 m if not corrected.
    let traj = path(30);
    let out = Table::parse(&ok(&["run"], Some(log_for(&traj, 35.0, false, &[]).as_bytes())));
    check(&out, &traj, false);
}

#[test]
fn receivers_3_6_7_blocked_as_in_figure_19() {
    let traj = path(40);
    let out = Table::parse(&ok(&["run"], Some(log_for(&traj, 20.0, false, &[2, 5, 6]).as_bytes())));
    check(&out, &traj, false);
    // By hand, with 3, 6 and 7 blocked: corner 1 (neighbours 2, 4, 5) keeps its 3 triples,
    // corners 4 (1, 3, 8), 5 (1, 6, 8) and 8 (4, 5, 7) keep one each, corner 2 (1, 3, 6)
    // none: 6 of 24.
    for r in &out.rows {
        assert_eq!(r["wrist_triples"], "6");
        assert_eq!(r["wrist_triples"], r["tool_triples"]);
    }
}
