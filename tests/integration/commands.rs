//! The one-off commands: rig, fk, ik, sample, diff, simulate --joints-csv.

use super::common::{Table, angle_diff_deg, ok, path_str, scratch, ulmd};

#[test]
fn rig_prints_a_rig_file_that_reads_back_as_the_default() {
    let text = ok(&["rig"], None);
    for key in [
        "positions_m",
        "origin_m",
        "clock_hz",
        "max_count",
        "length_m",
        "limits_deg",
        "wrist_sin",
        "delimiter",
    ] {
        assert!(text.contains(key), "{key}");
    }
    let dir = scratch("rig");
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, &text).unwrap();
    let log = ok(&["simulate", "--duration-s", "0.5"], None);
    assert_eq!(
        ok(&["run", "--rig", path_str(&rig)], Some(log.as_bytes())),
        ok(&["run"], Some(log.as_bytes()))
    );
}

#[test]
fn a_lab_numbering_and_column_names_only_change_the_rig_file() {
    // The same physical rig with receivers numbered differently and a logger's own column
    // names and delimiter: the same trajectory.
    let dir = scratch("lab");
    let log = ok(&["simulate", "--duration-s", "1", "--noise-counts", "1"], None);
    let reference = ok(&["run"], Some(log.as_bytes()));
    // Lab numbering: its receiver k is our receiver perm[k].
    let perm = [6usize, 2, 0, 7, 1, 5, 3, 4];
    let ours = [
        [0, 0, 0],
        [2, 0, 0],
        [2, 2, 0],
        [0, 2, 0],
        [0, 0, 2],
        [2, 0, 2],
        [2, 2, 2],
        [0, 2, 2],
    ];
    let positions: Vec<String> = perm.iter().map(|&k| format!("{:?}", ours[k])).collect();
    let names = |p: &str| (1..=8).map(|k| format!("\"{p}{k}\"")).collect::<Vec<_>>().join(", ");
    let rig = format!(
        "[receivers]\npositions_m = [{}]\n[log]\nwrist = [{}]\ntool = [{}]\ntime_s = \"t\"\ntemp_c = \"T\"\ndelimiter = \";\"\n",
        positions.join(", "),
        names("W"),
        names("P")
    );
    let rig_path = dir.join("lab.toml");
    std::fs::write(&rig_path, rig).unwrap();
    // Rewrite the log: lab column k holds our receiver perm[k].
    let mut lab = String::from("t;T");
    for p in ["W", "P"] {
        for k in 1..=8 {
            lab += &format!(";{p}{k}");
        }
    }
    lab += "\n";
    for line in log.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let mut out = vec![f[0], f[1]];
        for base in [2, 10] {
            for &k in &perm {
                out.push(f[base + k]);
            }
        }
        lab += &out.join(";");
        lab += "\n";
    }
    let got = ok(&["run", "--rig", path_str(&rig_path)], Some(lab.as_bytes()));
    assert_eq!(got, reference);
}

#[test]
fn no_header_logs_read_positionally() {
    let log = ok(&["simulate", "--duration-s", "0.5"], None);
    let body: String = log.lines().skip(1).map(|l| format!("{l}\n")).collect();
    assert_eq!(
        ok(&["run", "--no-header"], Some(body.as_bytes())),
        ok(&["run"], Some(log.as_bytes()))
    );
}

#[test]
fn units_mm_and_rad_scale_the_same_numbers() {
    let log = ok(&["simulate", "--duration-s", "0.5"], None);
    let m = Table::parse(&ok(&["run"], Some(log.as_bytes())));
    let mm = Table::parse(&ok(&["run", "--units", "mm", "--angles", "rad"], Some(log.as_bytes())));
    for i in 0..m.rows.len() {
        let a = m.num(i, "wrist_x_m").unwrap();
        let b = mm.num(i, "wrist_x_mm").unwrap();
        assert!((a * 1000.0 - b).abs() < 1e-3);
        let a = m.num(i, "theta2_deg").unwrap();
        let b = mm.num(i, "theta2_rad").unwrap();
        assert!((a.to_radians() - b).abs() < 2e-6);
        assert!((m.num(i, "wrist_spread_m").unwrap() * 1000.0 - mm.num(i, "wrist_spread_mm").unwrap()).abs() < 1e-3);
    }
}

