//! The sequential path is the reference: the parallel one gives the same bytes for any
//! thread count and block size.

use super::common::{ok, path_str, scratch};

#[test]
fn output_is_byte_identical_for_any_threads_and_block_size() {
    let dir = scratch("determinism");
    let log = dir.join("log.csv");
    ok(
        &[
            "simulate",
            "--demo",
            "wrist-crossing",
            "--rate-hz",
            "400",
            "--noise-counts",
            "2",
            "--block",
            "2,5@1-2",
            "-o",
            path_str(&log),
        ],
        None,
    );
    let reference = ok(&["run", "--threads", "1", path_str(&log)], None);
    assert_eq!(reference.lines().count(), 2001);
    for args in [
        vec!["--threads", "2"],
        vec!["--threads", "2", "--block-size", "1"],
        vec!["--threads", "3", "--block-size", "7"],
        vec!["--block-size", "1000"],
        vec![],
    ] {
        let mut a = vec!["run", path_str(&log)];
        a.extend_from_slice(&args);
        assert!(ok(&a, None) == reference, "{args:?} differs from the sequential run");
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
