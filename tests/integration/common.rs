//! Running the binary and reading its CSV output.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_ulmd")
}

/// Runs `ulmd args…` with `stdin`.
pub fn ulmd(args: &[&str], stdin: Option<&[u8]>) -> Output {
    let mut child = Command::new(bin())
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("ulmd runs");
    {
        let mut inp = child.stdin.take().unwrap();
        if let Some(s) = stdin {
            // The child may exit before reading everything (an error on line 2).
            let _ = inp.write_all(s);
        }
    }
    child.wait_with_output().unwrap()
}

/// Runs `ulmd args…`, reads the first line of its stdout and closes the pipe, as
/// `| head -1` would; returns that line and how the process ended.
pub fn first_line_then_close(args: &[&str]) -> (String, Output) {
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("ulmd runs");
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    // The reader is dropped here.
    (first, child.wait_with_output().unwrap())
}

/// Runs and insists on success; returns stdout.
pub fn ok(args: &[&str], stdin: Option<&[u8]>) -> String {
    let out = ulmd(args, stdin);
    assert!(
        out.status.success(),
        "ulmd {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A fresh scratch directory for one test, under cargo's scratch space in `target/`
/// (emptied at the next run of the same test, so nothing collects in /tmp).
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("ulmd-test-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A CSV table as rows of column → text.
pub struct Table {
    pub rows: Vec<HashMap<String, String>>,
}

impl Table {
    pub fn parse(text: &str) -> Table {
        let mut rdr = csv::Reader::from_reader(text.as_bytes());
        let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
        let rows = rdr
            .records()
            .map(|r| {
                let r = r.unwrap();
                header.iter().cloned().zip(r.iter().map(String::from)).collect()
            })
            .collect();
        Table { rows }
    }

    pub fn num(&self, row: usize, col: &str) -> Option<f64> {
        let s = &self.rows[row][col];
        if s.is_empty() { None } else { Some(s.parse().unwrap()) }
    }

    pub fn text(&self, row: usize, col: &str) -> &str {
        &self.rows[row][col]
    }
}

/// Difference of two angles in degrees, modulo 360.
pub fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// Error bounds of a comparison with the simulator's truth.
pub struct Bounds {
    pub pos_m: f64,
    pub arm_deg: f64,
    pub wrist_deg: f64,
}

pub fn bounds(noise_counts: f64) -> Bounds {
    let k = 1.0 + 6.0 * noise_counts; // (0.5 + 3σ) / 0.5
    Bounds {
        pos_m: 1e-3 * k,
        arm_deg: 0.4 * k,
        wrist_deg: 1.15 * k,
    }
}

/// Every solved row agrees with the truth within `b`; labels agree except where the truth
/// itself is on a branch boundary (θ5 inside the wrist threshold).
pub fn agree(out: &Table, truth: &Table, b: &Bounds) -> usize {
    let mut compared = 0;
    for i in 0..out.rows.len() {
        if truth.text(i, "reachable") != "true" || out.text(i, "status") == "no_fix" {
            continue;
        }
        compared += 1;
        for p in ["wrist", "tool"] {
            for x in ["x", "y", "z"] {
                let c = format!("{p}_{x}_m");
                let (g, t) = (out.num(i, &c).unwrap(), truth.num(i, &c).unwrap());
                assert!((g - t).abs() < b.pos_m, "row {i} {c}: {g} vs {t}");
            }
        }
        let t5 = truth.num(i, "theta5_deg").unwrap();
        let s5 = t5.to_radians().sin().abs();
        // Near the stretched (or folded) arm θ2 and θ3 move by |δQ| / |k6|: the elbow
        // singularity's sensitivity.
        let t3 = truth.num(i, "theta3_deg").unwrap().to_radians();
        let k6 = (-0.0191 * t3.sin() + 0.4331 * t3.cos()).abs();
        let arm_deg = b.arm_deg.max((b.pos_m / k6).to_degrees());
        let wrist_singular = out.text(i, "flags").contains("wrist_singular");
        for k in 1..=5 {
            let c = format!("theta{k}_deg");
            let (g, t) = (out.num(i, &c).unwrap(), truth.num(i, &c).unwrap());
            let tol = match k {
                1 => b.arm_deg,
                2 | 3 => arm_deg,
                4 if wrist_singular => continue, // held: θ4 and θ6 are one there
                4 => b.wrist_deg / s5,
                _ => b.wrist_deg,
            };
            assert!(angle_diff_deg(g, t) < tol, "row {i} {c}: {g} vs {t} (tol {tol})");
        }
        assert_eq!(out.text(i, "shoulder"), truth.text(i, "shoulder"), "row {i}");
        if !out.text(i, "flags").contains("elbow_singular") {
            assert_eq!(out.text(i, "elbow"), truth.text(i, "elbow"), "row {i}");
        }
        if s5 > 0.0349 {
            assert_eq!(out.text(i, "wrist"), truth.text(i, "wrist"), "row {i} θ5 {t5}");
        }
    }
    compared
}
