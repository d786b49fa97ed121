//! The rig file described once (issue 6, promise 5): one deserialisation of the user's
//! tables merged over the built-in ones, errors at their line and column, arrays of the
//! wrong length refused by key; `simulate` writes the log the same rig's `run` reads.

use super::common::{Table, agree, bounds, path_str, scratch, ulmd};

fn refused(name: &str, rig_text: &str) -> String {
    let dir = scratch(name);
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, rig_text).unwrap();
    let out = ulmd(&["run", "--rig", path_str(&rig)], Some(b""));
    assert_eq!(out.status.code(), Some(1), "{rig_text}");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    err.replace(path_str(&rig), "rig.toml")
}

#[test]
fn arrays_of_the_wrong_length_are_refused_naming_the_key_and_its_position() {
    assert_eq!(
        refused("rig-origin4", "[base]\norigin_m = [1,1,1,999]\n"),
        "ulmd: error: rig file rig.toml:2:12: base.origin_m: needs exactly 3 coordinates (x, y, z), found 4\n"
    );
    let e = refused(
        "rig-limit3",
        "[robot]\nlimits_deg = [[-160,160],[-45,225],[-225,45,0],[-110,170],[-100,100],[-266,266]]\n",
    );
    assert!(
        e.starts_with("ulmd: error: rig file rig.toml:2:14: robot.limits_deg: joint 3: needs exactly 2 numbers"),
        "{e}"
    );
    let e = refused("rig-unknown", "[thresholds]\nshoulder_m = 0.01\nelbo_m = 0.01\n");
    assert!(
        e.contains("rig.toml:3:1: thresholds.elbo_m: unknown field `elbo_m`"),
        "{e}"
    );
}

/// A lab logger's own column names, a `;` delimiter, and a name holding the delimiter.
const LAB_RIG: &str = r#"[log]
wrist = ["W1", "W2", "W3", "W4", "W5", "W6", "W7", "W8"]
tool = ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8"]
time_s = "t"
temp_c = "air;C"
theta6_deg = "encoder"
delimiter = ";"
"#;

#[test]
fn simulate_writes_the_log_columns_and_delimiter_of_the_rig_so_run_reads_it() {
    let dir = scratch("rig-lablog");
    let rig = dir.join("lab.toml");
    std::fs::write(&rig, LAB_RIG).unwrap();
    let truth = dir.join("truth.csv");
    let sim = ulmd(
        &[
            "simulate",
            "--rig",
            path_str(&rig),
            "--theta6-column",
            "--noise-counts",
            "1",
            "--truth",
            path_str(&truth),
        ],
        None,
    );
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let log = String::from_utf8(sim.stdout).unwrap();
    assert!(log.starts_with("t;\"air;C\";W1;W2;"), "{}", &log[..60]);
    let run = ulmd(&["run", "--rig", path_str(&rig)], Some(log.as_bytes()));
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let out = Table::parse(&String::from_utf8(run.stdout).unwrap());
    let truth = Table::parse(&std::fs::read_to_string(&truth).unwrap());
    assert_eq!(out.rows.len(), 100);
    assert!(agree(&out, &truth, &bounds(1.0)) >= 90);
    // The encoder column was read: θ6 is not assumed.
    assert!((0..out.rows.len()).all(|i| !out.text(i, "flags").contains("theta6_assumed")));
}

#[test]
fn simulate_never_writes_an_encoder_angle_run_refuses() {
    let dir = scratch("rig-theta6");
    let plan = dir.join("plan.csv");
    std::fs::write(
        &plan,
        "time_s,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n\
         0,20,30,-140,30,-45,730\n0.05,20,30,-140,30,-45,-1000\n",
    )
    .unwrap();
    let sim = ulmd(&["simulate", "--joints-csv", path_str(&plan), "--theta6-column"], None);
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let run = ulmd(&["run"], Some(&sim.stdout));
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let out = Table::parse(&String::from_utf8(run.stdout).unwrap());
    // 730° is 10°, −1000° is 80° (both inside θ6's limits of ±266°).
    for (row, want) in [(0, 10.0), (1, 80.0)] {
        let got = out.num(row, "theta6_deg").unwrap();
        assert!((got - want).abs() < 1e-3, "row {row}: {got}");
    }
}
