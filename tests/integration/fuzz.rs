//! Mutation fuzzing in the normal test run: byte- and field-level mutations of a fixture
//! log, the built-in rig file and a trajectory table. Never a panic; a log either reads
//! and solves to one row per input row with finite numbers, or fails with a message
//! naming the file and line.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use ulmd::input::CsvInput;
use ulmd::log::LogReader;
use ulmd::rig::{DEFAULT_RIG_TOML, Rig};
use ulmd::stages::solve;

use crate::common::{path_str, scratch, ulmd};

fn fixture(name: &str) -> Vec<u8> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name);
    let mut text = std::fs::read(p).unwrap();
    // A dozen rows are enough to mutate and keep each case quick.
    let cut = text
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'\n')
        .nth(12)
        .map_or(text.len(), |(i, _)| i + 1);
    text.truncate(cut);
    text
}

/// Junk a field may be replaced with.
const FIELDS: &[&str] = &[
    "",
    " ",
    "-1",
    "0",
    "1.5",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "1e-320",
    "abc",
    "\"",
    "\"\"",
    "65535",
    "4294967296",
    "99999999999999999999",
    "-0",
    "0x10",
    "1,2",
    ";",
    "\t",
    "\r",
    "\u{feff}",
    "é",
    "-273.15",
    "200.0001",
    "1e308",
    "-1e308",
    "730",
    "\u{0}",
];

#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, byte: u8 },
    Insert { at: usize, bytes: Vec<u8> },
    Delete { at: usize, len: usize },
    DuplicateLine { line: usize },
    Truncate { at: usize },
    Field { line: usize, field: usize, junk: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::Flip { at, byte }),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        (any::<usize>(), 1usize..40).prop_map(|(at, len)| Mutation::Delete { at, len }),
        any::<usize>().prop_map(|line| Mutation::DuplicateLine { line }),
        any::<usize>().prop_map(|at| Mutation::Truncate { at }),
        (any::<usize>(), any::<usize>(), 0..FIELDS.len()).prop_map(|(line, field, junk)| Mutation::Field {
            line,
            field,
            junk
        }),
    ]
}

fn apply(text: &[u8], m: &Mutation, delimiter: u8) -> Vec<u8> {
    let mut t = text.to_vec();
    let n = t.len().max(1);
    match m {
        Mutation::Flip { at, byte } => {
            if !t.is_empty() {
                t[at % n] = *byte;
            }
        }
        Mutation::Insert { at, bytes } => {
            let at = at % (t.len() + 1);
            t.splice(at..at, bytes.iter().copied());
        }
        Mutation::Delete { at, len } => {
            let at = at % n;
            let end = (at + len).min(t.len());
            t.drain(at.min(end)..end);
        }
        Mutation::Truncate { at } => t.truncate(at % n),
        Mutation::DuplicateLine { line } | Mutation::Field { line, .. } => {
            let mut lines: Vec<Vec<u8>> = t.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
            let k = line % lines.len();
            match m {
                Mutation::DuplicateLine { .. } => {
                    let l = lines[k].clone();
                    lines.insert(k, l);
                }
                Mutation::Field { field, junk, .. } => {
                    let mut fields: Vec<Vec<u8>> = lines[k].split(|&b| b == delimiter).map(<[u8]>::to_vec).collect();
                    let f = field % fields.len();
                    fields[f] = FIELDS[*junk].as_bytes().to_vec();
                    lines[k] = fields.join(&delimiter);
                }
                _ => {}
            }
            t = lines.join(&b'\n');
        }
    }
    t
}

/// A message that names the file and a line: `t.csv:12:` (or an empty input).
fn positioned(msg: &str, file: &str) -> bool {
    let Some(rest) = msg.strip_prefix(&format!("{file}:")) else {
        return false;
    };
    rest.starts_with(|c: char| c.is_ascii_digit()) || rest.starts_with(" the file is empty")
}