#[test]
fn fk_of_the_zero_pose_by_hand() {
    let out = Table::parse(&ok(&["fk", "0,0,0,0,0,0"], None));
    // X = a2 + a3 = 0.4127, py = −d3 = 0.1505, pz = d4 = 0.4331; tool 0.1 m up.
    for (c, want) in [
        ("wrist_x_m", 0.4127),
        ("wrist_y_m", 0.1505),
        ("wrist_z_m", 0.4331),
        ("tool_x_m", 0.4127),
        ("tool_y_m", 0.1505),
        ("tool_z_m", 0.5331),
    ] {
        assert!((out.num(0, c).unwrap() - want).abs() < 1e-9, "{c}");
    }
    // In millimetres and as JSON lines, the same point.
    let mm = ok(&["fk", "0,0,0,0,0,0", "--units", "mm", "--format", "jsonl"], None);
    assert!(
        mm.contains("\"wrist_x_mm\":412.700,\"wrist_y_mm\":150.500,\"wrist_z_mm\":433.100"),
        "{mm}"
    );
}

#[test]
fn ik_of_the_figure_18_point_lists_eight_candidates_one_of_them_the_papers() {
    let out = Table::parse(&ok(
        &[
            "ik",
            "--wrist",
            "-0.420,-0.180,-0.277",
            "--tool",
            "-0.420,-0.180,-0.177",
        ],
        None,
    ));
    assert_eq!(out.rows.len(), 8);
    let paper = (0..8)
        .find(|&i| {
            out.text(i, "shoulder") == "right" && out.text(i, "elbow") == "below" && out.text(i, "wrist") == "noflip"
        })
        .unwrap();
    for (k, want) in [(1, -176.16), (2, -86.60), (3, 14.80)] {
        let got = out.num(paper, &format!("theta{k}_deg")).unwrap();
        // The point is printed to the millimetre: the joints agree to about 0.2°.
        assert!(angle_diff_deg(got, want) < 0.2, "θ{k}: {got} vs {want}");
    }
    // θ1 = −176° is outside [−160, 160]: every candidate is infeasible and says why.
    for i in 0..8 {
        assert_eq!(out.text(i, "feasible"), "false");
        assert!(out.text(i, "flags").contains("joint_limit"));
    }
}

#[test]
fn ik_inverts_fk_through_the_command_line() {
    let joints = [15.0, 40.0, -130.0, 25.0, -35.0, -25.0];
    let arg = joints.map(|j| j.to_string()).join(",");
    let fk = Table::parse(&ok(&["fk", &arg], None));
    let grab = |key: &str| -> String {
        ["x", "y", "z"]
            .map(|x| fk.text(0, &format!("{key}_{x}_m")).to_string())
            .join(",")
    };
    let out = Table::parse(&ok(&["ik", "--wrist", &grab("wrist"), "--tool", &grab("tool")], None));
    let hit = (0..8).find(|&i| {
        (1..=5).all(|k| angle_diff_deg(out.num(i, &format!("theta{k}_deg")).unwrap(), joints[k - 1]) < 0.01)
    });
    let i = hit.expect("one candidate is the input");
    assert_eq!(
        [out.text(i, "shoulder"), out.text(i, "elbow"), out.text(i, "wrist")],
        ["right", "above", "noflip"]
    );
    assert_eq!(out.text(i, "feasible"), "true");
    // θ6 is not observable from two points: −θ4 (docs/equations.md §4).
    assert!(angle_diff_deg(out.num(i, "theta6_deg").unwrap(), -joints[3]) < 0.01);
}

#[test]
fn ik_refuses_a_point_out_of_reach() {
    let out = ulmd(&["ik", "--wrist", "1.2,0,0", "--tool", "1.3,0,0"], None);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unreachable"));
}

#[test]
fn sample_lays_out_one_sample_like_figure_18() {
    let log = ok(&["simulate", "--duration-s", "0.05"], None);
    let f: Vec<&str> = log.lines().nth(1).unwrap().split(',').collect();
    let out = ok(
        &[
            "sample",
            "--wrist",
            &f[2..10].join(","),
            "--tool",
            &f[10..18].join(","),
            "--temp-c",
            f[1],
        ],
        None,
    );
    for want in [
        "Receivers Data",
        "Rcvr #8",
        "C1 >",
        "C8 >",
        "Selected Values",
        "Joint #6 =",
        "right, above, noflip",
    ] {
        assert!(out.contains(want), "{want}:\n{out}");
    }
    // The joints are those `run` gives for the same row, to the 2 decimals shown.
    let run = Table::parse(&ok(&["run"], Some(log.as_bytes())));
    let t1 = run.num(0, "theta1_deg").unwrap();
    assert!(out.contains(&format!("Joint #1 = {t1:.2}")), "{out}");
}

