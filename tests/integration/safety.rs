//! Nothing lost, nothing silent: outputs never destroy inputs, interruption loses nothing,
//! outputs are whole or the run fails, reading is bounded, diff follows diff(1), the
//! one-off commands say what is true, the repository documents itself.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{bin, first_line_then_close, ok, path_str, scratch, ulmd};

fn log_text() -> String {
    ok(&["simulate", "--duration-s", "1"], None)
}

fn shell(script: &str) -> std::process::Output {
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .env("ULMD", bin())
        .output()
        .expect("sh runs")
}

/// Writes `text` to `dir/name` and returns the path.
fn put(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Expects a usage error (exit 2) naming `what`, and `file` unchanged.
fn refused(args: &[&str], stdin: Option<&[u8]>, file: &Path, what: &str) {
    let before = std::fs::read(file).unwrap();
    let out = ulmd(args, stdin);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(what), "{args:?}: {err}");
    assert_eq!(
        std::fs::read(file).unwrap(),
        before,
        "{args:?} changed {}",
        file.display()
    );
}

#[test]
fn an_output_that_is_an_input_is_refused_before_anything_is_written() {
    let dir = scratch("same-file");
    let log = put(&dir, "log.csv", &log_text());
    let l = path_str(&log);
    refused(&["run", l, "-o", l], None, &log, "both an input and an output");
    let rig = put(&dir, "lab.toml", "[tool]\nlength_m = 0.1\n");
    refused(
        &["run", "--rig", path_str(&rig), l, "-o", path_str(&rig)],
        None,
        &rig,
        "both an input and an output",
    );
    // Through a hard link and a symbolic link: the same file by identity, not by name.
    let hard = dir.join("hard.csv");
    std::fs::hard_link(&log, &hard).unwrap();
    refused(&["run", l, "--joints", path_str(&hard)], None, &log, "the same file");
    let soft = dir.join("soft.csv");
    std::os::unix::fs::symlink(&log, &soft).unwrap();
    refused(&["run", path_str(&soft), "--cartesian", l], None, &log, "the same file");
    // The file behind stdin, and the second of two logs.
    let f = std::fs::File::open(&log).unwrap();
    let out = Command::new(bin())
        .args(["run", "-", "-o", l])
        .stdin(f)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let other = put(&dir, "other.csv", &log_text());
    refused(&["run", path_str(&other), l, "-o", l], None, &log, "both an input");
    // Appending stdout onto the log being read.
    let out = shell(&format!("\"$ULMD\" run {l} >> {l}"));
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    // simulate: its joints plan is an input.
    let plan = put(
        &dir,
        "plan.csv",
        "time_s,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n0,20,30,-140,30,-45,20\n",
    );
    let p = path_str(&plan);
    refused(&["simulate", "--joints-csv", p, "-o", p], None, &plan, "both an input");
    assert_eq!(
        std::fs::read_to_string(&log).unwrap(),
        std::fs::read_to_string(&other).unwrap()
    );
}

#[test]
fn two_outputs_on_one_file_are_refused() {
    let dir = scratch("two-outputs");
    let log = put(&dir, "log.csv", &log_text());
    std::fs::create_dir(dir.join("sub")).unwrap();
    let x = dir.join("x.csv");
    let via = dir.join("sub/../x.csv");
    for args in [
        vec!["run", path_str(&log), "-o", path_str(&x), "--joints", path_str(&via)],
        vec!["simulate", "-o", path_str(&x), "--truth", path_str(&via)],
    ] {
        let out = ulmd(&args, None);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("the same file") || err.contains("two outputs"), "{err}");
        assert!(!x.exists(), "{args:?} wrote x.csv");
    }
}

/// Spawns `ulmd run - -o out` and feeds it half a log, so that it waits mid-run.
fn interrupted(sig: i32) -> (Option<i32>, Vec<String>, String) {
    let dir = scratch(&format!("signal-{sig}"));
    let out = dir.join("out.csv");
    std::fs::write(&out, "old contents\n").unwrap();
    let log = log_text();
    let mut child = Command::new(bin())
        .args(["run", "-", "-o", path_str(&out)])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(&log.as_bytes()[..log.len() / 2]).unwrap();
    stdin.flush().unwrap();
    // The temporary file exists once the output is open.
    let t0 = Instant::now();
    let listing = || -> Vec<String> {
        std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect()
    };
    while listing().len() < 2 {
        assert!(t0.elapsed() < Duration::from_secs(20), "no temporary file appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, sig) };
    let status = child.wait().unwrap();
    drop(stdin);
    (status.code(), listing(), std::fs::read_to_string(&out).unwrap())
}

#[test]
fn interruption_removes_the_temporary_files_and_keeps_the_old_output() {
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143), (libc::SIGHUP, 129)] {
        let (status, files, contents) = interrupted(sig);
        assert_eq!(status, Some(code), "signal {sig}");
        assert_eq!(files, vec!["out.csv".to_string()], "signal {sig}");
        assert_eq!(contents, "old contents\n");
    }
}

