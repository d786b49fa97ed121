//! The end of a run and batches: a summary line whose counts are the table's, CI gates,
//! one output per log.

use std::path::Path;

use crate::common::{Table, path_str, scratch, ulmd};

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
        .join("log.csv")
        .display()
        .to_string()
}

/// (ok, flagged, no_fix) counted from a table.
fn statuses(text: &str) -> (usize, usize, usize) {
    let t = Table::parse(text);
    let n = |s: &str| (0..t.rows.len()).filter(|&i| t.text(i, "status") == s).count();
    (n("ok"), n("flagged"), n("no_fix"))
}

#[test]
fn the_summary_line_counts_what_the_table_holds() {
    let out = ulmd(&["run", &fixture("reach")], None);
    assert!(out.status.success());
    let table = String::from_utf8(out.stdout).unwrap();
    let (ok, flagged, no_fix) = statuses(&table);
    assert!(flagged > 0 && no_fix > 0, "the reach fixture has both");
    let err = String::from_utf8(out.stderr).unwrap();
    let want = format!(
        "ulmd: {} rows: {ok} ok, {flagged} flagged, {no_fix} no_fix",
        ok + flagged + no_fix
    );
    assert!(err.starts_with(&want), "{err}\nwant {want}");
    assert!(err.contains("unreachable") && err.contains("rows/s"), "{err}");
    assert_eq!(err.lines().count(), 1);
    let quiet = ulmd(&["run", "-q", &fixture("reach")], None);
    assert!(quiet.stderr.is_empty());
}

#[test]
fn fail_on_gates_ci_after_the_outputs_are_whole() {
    let dir = scratch("fail-on");
    let out = dir.join("reach.csv");
    let r = ulmd(
        &["run", &fixture("reach"), "--fail-on", "flagged", "-o", path_str(&out)],
        None,
    );
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    let (_, flagged, no_fix) = statuses(&std::fs::read_to_string(&out).unwrap());
    assert!(
        err.contains(&format!("{flagged} of 200 rows flagged, {no_fix} no_fix")),
        "{err}"
    );
    assert_eq!(
        ulmd(&["run", &fixture("reach"), "--fail-on", "no_fix"], None)
            .status
            .code(),
        Some(1)
    );
    for gate in ["flagged", "no_fix"] {
        let r = ulmd(&["run", &fixture("clean_sweep"), "--fail-on", gate], None);
        assert_eq!(r.status.code(), Some(0), "{gate}");
    }
}

#[test]
fn a_batch_writes_one_output_per_log_and_names_the_bad_one() {
    let dir = scratch("batch");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    for f in ["clean_sweep", "reach", "blocked"] {
        std::fs::copy(fixture(f), logs.join(format!("{f}.csv"))).unwrap();
    }
    std::fs::write(logs.join("corrupt.csv"), "time_s,wrist1\n0,12\n").unwrap();
    let results = dir.join("results");
    let mut args = vec!["run".to_string(), "--out-dir".into(), path_str(&results).into()];
    let mut names: Vec<_> = std::fs::read_dir(&logs).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    args.extend(names.iter().map(|p| path_str(p).to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let r = ulmd(&args, None);
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("corrupt.csv:1: missing required columns"), "{err}");
    assert!(err.contains("1 of 4 logs failed"), "{err}");
    for f in ["clean_sweep", "reach", "blocked"] {
        let got = std::fs::read(results.join(format!("{f}.csv"))).unwrap();
        let alone = ulmd(&["run", "-q", &fixture(f)], None).stdout;
        assert_eq!(got, alone, "{f}: a batch output is the log run alone");
    }
    assert!(!results.join("corrupt.csv").exists());
}

#[test]
fn csv_tsv_and_json_lines_hold_the_same_table() {
    let log = fixture("reach");
    let csv = String::from_utf8(ulmd(&["run", "-q", &log], None).stdout).unwrap();
    let tsv = String::from_utf8(ulmd(&["run", "-q", &log, "--format", "tsv"], None).stdout).unwrap();
    assert_eq!(
        tsv,
        csv.replace(',', "\t"),
        "TSV is the CSV with tabs (no field holds a comma)"
    );
    let jsonl = String::from_utf8(ulmd(&["run", "-q", &log, "--format", "jsonl"], None).stdout).unwrap();
    let mut lines = csv.lines();
    let names: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<&str> = lines.collect();
    assert_eq!(jsonl.lines().count(), rows.len(), "one object per row, no header");
    for (line, row) in jsonl.lines().zip(&rows) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"));
        let obj = v.as_object().unwrap();
        assert_eq!(obj.keys().map(String::as_str).collect::<Vec<_>>().len(), names.len());
        for (name, field) in names.iter().zip(row.split(',')) {
            let got = &obj[*name];
            if field.is_empty() {
                assert!(got.is_null(), "{name}: {got} for an empty field");
            } else if let Ok(x) = field.parse::<f64>() {
                assert_eq!(got.as_f64(), Some(x), "{name}: a number as a number");
            } else {
                assert_eq!(got.as_str(), Some(field), "{name}");
            }
        }
    }
    // The separate tables come from the same list of columns.
    let joints =
        String::from_utf8(ulmd(&["run", "-q", &log, "--joints", "-", "--format", "jsonl"], None).stdout).unwrap();
    let first: serde_json::Value = serde_json::from_str(joints.lines().next().unwrap()).unwrap();
    assert!(first.get("theta1_deg").is_some() && first.get("wrist_x_m").is_none());
}
