//! Bad input: exit 1 and a message naming the file, line and column; usage errors exit 2;
//! a closed stdout ends quietly with 0; file outputs appear whole or not at all.

use std::process::Command;

use super::common::{bin, first_line_then_close, ok, path_str, scratch, ulmd};

const HEADER: &str = "time_s,temp_c,wrist1,wrist2,wrist3,wrist4,wrist5,wrist6,wrist7,wrist8,tool1,tool2,tool3,tool4,tool5,tool6,tool7,tool8";

fn good_log() -> String {
    ok(&["simulate", "--duration-s", "0.5"], None)
}

/// Runs `ulmd run` on `text` from a named file and returns (exit code, stderr).
fn run_file(name: &str, text: &str) -> (i32, String) {
    let dir = scratch(name);
    let p = dir.join("bad.csv");
    std::fs::write(&p, text).unwrap();
    let out = ulmd(&["run", path_str(&p)], None);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    assert!(!String::from_utf8_lossy(&out.stdout).to_lowercase().contains("nan"));
    (out.status.code().unwrap(), err)
}

#[test]
fn a_non_numeric_count_names_line_and_column() {
    let mut lines: Vec<String> = good_log().lines().map(String::from).collect();
    let mut fields: Vec<&str> = lines[3].split(',').collect();
    fields[2] = "12x4";
    lines[3] = fields.join(",");
    let log = lines.join("\n") + "\n";
    let (code, err) = run_file("nonnumeric", &log);
    assert_eq!(code, 1);
    assert!(
        err.contains("bad.csv:4:3: column \"wrist1\": expected a non-negative integer count"),
        "{err}"
    );
    assert!(err.contains("\"12x4"), "{err}");
}

#[test]
fn a_missing_required_column_is_named() {
    let log = good_log().replacen("tool7,", "toolseven,", 1);
    let (code, err) = run_file("missing", &log);
    assert_eq!(code, 1);
    assert!(err.contains("bad.csv:1: missing required column: tool7"), "{err}");
}

#[test]
fn an_empty_file_says_what_was_expected() {
    let (code, err) = run_file("empty", "");
    assert_eq!(code, 1);
    assert!(
        err.contains("bad.csv: the file is empty; expected a header line with the columns wrist1"),
        "{err}"
    );
}

#[test]
fn a_short_row_names_line_and_the_first_missing_column() {
    let (code, err) = run_file("short", &format!("{HEADER}\n0,20,1,2,3,4,5,6,7,8,1,2,3\n"));
    assert_eq!(code, 1);
    assert!(
        err.contains("bad.csv:2:14: row has 13 fields, expected 18 (column 14 is \"tool4\")"),
        "{err}"
    );
}

#[test]
fn nan_and_infinite_values_are_input_errors() {
    for (bad, col) in [("nan", 2), ("inf", 2), ("-400", 2)] {
        let (code, err) = run_file("nan", &format!("{HEADER}\n0,{bad},1,2,3,4,5,6,7,8,1,2,3,4,5,6,7,8\n"));
        assert_eq!(code, 1);
        assert!(err.contains(&format!("bad.csv:2:{col}: column \"temp_c\"")), "{err}");
    }
}

