//! The shipped fixtures (`fixtures/`): every simulated log regenerates byte for byte from
//! its recorded arguments, `ulmd run` reproduces every expected output (checked with
//! `ulmd diff`, as a lab's CI would), every expected output agrees with the simulator's
//! truth within what count rounding and noise allow, and every malformed log gives its
//! recorded error.

use std::path::{Path, PathBuf};
use std::process::Command;

use super::common::{Table, agree, bin, bounds, ok, path_str, scratch, ulmd};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn simulated() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(fixtures())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("simulate.args").exists())
        .collect();
    v.sort();
    assert!(v.len() >= 6, "{v:?}");
    v
}

fn args_of(dir: &Path, file: &str) -> Vec<String> {
    match std::fs::read_to_string(dir.join(file)) {
        Ok(s) => s.split_whitespace().map(String::from).collect(),
        Err(_) => Vec::new(),
    }
}

#[test]
fn simulated_logs_regenerate_byte_for_byte() {
    for dir in simulated() {
        let name = dir.file_name().unwrap().to_str().unwrap().to_string();
        let tmp = scratch(&format!("regen-{name}"));
        let (log, truth) = (tmp.join("log.csv"), tmp.join("truth.csv"));
        let mut a: Vec<String> = vec!["simulate".into()];
        a.extend(args_of(&dir, "simulate.args"));
        a.extend([
            "-o".into(),
            path_str(&log).into(),
            "--truth".into(),
            path_str(&truth).into(),
        ]);
        ok(&a.iter().map(String::as_str).collect::<Vec<_>>(), None);
        for f in ["log.csv", "truth.csv"] {
            let want = std::fs::read(dir.join(f)).unwrap();
            let got = std::fs::read(tmp.join(f)).unwrap();
            assert!(want == got, "{name}/{f} does not regenerate from simulate.args");
        }
    }
}

#[test]
fn run_reproduces_every_expected_output() {
    for dir in simulated() {
        let mut a: Vec<String> = vec!["run".into(), path_str(&dir.join("log.csv")).into()];
        a.extend(args_of(&dir, "run.args"));
        let out = ok(&a.iter().map(String::as_str).collect::<Vec<_>>(), None);
        let expected = dir.join("expected.csv");
        let d = ulmd(&["diff", "-", path_str(&expected)], Some(out.as_bytes()));
        assert!(
            d.status.success(),
            "{}: {}",
            dir.display(),
            String::from_utf8_lossy(&d.stdout)
        );
    }
}

#[test]
fn expected_outputs_agree_with_the_truth() {
    for dir in simulated() {
        let args = args_of(&dir, "simulate.args");
        let noise = args
            .iter()
            .position(|a| a == "--noise-counts")
            .map_or(0.0, |k| args[k + 1].parse().unwrap());
        let out = Table::parse(&std::fs::read_to_string(dir.join("expected.csv")).unwrap());
        let truth = Table::parse(&std::fs::read_to_string(dir.join("truth.csv")).unwrap());
        assert_eq!(out.rows.len(), truth.rows.len());
        let compared = agree(&out, &truth, &bounds(noise));
        assert!(
            compared * 10 >= out.rows.len() * 6,
            "{}: only {compared} rows compared",
            dir.display()
        );
    }
}

#[test]
fn every_malformed_log_gives_its_recorded_error() {
    let dir = fixtures().join("malformed");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "csv") {
            n += 1;
            let name = p.file_name().unwrap().to_str().unwrap();
            let out = Command::new(bin())
                .current_dir(&dir)
                .args(["run", name])
                .output()
                .unwrap();
            let want = std::fs::read_to_string(p.with_extension("stderr")).unwrap();
            assert_eq!(out.status.code(), Some(1), "{name}");
            assert_eq!(String::from_utf8_lossy(&out.stderr), want, "{name}");
            assert!(want.contains(&format!("{name}:")), "{name}: the message names the file");
        }
    }
    assert!(n >= 10);
}