#[test]
fn stdout_closing_early_ends_only_the_stdout_table() {
    let dir = scratch("head");
    let log = dir.join("big.csv");
    ok(
        &[
            "simulate",
            "--rate-hz",
            "2000",
            "--duration-s",
            "10",
            "-o",
            path_str(&log),
        ],
        None,
    );
    let joints = dir.join("j.csv");
    let (first, out) = first_line_then_close(&["run", path_str(&log), "-o", "-", "--joints", path_str(&joints)]);
    assert!(first.starts_with("time_s,"));
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = std::fs::read_to_string(&joints).unwrap().lines().count();
    assert_eq!(rows, 20_001, "the joints file must be complete");
}

#[test]
fn a_closed_or_full_stdout_and_a_full_stderr_are_reported() {
    let dir = scratch("closed");
    let log = put(&dir, "log.csv", &log_text());
    let l = path_str(&log);
    for (script, code) in [
        (format!("\"$ULMD\" run {l} >&-"), 1),
        (format!("\"$ULMD\" run {l} >/dev/full"), 1),
        ("\"$ULMD\" fk 10,20,30,0,45,0 >&-".to_string(), 1),
        ("\"$ULMD\" run /nonexistent/log.csv 2>/dev/full".to_string(), 1),
        ("\"$ULMD\" help run >/dev/full".to_string(), 1),
        ("\"$ULMD\" --version >/dev/full".to_string(), 1),
        ("\"$ULMD\" --version >/dev/null".to_string(), 0),
        (format!("\"$ULMD\" run {l} >/dev/null"), 0),
    ] {
        let out = shell(&script);
        assert_eq!(
            out.status.code(),
            Some(code),
            "{script}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = shell(&format!("\"$ULMD\" run {l} >&-"));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("stdout"),
        "a message says why"
    );
}

/// Runs `ulmd run` on `bytes` from a file; returns (exit code, stderr).
fn run_bytes(name: &str, bytes: &[u8]) -> (Option<i32>, String, String) {
    let dir = scratch(name);
    let p = dir.join("log.csv");
    std::fs::write(&p, bytes).unwrap();
    let out = ulmd(&["run", path_str(&p)], None);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).replace(path_str(&p), "log.csv"),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

#[test]
fn reading_is_bounded_on_any_input() {
    // A line over the documented limit, in bounded memory, naming the line.
    let mut text = log_text().into_bytes();
    let cut = text.iter().position(|&b| b == b'\n').unwrap() + 1;
    let mut long = text[..cut].to_vec();
    long.extend(std::iter::repeat_n(b'7', 2 << 20));
    let (code, err, _) = run_bytes("long-line", &long);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("log.csv:2: the line is longer than 1048576 bytes"),
        "{err}"
    );
    // /dev/zero fails within a second.
    let t0 = Instant::now();
    let out = ulmd(&["run", "/dev/zero"], None);
    assert_eq!(out.status.code(), Some(1));
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/dev/zero:1: the line is longer"));
    // CR-only line endings end lines, and errors name the right line.
    let cr: Vec<u8> = text.iter().map(|&b| if b == b'\n' { b'\r' } else { b }).collect();
    let (code, _, out) = run_bytes("cr-ok", &cr);
    assert_eq!(code, Some(0));
    assert_eq!(out.lines().count(), text.iter().filter(|&&b| b == b'\n').count());
    let mut bad = cr.clone();
    let third = bad.iter().enumerate().filter(|(_, b)| **b == b'\r').nth(2).unwrap().0 + 1;
    bad[third + 4] = b'x';
    let (code, err, _) = run_bytes("cr-bad", &bad);
    assert_eq!(code, Some(1));
    assert!(err.contains("log.csv:4:"), "{err}");
    // A header found after blank lines is named on its own line.
    let mut late = b"\n\n".to_vec();
    late.extend_from_slice(b"time_s,wrist1\n0,1\n");
    let (code, err, _) = run_bytes("late-header", &late);
    assert_eq!(code, Some(1));
    assert!(err.contains("log.csv:3: missing required columns"), "{err}");
    // An unclosed quote at the end of the file.
    text.extend_from_slice(b"1.0,\"20");
    let (code, err, _) = run_bytes("open-quote", &text);
    assert_eq!(code, Some(1));
    assert!(err.contains("a quoted field is not closed"), "{err}");
    // A header that is one column holding ';' hints at the delimiter.
    let semi = log_text().replace(',', ";");
    let (code, err, _) = run_bytes("semicolons", semi.as_bytes());
    assert_eq!(code, Some(1));
    assert!(err.contains("';'-separated"), "{err}");
}

#[test]
fn a_gzip_log_is_recognised_by_its_bytes() {
    let text = log_text();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(text.as_bytes()).unwrap();
    // Named .csv: recognised by content, not by name.
    let (code, err, out) = run_bytes("gzip", &gz.finish().unwrap());
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(out, ok(&["run"], Some(text.as_bytes())));
    let (code, err, _) = run_bytes("gzip-bad", &[0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 3, 1, 2]);
    assert_eq!(code, Some(1));
    assert!(err.contains("gzip"), "{err}");
}