#[test]
fn garbage_counts_that_parse_are_flagged_not_faked() {
    // Counts that are numbers but no geometry: every row solved or flagged, never NaN.
    let text = format!(
        "{HEADER}\n0,20,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1\n1,20,60000,1,60000,1,60000,1,60000,1,0,0,0,0,0,0,0,0\n2,20,,,,,,,,,,,,,,,,\n3,20,65535,65535,65535,65535,65535,65535,65535,65535,5,5,5,5,5,5,5,5\n"
    );
    let dir = scratch("garbage");
    let p = dir.join("g.csv");
    std::fs::write(&p, text).unwrap();
    let out = ok(&["run", path_str(&p)], None);
    assert!(!out.to_lowercase().contains("nan") && !out.contains("inf"), "{out}");
    let statuses: Vec<&str> = out.lines().skip(1).map(|l| l.split(',').nth(23).unwrap()).collect();
    assert_eq!(statuses.len(), 4);
    assert!(statuses.iter().all(|s| *s == "no_fix"), "{out}");
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        vec!["run", "--bogus"],
        vec!["run", "--start", "up,down,left"],
        vec!["run", "--start-joints", "1,2,3"],
        vec!["frobnicate"],
        vec!["run", "--threads", "0"],
        vec!["simulate", "--rate-hz", "0"],
        vec!["simulate", "--rate-hz", "1e300", "--duration-s", "1e300"],
        vec!["simulate", "--block", "9@1-2"],
        vec![
            "sample",
            "--wrist",
            "1,2,3,4,5,6,7,8",
            "--tool",
            "1,2,3,4,5,6,7,8",
            "--temp-c",
            "500",
        ],
        vec!["diff", "-", "-"],
        vec!["fk", "1,2,3"],
        vec!["ik", "--wrist", "1e308,1e308,0", "--tool", "0,0,0"],
        vec!["run", "-", "-"],
        vec!["run", "--cartesian", "x.csv", "--joints", "x.csv"],
    ] {
        let out = ulmd(&args, None);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

#[test]
fn a_requested_column_missing_from_a_table_is_trouble() {
    let log = good_log();
    let dir = scratch("diffcols");
    let p = dir.join("a.csv");
    std::fs::write(&p, ok(&["run"], Some(log.as_bytes()))).unwrap();
    let out = ulmd(&["diff", path_str(&p), path_str(&p), "--columns", "theta1_dgg"], None);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(":1: no column theta1_dgg (asked for with --columns)"),
        "{err}"
    );
}

#[test]
fn a_missing_log_writes_nothing_and_says_so_once() {
    let out = ulmd(&["run", "no/such/log.csv"], None);
    assert_eq!(out.status.code(), Some(1));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    assert!(err.starts_with("ulmd: error: no/such/log.csv: cannot read:"), "{err}");
}

#[test]
fn a_bad_rig_file_names_the_key_and_exits_1() {
    let dir = scratch("badrig");
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, "[sensor]\nclock_hz = 0\n").unwrap();
    let out = ulmd(&["run", "--rig", path_str(&rig)], Some(b""));
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains(&format!("rig file {}:2:12: sensor.clock_hz", path_str(&rig)))
    );
    // Values the arithmetic rather than the physics would decide are refused too.
    std::fs::write(&rig, "[sensor]\nclock_hz = 1e-300\n").unwrap();
    let out = ulmd(&["run", "--rig", path_str(&rig)], Some(b""));
    assert_eq!(out.status.code(), Some(1));
    std::fs::write(&rig, "[sensor]\nclok_hz = 1e6\n").unwrap();
    let out = ulmd(&["run", "--rig", path_str(&rig)], Some(b""));
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("clok_hz"));
}

#[test]
fn a_closed_stdout_ends_quietly_with_0() {
    let dir = scratch("pipe");
    let log = dir.join("big.csv");
    ok(
        &[
            "simulate",
            "--rate-hz",
            "2000",
            "--duration-s",
            "20",
            "-o",
            path_str(&log),
        ],
        None,
    );
    let (first, out) = first_line_then_close(&["run", path_str(&log)]);
    assert!(first.starts_with("time_s,"));
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
}

