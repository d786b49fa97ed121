//! Live pipes: `logger | ulmd run | controller`. A row leaves as soon as it is decided,
//! not when a block fills; a slowly fed run writes the same bytes as the log from a file.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::common::{bin, ok};

/// Decide each sample from the samples up to it: the default tracker (the smoother) with
/// no lag.
const LAG_0: &[&str] = &["--lag", "0"];

/// How long a row may take to come out before the test calls it stuck.
const PATIENCE: Duration = Duration::from_secs(10);

/// Feeds `log` into `ulmd run args…` a row at a time; after each row, `check(i, rx)`
/// sees the output lines arrived so far. Returns all output.
fn feed(
    args: &[&str],
    log: &str,
    mut after_row: impl FnMut(usize, &mpsc::Receiver<String>, &mut Vec<String>),
) -> String {
    let mut child = Command::new(bin())
        .arg("run")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if tx.send(line.unwrap()).is_err() {
                break;
            }
        }
    });
    let mut stdin = child.stdin.take().unwrap();
    let mut lines = log.lines();
    writeln!(stdin, "{}", lines.next().unwrap()).unwrap();
    stdin.flush().unwrap();
    let mut got = Vec::new();
    for (i, l) in lines.enumerate() {
        writeln!(stdin, "{l}").unwrap();
        stdin.flush().unwrap();
        after_row(i, &rx, &mut got);
    }
    drop(stdin);
    assert!(child.wait().unwrap().success());
    reader.join().unwrap();
    got.extend(rx.try_iter());
    got.iter().map(|l| format!("{l}\n")).collect()
}

/// Waits until `got` holds `n` lines (the header and n − 1 rows).
fn wait_for(rx: &mpsc::Receiver<String>, got: &mut Vec<String>, n: usize) -> bool {
    while got.len() < n {
        match rx.recv_timeout(PATIENCE) {
            Ok(l) => got.push(l),
            Err(_) => return false,
        }
    }
    true
}

#[test]
fn each_row_comes_out_before_the_next_goes_in() {
    let log = ok(&["simulate", "--duration-s", "1", "--noise-counts", "0.5"], None);
    for args in [&["--threads", "1"][..], &[][..]] {
        let mut all = args.to_vec();
        all.extend(LAG_0);
        let out = feed(&all, &log, |i, rx, got| {
            // Row i (and the header) before row i + 1 is written.
            assert!(wait_for(rx, got, i + 2), "{args:?}: row {i} did not come out");
            // Nothing ahead of the input.
            std::thread::sleep(Duration::from_millis(5));
            got.extend(rx.try_iter());
            assert_eq!(got.len(), i + 2, "{args:?}");
        });
        let mut file_args = vec!["run"];
        file_args.extend(LAG_0);
        assert_eq!(out, ok(&file_args, Some(log.as_bytes())), "{args:?}");
    }
}

#[test]
fn a_slowly_fed_run_writes_the_same_bytes_as_a_file() {
    let log = ok(
        &[
            "simulate",
            "--duration-s",
            "2",
            "--noise-counts",
            "1",
            "--demo",
            "reach",
        ],
        None,
    );
    let mut n = 0;
    let out = feed(&[], &log, |_, _, _| {
        n += 1;
        // Pauses now and then, so that blocks are cut at different places.
        if n % 7 == 0 {
            std::thread::sleep(Duration::from_millis(3));
        }
    });
    assert_eq!(out, ok(&["run"], Some(log.as_bytes())));
}

/// The lagged test's rate, Hz, and lag in samples: `--lag` = LAG_ROWS / RATE_HZ seconds.
const RATE_HZ: f64 = 50.0;
const LAG_ROWS: usize = 5;

/// How long the test waits for a row that must not come out yet.
const SETTLE: Duration = Duration::from_millis(5);

#[test]
fn with_a_lag_of_k_samples_row_i_leaves_between_rows_i_k_and_i_k_2() {
    // 50 Hz, --lag 0.1 s = 5 samples: row i is written after row i + 5 goes in and
    // before row i + 7 does (exactly the lag: the zone test waits for nothing more).
    let rate = RATE_HZ.to_string();
    let log = ok(
        &[
            "simulate",
            "--duration-s",
            "2",
            "--rate-hz",
            &rate,
            "--noise-counts",
            "0.5",
            "--demo",
            "reach",
        ],
        None,
    );
    let lag = (LAG_ROWS as f64 / RATE_HZ).to_string();
    let k = LAG_ROWS;
    let args = ["--lag", lag.as_str(), "--threads", "1"];
    let out = feed(&args, &log, |j, rx, got| {
        // Row j is in: rows 0 ..= j − k − 1 must be out (row i leaves before row
        // i + k + 2 goes in); row j − k may be; row j − k + 1 must not be (row i leaves
        // after row i + k goes in).
        let must = j.saturating_sub(k);
        if must > 0 {
            assert!(
                wait_for(rx, got, must + 1),
                "row {} not out after row {j} went in",
                must - 1
            );
        }
        std::thread::sleep(SETTLE);
        got.extend(rx.try_iter());
        let rows_out = got.len().saturating_sub(1);
        assert!(
            rows_out <= (j + 1).saturating_sub(k),
            "after row {j} went in, {rows_out} rows are out: row {} left before row {} went in",
            rows_out.saturating_sub(1),
            rows_out.saturating_sub(1) + k
        );
    });
    assert_eq!(out, ok(&["run", "--lag", &lag], Some(log.as_bytes())));
}