#[test]
fn diff_exits_0_on_agreement_and_1_with_a_report() {
    let log = ok(&["simulate", "--duration-s", "0.5"], None);
    let a = ok(&["run"], Some(log.as_bytes()));
    let dir = scratch("diff");
    let expected = dir.join("expected.csv");
    std::fs::write(&expected, &a).unwrap();
    assert!(
        ulmd(&["diff", "-", path_str(&expected)], Some(a.as_bytes()))
            .status
            .success()
    );
    // One joint off by 0.01°, another row's label changed.
    let mut lines: Vec<String> = a.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[3].split(',').map(String::from).collect();
    let t: f64 = f[10].parse().unwrap();
    f[10] = format!("{:.4}", t + 0.01);
    lines[3] = f.join(",");
    lines[5] = lines[5].replace(",noflip,", ",flip,");
    let b = lines.join("\n") + "\n";
    let out = ulmd(&["diff", "-", path_str(&expected)], Some(b.as_bytes()));
    assert_eq!(out.status.code(), Some(1));
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(report.contains("2 of 10 compared rows differ"), "{report}");
    // Rows are named by their lines in the files (the header is line 1).
    assert!(report.contains("line 4 theta1_deg"), "{report}");
    assert!(report.contains("line 6 wrist: \"flip\" vs \"noflip\""), "{report}");
    // Within a looser tolerance the number agrees, the label still does not.
    let out = ulmd(
        &["diff", "-", path_str(&expected), "--tol-deg", "0.02"],
        Some(b.as_bytes()),
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 of 10"));
}

#[test]
fn simulate_from_a_joints_csv() {
    let dir = scratch("jointscsv");
    let plan = dir.join("plan.csv");
    std::fs::write(
        &plan,
        "time_s,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n0,10,30,-140,20,-40,0\n1,30,40,-120,40,-30,10\n",
    )
    .unwrap();
    let truth = dir.join("truth.csv");
    let log = ok(
        &["simulate", "--joints-csv", path_str(&plan), "--truth", path_str(&truth)],
        None,
    );
    assert_eq!(log.lines().count(), 3);
    let resampled = ok(
        &[
            "simulate",
            "--joints-csv",
            path_str(&plan),
            "--resample",
            "--rate-hz",
            "10",
        ],
        None,
    );
    assert_eq!(resampled.lines().count(), 12);
    let out = Table::parse(&ok(&["run"], Some(resampled.as_bytes())));
    // Halfway, linear interpolation: θ1 = 20°.
    assert!(angle_diff_deg(out.num(5, "theta1_deg").unwrap(), 20.0) < 0.05);
    let t = Table::parse(&std::fs::read_to_string(truth).unwrap());
    assert_eq!(t.text(1, "theta3_deg"), "-120.0000");
    // A malformed plan names line and column.
    std::fs::write(
        &plan,
        "time_s,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n0,10,x,-140,20,-40,0\n",
    )
    .unwrap();
    let out = ulmd(&["simulate", "--joints-csv", path_str(&plan)], None);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("plan.csv:2:3"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn no_header_rows_may_carry_theta6_each() {
    let log = ok(&["simulate", "--duration-s", "0.15", "--theta6-column"], None);
    let rows: Vec<&str> = log.lines().skip(1).collect();
    // First row without θ6, the others with it.
    let first: Vec<&str> = rows[0].split(',').take(18).collect();
    let body = format!("{}\n{}\n{}\n", first.join(","), rows[1], rows[2]);
    let out = Table::parse(&ok(&["run", "--no-header"], Some(body.as_bytes())));
    assert!(out.text(0, "flags").contains("theta6_assumed"));
    assert!(!out.text(1, "flags").contains("theta6_assumed"));
    let too_long = format!("{},1\n", rows[1]);
    let o = ulmd(&["run", "--no-header"], Some(too_long.as_bytes()));
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("<stdin>:1:20: row has 20 fields, expected at most 19"));
}

#[test]
fn fk_and_ik_read_many_poses_and_speak_runs_units_and_formats() {
    let log = ok(&["simulate", "--duration-s", "0.5"], None);
    let joints = ok(&["run", "-q", "--joints", "-"], Some(log.as_bytes()));
    let combined = Table::parse(&ok(&["run", "-q"], Some(log.as_bytes())));
    // fk of run's joints gives run's wrist points back (θ6 does not move the wrist).
    let fk = Table::parse(&ok(&["fk", "--input", "-"], Some(joints.as_bytes())));
    assert_eq!(fk.rows.len(), combined.rows.len());
    for i in 0..fk.rows.len() {
        assert_eq!(fk.text(i, "time_s"), combined.text(i, "time_s"));
        for c in ["wrist_x_m", "wrist_y_m", "wrist_z_m"] {
            assert!(
                (fk.num(i, c).unwrap() - combined.num(i, c).unwrap()).abs() < 2e-6,
                "row {i} {c}"
            );
        }
    }
    // ik of run's points: eight rows per sample, one of them run's selection.
    let ik = ok(
        &["ik", "--input", "-", "--format", "tsv", "--angles", "rad"],
        Some(combined_text(&log).as_bytes()),
    );
    let lines: Vec<&str> = ik.lines().collect();
    assert!(
        lines[0].starts_with("time_s\tshoulder\telbow\twrist\ttheta1_rad"),
        "{}",
        lines[0]
    );
    assert_eq!(lines.len(), 1 + 8 * combined.rows.len());
    // JSON lines: one object per line with the documented fields.
    let jl = ok(
        &["ik", "--input", "-", "--format", "jsonl"],
        Some(combined_text(&log).as_bytes()),
    );
    for l in jl.lines() {
        assert!(l.starts_with("{\"time_s\":") && l.ends_with('}'), "{l}");
        assert!(
            l.contains("\"feasible\":true") || l.contains("\"feasible\":false"),
            "{l}"
        );
    }
}

fn combined_text(log: &str) -> String {
    ok(&["run", "-q"], Some(log.as_bytes()))
}

#[test]
fn sample_as_a_table_is_runs_row_for_that_sample() {
    let log = ok(&["simulate", "--duration-s", "0.05"], None);
    let one: String = log.lines().take(2).map(|l| format!("{l}\n")).collect();
    let f: Vec<&str> = log.lines().nth(1).unwrap().split(',').collect();
    let (wrist, tool) = (f[2..10].join(","), f[10..18].join(","));
    for format in ["csv", "tsv", "jsonl"] {
        let run = ok(
            &["run", "-q", "--format", format, "--units", "mm"],
            Some(one.as_bytes()),
        );
        let sample = ok(
            &[
                "sample", "--wrist", &wrist, "--tool", &tool, "--temp-c", f[1], "--format", format, "--units", "mm",
            ],
            None,
        );
        assert_eq!(sample, run, "{format}");
    }
    // Many samples from a log: one row each, under run's header.
    let many = ok(&["sample", "--input", "-", "--format", "csv"], Some(log.as_bytes()));
    assert_eq!(many.lines().count(), log.lines().count());
    assert_eq!(
        many.lines().next(),
        ok(&["run", "-q"], Some(log.as_bytes())).lines().next()
    );
}

#[test]
fn bench_prints_a_stage_table_beside_the_papers_figures() {
    let text = ok(&["bench", "--rows", "1000", "--repeat", "1", "--threads", "2"], None);
    let paper = [
        ("MU", "103.32"),
        ("AU", "117.72"),
        ("IJU", "229.55"),
        ("RU", "100.90"),
        ("FJU", "64.10"),
    ];
    let mut total = 0.0;
    for step in ["parse", "MU", "AU", "IJU", "RU", "FJU", "selection", "format"] {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("| {step} ")))
            .unwrap_or_else(|| panic!("no {step} row in\n{text}"));
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let ns: f64 = cells[2].parse().unwrap();
        assert!(ns > 0.0 && ns.is_finite(), "{line}");
        total += ns;
        let want = paper.iter().find(|(p, _)| *p == step).map_or("—", |(_, us)| us);
        assert_eq!(cells[3], want, "{line}");
    }
    // The total is the sum of the steps (each printed rounded to a nanosecond).
    let line = text.lines().find(|l| l.starts_with("| total ")).unwrap();
    let printed: f64 = line.split('|').nth(2).unwrap().trim().parse().unwrap();
    assert!((printed - total).abs() <= 8.0, "{printed} vs {total}");
    for threads in ["1 thread:", "2 threads:"] {
        let line = text
            .lines()
            .find(|l| l.contains(threads))
            .unwrap_or_else(|| panic!("{text}"));
        let rate: f64 = line
            .split(": ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(rate > 0.0, "{line}");
    }
    assert!(text.contains("0.23 ms"), "{text}");
}