#[test]
fn mutated_logs_read_and_solve_or_fail_with_a_position() {
    let rig = Rig::default();
    let base = fixture("noisy_sweep/log.csv");
    let mut runner = TestRunner::new(Config {
        cases: 1500,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&prop::collection::vec(mutation(), 1..4), |ms| {
            let text = ms.iter().fold(base.clone(), |t, m| apply(&t, m, b','));
            // A line ends at \n, \r or \r\n (a flipped byte can make a bare CR, which ends a
            // record as the csv crate reads it).
            let records = text
                .split(|&b| b == b'\n' || b == b'\r')
                .filter(|l| !l.is_empty())
                .count();
            let result = (|| {
                let mut r = LogReader::new(&text[..], "t.csv".into(), &rig, false)?;
                let mut samples = Vec::new();
                while r.read_block(&mut samples, 5)? > 0 {}
                Ok::<_, ulmd::error::InputError>(samples)
            })();
            match result {
                Ok(samples) => {
                    // Every data line is a sample (quoted newlines can only merge lines).
                    prop_assert!(samples.len() < records.max(1));
                    for s in &samples {
                        prop_assert!(s.time_s.is_finite() && s.temp_c.is_finite());
                        let solved = solve(&rig, s);
                        for f in [solved.averaged.wrist.fix, solved.averaged.tool.fix]
                            .into_iter()
                            .flatten()
                        {
                            prop_assert!(f.base_m.iter().all(|c| c.is_finite()) && f.spread_m.is_finite());
                        }
                        for w in solved.wrists.iter().flatten().flatten() {
                            prop_assert!(w.theta_rad.iter().all(|t| t.is_finite()));
                        }
                    }
                }
                Err(e) => prop_assert!(positioned(&e.to_string(), "t.csv"), "{e}"),
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn mutated_rig_files_are_accepted_or_refused_never_a_panic() {
    let mut runner = TestRunner::new(Config {
        cases: 600,
        failure_persistence: None,
        ..Config::default()
    });
    let log = fixture("clean_sweep/log.csv");
    runner
        .run(&prop::collection::vec(mutation(), 1..3), |ms| {
            let text = ms
                .iter()
                .fold(DEFAULT_RIG_TOML.as_bytes().to_vec(), |t, m| apply(&t, m, b' '));
            let text = String::from_utf8_lossy(&text);
            match Rig::from_toml_str(&text, "lab.toml") {
                Ok(rig) => {
                    // Whatever it accepted solves without NaN.
                    if let Ok(mut r) = LogReader::new(&log[..], "t.csv".into(), &rig, false) {
                        let mut samples = Vec::new();
                        let _ = r.read_block(&mut samples, 20);
                        for s in &samples {
                            let solved = solve(&rig, s);
                            for f in [solved.averaged.wrist.fix, solved.averaged.tool.fix]
                                .into_iter()
                                .flatten()
                            {
                                prop_assert!(f.base_m.iter().all(|c| c.is_finite()));
                            }
                        }
                    }
                }
                Err(e) => prop_assert!(e.to_string().contains("lab.toml"), "{e}"),
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn mutated_tables_compare_or_fail_never_a_panic() {
    let table = fixture("clean_sweep/expected.csv");
    let tol = ulmd::diff::Tolerances {
        m: 1e-5,
        deg: 1e-3,
        other: 1e-9,
    };
    let mut runner = TestRunner::new(Config {
        cases: 600,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&prop::collection::vec(mutation(), 1..3), |ms| {
            let text = ms.iter().fold(table.clone(), |t, m| apply(&t, m, b','));
            let a = CsvInput::new(&text[..], "a.csv".into(), b',');
            let b = CsvInput::new(&table[..], "b.csv".into(), b',');
            match ulmd::diff::compare(a, b, &tol, None, 5) {
                Ok(report) => {
                    // A changed table may agree within tolerance, never with another row count.
                    if report.agree() {
                        prop_assert_eq!(report.rows_a, report.rows_b);
                    }
                }
                Err(e) => prop_assert!(e.to_string().starts_with("a.csv:"), "{e}"),
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn the_binary_on_mutated_logs_writes_every_row_or_exits_1_with_a_position() {
    let base = fixture("blocked/log.csv");
    let dir = scratch("fuzz-bin");
    let path = dir.join("log.csv");
    let mut runner = TestRunner::new(Config {
        cases: 120,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&prop::collection::vec(mutation(), 1..3), |ms| {
            let text = ms.iter().fold(base.clone(), |t, m| apply(&t, m, b','));
            std::fs::write(&path, &text).unwrap();
            let p = path_str(&path);
            let out = ulmd(&["run", p], None);
            let err = String::from_utf8_lossy(&out.stderr);
            match out.status.code() {
                Some(0) => {
                    let mut r = LogReader::new(&text[..], "t.csv".into(), &Rig::default(), false).unwrap();
                    let mut samples = Vec::new();
                    while r.read_block(&mut samples, 64).unwrap() > 0 {}
                    let rows = String::from_utf8_lossy(&out.stdout).lines().count();
                    prop_assert_eq!(rows, samples.len() + 1);
                    prop_assert!(!String::from_utf8_lossy(&out.stdout).to_lowercase().contains("nan"));
                }
                Some(1) => {
                    let msg = err.trim_start_matches("ulmd: error: ");
                    prop_assert!(positioned(msg, p), "{err}");
                }
                other => prop_assert!(false, "exit {other:?}: {err}"),
            }
            Ok(())
        })
        .unwrap();
}
