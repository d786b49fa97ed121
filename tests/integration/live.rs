//! Live pipes: `logger | ulmd run | controller`. A row leaves as soon as it is decided,
//! not when a block fills; a slowly fed run writes the same bytes as the log from a file.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::common::{bin, ok};

/// Decide each sample from the samples up to it: the greedy rule has no lag (the smoother
/// waits for `--lag` seconds and the few rows its zone test looks at).
const LAG_0: &[&str] = &["--tracker", "nearest"];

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

#[test]
fn the_smoother_writes_each_row_once_its_lag_has_passed() {
    // 20 Hz, --lag 0.25 s: row i is decided once 5 rows after it are in, and the rows its
    // zone test looks at (widening, and a clean run long enough to be a segment: 0.2 s).
    let log = ok(&["simulate", "--duration-s", "2", "--noise-counts", "0.5"], None);
    let behind = 5 + 5 + 4;
    let args = ["--lag", "0.25", "--threads", "1"];
    let out = feed(&args, &log, |i, rx, got| {
        if i >= behind {
            // The header and rows 0 ..= i − behind.
            assert!(
                wait_for(rx, got, i - behind + 2),
                "row {} not out after row {i}",
                i - behind
            );
        }
        got.extend(rx.try_iter());
        assert!(got.len() <= i + 2, "ahead of the input");
    });
    assert_eq!(out, ok(&["run", "--lag", "0.25"], Some(log.as_bytes())));
}
