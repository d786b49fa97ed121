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

/// A fresh scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ulmd-test-{}-{name}", std::process::id()));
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