#[test]
fn diff_follows_diff_1() {
    let dir = scratch("diff-codes");
    let a = put(&dir, "a.csv", "time_s,x_m,theta1_deg\n0,1.7e308,10\n1,2,20\n");
    let b = put(&dir, "b.csv", "time_s,x_m,theta1_deg\n0,-1.7e308,10\n1,2,20\n");
    let code = |args: &[&str]| ulmd(args, None).status.code();
    assert_eq!(code(&["diff", path_str(&a), path_str(&a)]), Some(0));
    // A deviation that is not a number is a difference.
    assert_eq!(code(&["diff", path_str(&a), path_str(&b)]), Some(1));
    let out = ulmd(&["diff", path_str(&a), path_str(&b)], None);
    assert!(String::from_utf8_lossy(&out.stdout).contains("line 2 x_m"));
    let dup = put(&dir, "dup.csv", "time_s,x_m,x_m\n0,1,1\n");
    let ragged = put(&dir, "ragged.csv", "time_s,x_m,theta1_deg\n0,1\n");
    for args in [
        vec!["diff", "/nonexistent.csv", path_str(&a)],
        vec!["diff", path_str(&dup), path_str(&a)],
        vec!["diff", path_str(&a), path_str(&ragged)],
        vec!["diff", path_str(&a), path_str(&a), "--columns", "y_m"],
    ] {
        let out = ulmd(&args, None);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(!out.stderr.is_empty());
    }
    let out = ulmd(&["diff", path_str(&a), path_str(&ragged)], None);
    assert!(String::from_utf8_lossy(&out.stderr).contains("ragged.csv:2:3: row has 2 fields"));
}

#[test]
fn the_one_off_commands_say_what_is_true() {
    // A tool point that is not a tool length from the wrist.
    let out = ok(&["ik", "--wrist", "0.2,0.3,0.4", "--tool", "0.5,0.3,0.48"], None);
    for row in out.lines().skip(1) {
        assert!(row.contains("inconsistent_ranges"), "{row}");
        assert!(row.contains(",false,"), "{row}");
    }
    // A consistent pair is feasible where the limits allow.
    let fk = crate::common::Table::parse(&ok(&["fk", "20,30,-140,30,-45,20"], None));
    let pt = |name: &str| {
        ["x", "y", "z"]
            .map(|x| fk.text(0, &format!("{name}_{x}_m")).to_string())
            .join(",")
    };
    let out = ok(&["ik", "--wrist", &pt("wrist"), "--tool", &pt("tool")], None);
    assert!(out.lines().skip(1).any(|r| r.contains(",true,")), "{out}");
    assert!(!out.contains("inconsistent_ranges"), "{out}");
    // All wrist receivers at 0: blocked, said so.
    let out = ok(
        &["sample", "--wrist", "0,0,0,0,0,0,0,0", "--tool", "0,0,0,0,0,0,0,0"],
        None,
    );
    assert!(out.contains("every receiver is blocked"), "{out}");
    // A flag the mode ignores, and a window that ends before it starts.
    let dir = scratch("oneoff");
    let plan = put(
        &dir,
        "plan.csv",
        "time_s,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n0,20,30,-140,30,-45,20\n",
    );
    for args in [
        vec!["simulate", "--joints-csv", path_str(&plan), "--duration-s", "3"],
        vec!["simulate", "--joints-csv", path_str(&plan), "--rate-hz", "50"],
    ] {
        assert_eq!(ulmd(&args, None).status.code(), Some(2), "{args:?}");
    }
    let out = ulmd(&["simulate", "--block", "3,6@2-1"], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("ends (1 s) before it starts (2 s)"));
    // Help texts are whole sentences: the short help of --block names its example.
    let help = ok(&["simulate", "-h"], None);
    assert!(help.contains("(the paper's Figure 19)"), "{help}");
}

#[test]
fn every_document_the_repository_cites_is_in_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut cited = std::collections::BTreeSet::new();
    let mut stack: Vec<PathBuf> = ["src", "tests", "benches", "fixtures", "docs", "README.md"]
        .iter()
        .map(|p| root.join(p))
        .collect();
    while let Some(p) = stack.pop() {
        if p.is_dir() {
            stack.extend(std::fs::read_dir(&p).unwrap().map(|e| e.unwrap().path()));
            continue;
        }
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !["rs", "md", "toml", "sh"].contains(&ext) {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        for word in text.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == '/' || c == '.')) {
            if let Some(stem) = word.strip_suffix(".md")
                && !stem.is_empty()
                && !word.contains("..")
            {
                cited.insert((word.to_string(), p.clone()));
            }
        }
    }
    assert!(cited.iter().any(|(w, _)| w == "docs/equations.md"));
    for (word, at) in &cited {
        let name = Path::new(word).file_name().unwrap();
        let found = root.join(word).exists()
            || at.parent().unwrap().join(word).exists()
            || ["docs", "fixtures", "."]
                .iter()
                .any(|d| root.join(d).join(name).exists())
            || std::fs::read_dir(root.join("fixtures"))
                .unwrap()
                .any(|e| e.unwrap().path().join(name).exists());
        assert!(
            found,
            "{} cites {word}, which the repository does not have",
            at.display()
        );
    }
}