#[test]
fn file_outputs_appear_whole_or_not_at_all() {
    let dir = scratch("atomic");
    let bad = dir.join("bad.csv");
    let mut log = good_log();
    log.push_str("9.0,20,oops\n");
    std::fs::write(&bad, log).unwrap();
    let out_path = dir.join("out.csv");
    let joints = dir.join("joints.csv");
    let out = ulmd(
        &[
            "run",
            path_str(&bad),
            "-o",
            path_str(&out_path),
            "--joints",
            path_str(&joints),
        ],
        None,
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(!out_path.exists() && !joints.exists());
    // Nothing left behind in the directory but the input.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);

    let good = dir.join("good.csv");
    std::fs::write(&good, good_log()).unwrap();
    ok(
        &[
            "run",
            path_str(&good),
            "-o",
            path_str(&out_path),
            "--joints",
            path_str(&joints),
            "--cartesian",
            path_str(&dir.join("cart.csv")),
        ],
        None,
    );
    let combined = std::fs::read_to_string(&out_path).unwrap();
    let j = std::fs::read_to_string(&joints).unwrap();
    assert_eq!(combined.lines().count(), 11);
    assert_eq!(j.lines().count(), 11);
    assert!(j.starts_with("time_s,theta1_deg,"));
}

#[test]
fn outputs_follow_symlinks_and_write_pipes_and_devices_directly() {
    let dir = scratch("links");
    let log = dir.join("log.csv");
    std::fs::write(&log, good_log()).unwrap();
    let target = dir.join("target.csv");
    std::fs::write(&target, "old\n").unwrap();
    let link = dir.join("link.csv");
    std::os::unix::fs::symlink("target.csv", &link).unwrap();
    ok(&["run", path_str(&log), "-o", path_str(&link)], None);
    assert!(
        std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(),
        "the link is kept"
    );
    assert!(
        std::fs::read_to_string(&target).unwrap().starts_with("time_s,"),
        "the target is written"
    );
    // A device is written to, not replaced.
    ok(&["run", path_str(&log), "-o", "/dev/null"], None);
    assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
}

#[test]
fn an_absurd_encoder_angle_is_an_input_error() {
    let (code, err) = run_file(
        "encoder",
        &format!("{HEADER},theta6_deg\n0,20,1,2,3,4,5,6,7,8,1,2,3,4,5,6,7,8,1e300\n"),
    );
    assert_eq!(code, 1);
    assert!(
        err.contains("bad.csv:2:19: column \"theta6_deg\": expected an angle in degrees, within ±720"),
        "{err}"
    );
}

#[test]
fn rows_before_a_bad_line_are_written_whatever_the_threads() {
    let dir = scratch("midlog");
    let mut lines: Vec<String> = ok(&["simulate", "--rate-hz", "400", "--duration-s", "10"], None)
        .lines()
        .map(String::from)
        .collect();
    lines[2501] = "1.0,20,1,abc,3,4,5,6,7,8,1,2,3,4,5,6,7,8".to_string();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let mut outputs = Vec::new();
    for args in [
        vec!["--threads", "1"],
        vec!["--threads", "2"],
        vec!["--block-size", "7"],
        vec![],
    ] {
        let mut a = vec!["run", path_str(&bad)];
        a.extend_from_slice(&args);
        let out = ulmd(&a, None);
        assert_eq!(out.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&out.stderr).contains("bad.csv:2502:4:"));
        outputs.push(out.stdout);
    }
    // The header and the 2500 rows before line 2502, the same bytes on every path.
    assert_eq!(String::from_utf8_lossy(&outputs[0]).lines().count(), 2501);
    assert!(outputs.iter().all(|o| *o == outputs[0]));
}

#[test]
fn dev_stdout_appends_and_a_replaced_file_keeps_its_mode() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("devstdout");
    let log = dir.join("log.csv");
    std::fs::write(&log, good_log()).unwrap();
    let app = dir.join("app.txt");
    std::fs::write(&app, "precious\n").unwrap();
    let f = std::fs::OpenOptions::new().append(true).open(&app).unwrap();
    let st = Command::new(bin())
        .args(["run", path_str(&log), "-o", "/dev/stdout"])
        .stdout(f)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&app).unwrap();
    assert!(text.starts_with("precious\ntime_s,"), "{text}");
    let keep = dir.join("keep.csv");
    std::fs::write(&keep, "x\n").unwrap();
    std::fs::set_permissions(&keep, std::fs::Permissions::from_mode(0o640)).unwrap();
    ok(&["run", path_str(&log), "-o", path_str(&keep)], None);
    assert_eq!(std::fs::metadata(&keep).unwrap().permissions().mode() & 0o777, 0o640);
    // Two tables into one place, also through a link.
    std::os::unix::fs::symlink("keep.csv", dir.join("lnk.csv")).unwrap();
    let out = ulmd(
        &[
            "run",
            path_str(&log),
            "-o",
            path_str(&keep),
            "--joints",
            path_str(&dir.join("lnk.csv")),
        ],
        None,
    );
    assert_eq!(out.status.code(), Some(2));
    let out = ulmd(&["run", path_str(&log), "--cartesian", "-", "--joints", "-"], None);
    assert_eq!(out.status.code(), Some(2));
}
