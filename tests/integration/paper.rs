//! Data from the paper itself: Figure 18's sample, from its counts to its printed
//! per-corner estimates, selected point and joints (fixtures/paper_figure18).

use super::common::{Table, angle_diff_deg, ok};

const RIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/paper_figure18/rig.toml");
const LOG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/paper_figure18/log.csv");
const COUNTS: &str = "1955,3086,3716,2829,2678,3555,4122,3406";

/// Figure 18, "End-Effector Positions (mm)": C1..C8.
const PRINTED_C: [[f64; 3]; 8] = [
    [689.0, 930.0, 844.0],
    [615.0, 950.0, 828.0],
    [606.0, 938.0, 769.0],
    [691.0, 914.0, 769.0],
    [715.0, 863.0, 820.0],
    [631.0, 881.0, 840.0],
    [638.0, 873.0, 749.0],
    [702.0, 846.0, 757.0],
];
/// "Selected Values", mm, and "Joint Positions (degs)".
const PRINTED_Q: [f64; 3] = [-420.0, -180.0, -277.0];
const PRINTED_JOINTS: [f64; 3] = [-176.16, -86.60, 14.80];

#[test]
fn the_per_corner_estimates_of_figure_18_come_back_from_its_counts() {
    let out = ok(
        &[
            "sample",
            "--rig",
            RIG,
            "--start",
            "right,below,noflip",
            "--wrist",
            COUNTS,
            "--tool",
            "0,0,0,0,0,0,0,0",
        ],
        None,
    );
    for (k, want) in PRINTED_C.iter().enumerate() {
        let line = out.lines().find(|l| l.starts_with(&format!("C{} >", k + 1))).unwrap();
        let got: Vec<f64> = line
            .split_whitespace()
            .skip(2)
            .take(3)
            .map(|x| x.parse().unwrap())
            .collect();
        for a in 0..3 {
            // Printed to 1 mm: 0.5 mm of rounding, and the fitted rig's residual.
            assert!(
                (got[a] - want[a]).abs() < 0.6,
                "C{} axis {a}: {} vs {}",
                k + 1,
                got[a],
                want[a]
            );
        }
        let triples: u32 = line.split_whitespace().nth(5).unwrap().parse().unwrap();
        assert_eq!(triples, 3, "every corner of the figure has its 3 triples: {line}");
    }
}

#[test]
fn the_selected_point_and_joints_of_figure_18() {
    // The paper's AU (eqn 7): the figure is the paper's method's result.
    let t = Table::parse(&ok(
        &[
            "run",
            "--rig",
            RIG,
            "--solver",
            "paper",
            "--start",
            "right,below,noflip",
            LOG,
        ],
        None,
    ));
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let got = t.num(0, &format!("wrist_{axis}_m")).unwrap() * 1000.0;
        assert!((got - PRINTED_Q[k]).abs() < 1.0, "{axis}: {got}");
    }
    for (k, want) in PRINTED_JOINTS.iter().enumerate() {
        let got = t.num(0, &format!("theta{}_deg", k + 1)).unwrap();
        // The joints move about 0.15° per millimetre of Q here.
        assert!(angle_diff_deg(got, *want) < 0.2, "θ{}: {got} vs {want}", k + 1);
    }
    assert_eq!(
        (t.text(0, "shoulder"), t.text(0, "elbow"), t.text(0, "wrist")),
        ("right", "below", "")
    );
    assert_eq!(t.text(0, "status"), "flagged");
    assert_eq!(t.text(0, "flags"), "joint_limit;tool_no_fix");
    assert_eq!(t.text(0, "wrist_triples"), "24");
}
