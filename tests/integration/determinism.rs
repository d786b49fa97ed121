//! The sequential path is the reference: the parallel one gives the same bytes for any
//! thread count and block size.

use super::common::{ok, path_str, scratch};

#[test]
fn output_is_byte_identical_for_any_threads_and_block_size() {
    let dir = scratch("determinism");
    // The wrist crossing with blocked receivers, and the reach demo (zones, a blackout
    // out of reach, re-acquisition): the smoother's decisions must not depend on where
    // the blocks are cut, for any lag, nor the greedy rule's.
    let logs = [
        (
            "crossing.csv",
            vec![
                "--demo",
                "wrist-crossing",
                "--rate-hz",
                "400",
                "--noise-counts",
                "2",
                "--block",
                "2,5@1-2",
            ],
        ),
        (
            "reach.csv",
            vec![
                "--demo",
                "reach",
                "--rate-hz",
                "400",
                "--noise-counts",
                "1.5",
                "--seed",
                "4",
            ],
        ),
    ];
    for (name, sim) in logs {
        let log = dir.join(name);
        let mut a = vec!["simulate"];
        a.extend_from_slice(&sim);
        a.extend(["-o", path_str(&log)]);
        ok(&a, None);
        for tracker in [
            vec![],
            vec!["--lag", "0.3"],
            vec!["--lag", "0"],
            vec!["--tracker", "nearest"],
        ] {
            let mut base = vec!["run", path_str(&log)];
            base.extend_from_slice(&tracker);
            let mut seq = base.clone();
            seq.extend(["--threads", "1"]);
            let reference = ok(&seq, None);
            assert_eq!(reference.lines().count(), 2001, "{name}");
            for args in [
                vec!["--threads", "2"],
                vec!["--threads", "2", "--block-size", "1"],
                vec!["--threads", "3", "--block-size", "7"],
                vec!["--threads", "1", "--block-size", "13"],
                vec!["--block-size", "1000"],
                vec![],
            ] {
                let mut a = base.clone();
                a.extend_from_slice(&args);
                assert!(
                    ok(&a, None) == reference,
                    "{name} {tracker:?} {args:?} differs from the sequential run"
                );
            }
        }
    }
}

#[test]
fn the_lag_changes_decisions_only_through_the_data_it_waits_for() {
    // A longer lag can only add information: on the clean sweep every lag gives the same
    // rows, and an invalid lag is a usage error.
    let dir = scratch("lag");
    let log = dir.join("sweep.csv");
    ok(
        &[
            "simulate",
            "--demo",
            "sweep",
            "--noise-counts",
            "1",
            "-o",
            path_str(&log),
        ],
        None,
    );
    let reference = ok(&["run", path_str(&log)], None);
    for lag in ["0.5", "2", "10"] {
        assert!(
            ok(&["run", path_str(&log), "--lag", lag], None) == reference,
            "lag {lag}"
        );
    }
    for bad in ["-1", "61", "x", "NaN"] {
        let out = super::common::ulmd(&["run", path_str(&log), "--lag", bad], None);
        assert_eq!(out.status.code(), Some(2), "--lag {bad}");
    }
}

#[test]
fn simulate_is_reproducible_from_its_seed() {
    let a = ok(&["simulate", "--noise-counts", "2", "--seed", "42"], None);
    let b = ok(&["simulate", "--noise-counts", "2", "--seed", "42"], None);
    let c = ok(&["simulate", "--noise-counts", "2", "--seed", "43"], None);
    assert_eq!(a, b);
    assert_ne!(a, c);
}
