//! Issue 8: the AU beyond the paper — the robust and least-squares solvers, the speed of
//! sound fitted, Cramer's speed of sound, `ulmd accuracy` — each against the simulator's
//! truth, and `--solver paper` against the outputs frozen before issue 8.

use std::path::{Path, PathBuf};

use super::common::{Table, agree, bounds, ok, path_str, scratch, ulmd};

/// The paper's table has 25 columns; issue 8's follow them.
const PAPER_COLUMNS: usize = 25;

/// Wrist-point accuracy the robust AU must keep with one echo planted, σ = 1 count (the
/// issue's 0.5 mm; the clean-data error is about 0.4 mm rms).
const ROBUST_RMS_M: f64 = 0.5e-3;
/// Share of rows in which the planted receiver must be named.
const NAMED_SHARE: f64 = 0.95;
/// How well the fitted speed must give the air temperature, °C.
const TEMPERATURE_TOLERANCE_C: f64 = 0.5;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn first_columns(text: &str, n: usize) -> String {
    text.lines()
        .map(|l| l.split(',').take(n).collect::<Vec<_>>().join(",") + "\n")
        .collect()
}

#[test]
fn solver_paper_reproduces_the_fixtures_of_the_papers_method_byte_for_byte() {
    let mut n = 0;
    for e in std::fs::read_dir(fixtures()).unwrap() {
        let dir = e.unwrap().path();
        let frozen = dir.join("expected_paper.csv");
        if !frozen.exists() {
            continue;
        }
        n += 1;
        let out = ok(&["run", path_str(&dir.join("log.csv")), "--solver", "paper"], None);
        let want = std::fs::read_to_string(&frozen).unwrap();
        assert_eq!(
            want.lines().next().unwrap().split(',').count(),
            PAPER_COLUMNS,
            "{}",
            frozen.display()
        );
        assert!(first_columns(&out, PAPER_COLUMNS) == want, "{}", dir.display());
        // The paper's columns come first in the default output too.
        let robust = ok(&["run", path_str(&dir.join("log.csv"))], None);
        assert_eq!(
            first_columns(robust.lines().next().unwrap(), PAPER_COLUMNS),
            first_columns(want.lines().next().unwrap(), PAPER_COLUMNS)
        );
    }
    assert!(n >= 6);
}

/// Simulates a sweep with `extra` simulate arguments; runs it with `run_args`. Returns
/// (output, truth).
fn sweep(name: &str, extra: &[&str], run_args: &[&str]) -> (Table, Table) {
    let dir = scratch(name);
    let truth = dir.join("truth.csv");
    let mut args = vec![
        "simulate",
        "--duration-s",
        "20",
        "--noise-counts",
        "1",
        "--truth",
        path_str(&truth),
    ];
    args.extend_from_slice(extra);
    let log = ok(&args, None);
    let mut run = vec!["run"];
    run.extend_from_slice(run_args);
    let out = Table::parse(&ok(&run, Some(log.as_bytes())));
    (out, Table::parse(&std::fs::read_to_string(&truth).unwrap()))
}

/// RMS distance of the output's wrist point from the truth over the rows with a fix.
fn wrist_rms_m(out: &Table, truth: &Table) -> f64 {
    let (mut ss, mut n) = (0.0, 0);
    for i in 0..out.rows.len() {
        let Some(x) = out.num(i, "wrist_x_m") else { continue };
        let d = [
            x - truth.num(i, "wrist_x_m").unwrap(),
            out.num(i, "wrist_y_m").unwrap() - truth.num(i, "wrist_y_m").unwrap(),
            out.num(i, "wrist_z_m").unwrap() - truth.num(i, "wrist_z_m").unwrap(),
        ];
        ss += d.iter().map(|v| v * v).sum::<f64>();
        n += 1;
    }
    assert!(n * 10 >= out.rows.len() * 9, "only {n} rows with a fix");
    (ss / n as f64).sqrt()
}

fn share(out: &Table, pred: impl Fn(usize) -> bool) -> f64 {
    (0..out.rows.len()).filter(|&i| pred(i)).count() as f64 / out.rows.len() as f64
}

#[test]
fn the_robust_au_names_a_planted_echo_and_keeps_its_accuracy() {
    for (receiver, pct) in [("2", "3"), ("5", "3"), ("7", "10")] {
        let echo = format!("{receiver}:{pct}");
        let name = format!("echo-{receiver}-{pct}");
        let (out, truth) = sweep(&name, &["--multipath", &echo], &[]);
        let named = share(&out, |i| out.text(i, "wrist_rejected") == receiver);
        assert!(named >= NAMED_SHARE, "receiver {receiver} +{pct}%: named in {named}");
        assert!(share(&out, |i| out.text(i, "flags").contains("receiver_rejected")) >= NAMED_SHARE);
        let rms = wrist_rms_m(&out, &truth);
        assert!(rms <= ROBUST_RMS_M, "receiver {receiver} +{pct}%: {rms} m rms");
        // The echo is real: the paper's method is centimetres off on the same log.
        let (paper, _) = sweep(&name, &["--multipath", &echo], &["--solver", "paper"]);
        assert!(wrist_rms_m(&paper, &truth) > 10e-3);
        // Least squares without rejection says the ranges are inconsistent, from the
        // residual, in (nearly) every row.
        let (lsq, _) = sweep(&name, &["--multipath", &echo], &["--solver", "lsq"]);
        let flagged = share(&lsq, |i| lsq.text(i, "flags").contains("inconsistent_ranges"));
        assert!(flagged >= NAMED_SHARE, "lsq flags {flagged}");
        assert!(share(&lsq, |i| !lsq.text(i, "wrist_rejected").is_empty()) == 0.0);
    }
}

#[test]
fn least_squares_and_robust_equal_the_paper_within_noise_on_clean_data() {
    let (paper, truth) = sweep("clean-paper", &[], &["--solver", "paper"]);
    let (lsq, _) = sweep("clean-lsq", &[], &["--solver", "lsq"]);
    let (robust, _) = sweep("clean-robust", &[], &[]);
    let paper_rms = wrist_rms_m(&paper, &truth);
    // σ = 1 count is about 0.35 mm of range: all three are within a millimetre of the truth.
    assert!(paper_rms < 1e-3, "{paper_rms}");
    for (name, t) in [("lsq", &lsq), ("robust", &robust)] {
        let rms = wrist_rms_m(t, &truth);
        // Least squares over all ranges is no worse than the average of triples.
        assert!(rms <= paper_rms * 1.05, "{name}: {rms} vs paper {paper_rms}");
        let mut ss = 0.0;
        for i in 0..t.rows.len() {
            for c in ["wrist_x_m", "wrist_y_m", "wrist_z_m"] {
                ss += (t.num(i, c).unwrap() - paper.num(i, c).unwrap()).powi(2);
            }
            assert_eq!(t.text(i, "shoulder"), paper.text(i, "shoulder"));
            assert_eq!(t.text(i, "elbow"), paper.text(i, "elbow"));
        }
        let diff_rms = (ss / t.rows.len() as f64).sqrt();
        assert!(
            diff_rms < paper_rms,
            "{name} differs from the paper by {diff_rms} m rms"
        );
        assert!(agree(t, &truth, &bounds(1.0)) >= 390);
    }
    // On clean data the robust AU rejects nothing, so it is least squares.
    assert_eq!(
        share(&robust, |i| robust.text(i, "flags").contains("receiver_rejected")),
        0.0
    );
    for i in 0..robust.rows.len() {
        assert_eq!(robust.rows[i], lsq.rows[i], "row {i}");
    }
}

#[test]
fn fit_sound_speed_recovers_a_planted_temperature_error() {
    // The air is 25 °C; the log says 20 °C.
    let planted = ["--temp-c", "25", "--log-temp-error-c", "-5"];
    let (fitted, truth) = sweep("speed-fit", &planted, &["--fit-sound-speed"]);
    for i in 0..fitted.rows.len() {
        let t = fitted.num(i, "temp_est_c").unwrap();
        assert!((t - 25.0).abs() < TEMPERATURE_TOLERANCE_C, "row {i}: {t} °C");
        assert!(fitted.text(i, "flags").contains("temperature_mismatch"), "row {i}");
        // Eqn 2 at 25 °C: 331.4 · √(298.15 / 273) = 346.33 m/s.
        let c = fitted.num(i, "sound_speed_mps").unwrap();
        assert!((c - 346.33).abs() < 0.3, "row {i}: {c}");
    }
    let rms = wrist_rms_m(&fitted, &truth);
    assert!(rms <= ROBUST_RMS_M, "{rms}");
    // Without the fit the wrong temperature costs millimetres.
    let (plain, _) = sweep("speed-fixed", &planted, &[]);
    assert!(wrist_rms_m(&plain, &truth) > 3e-3);
    assert!(plain.text(0, "temp_est_c").is_empty());
    // A right temperature is not flagged.
    let (right, _) = sweep("speed-right", &[], &["--fit-sound-speed"]);
    assert_eq!(
        share(&right, |i| right.text(i, "flags").contains("temperature_mismatch")),
        0.0
    );
}

const CRAMER_RIG: &str = "[sensor]\nsound_speed = \"cramer\"\nrh_pct = 80\npressure_kpa = 95\n";

#[test]
fn cramer_speed_of_sound_end_to_end() {
    let dir = scratch("cramer");
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, CRAMER_RIG).unwrap();
    let truth = dir.join("truth.csv");
    let log = ok(
        &["simulate", "--rig", path_str(&rig), "--truth", path_str(&truth)],
        None,
    );
    let truth = Table::parse(&std::fs::read_to_string(&truth).unwrap());
    let out = Table::parse(&ok(&["run", "--rig", path_str(&rig)], Some(log.as_bytes())));
    assert_eq!(agree(&out, &truth, &bounds(0.0)), 100);
    // The same counts read with eqn 2 are some 2 mm per metre short.
    let plain = Table::parse(&ok(&["run"], Some(log.as_bytes())));
    assert!(wrist_rms_m(&plain, &truth) > 1e-3);
    let c = out.num(0, "sound_speed_mps").unwrap();
    assert!(c > 344.0 && c < 344.5, "{c}");

    // An rh_pct column overrides the rig's humidity; outside 0–100 it is an error.
    let with_rh = |rh: &str| -> String {
        let mut lines = log.lines();
        let mut s = format!("{},rh_pct\n", lines.next().unwrap());
        for l in lines {
            s += &format!("{l},{rh}\n");
        }
        s
    };
    let same = ok(&["run", "--rig", path_str(&rig)], Some(with_rh("80").as_bytes()));
    assert_eq!(
        Table::parse(&same).num(0, "sound_speed_mps"),
        Some(c),
        "80% in the column is the rig's 80%"
    );
    let dry = Table::parse(&ok(&["run", "--rig", path_str(&rig)], Some(with_rh("0").as_bytes())));
    assert!(dry.num(0, "sound_speed_mps").unwrap() < c - 0.5);
    let bad = ulmd(&["run", "--rig", path_str(&rig)], Some(with_rh("150").as_bytes()));
    assert_eq!(bad.status.code(), Some(1));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("<stdin>:2:19: column \"rh_pct\": expected a relative humidity"),
        "{err}"
    );

    // Outside Cramer's 0–30 °C the rows say so.
    let hot = ok(
        &[
            "simulate",
            "--rig",
            path_str(&rig),
            "--temp-c",
            "35",
            "--duration-s",
            "1",
        ],
        None,
    );
    let hot = Table::parse(&ok(&["run", "--rig", path_str(&rig)], Some(hot.as_bytes())));
    assert!((0..hot.rows.len()).all(|i| hot.text(i, "flags").contains("sound_speed_extrapolated")));
    assert!(!out.text(0, "flags").contains("sound_speed_extrapolated"));

    // A pressure outside the equation's range is refused.
    std::fs::write(&rig, "[sensor]\nsound_speed = \"cramer\"\npressure_kpa = 50\n").unwrap();
    let refused = ulmd(&["run", "--rig", path_str(&rig)], Some(b""));
    assert_eq!(refused.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&refused.stderr).contains(":3:16: sensor.pressure_kpa: must be from"));
}

#[test]
fn accuracy_is_seeded_and_shows_the_robust_au_against_an_echo() {
    let args = ["accuracy", "--points", "300", "--seed", "4"];
    let a = ok(&args, None);
    assert_eq!(a, ok(&args, None), "the same seed gives the same table");
    let cells = |label: &str| -> Vec<f64> {
        let line = a.lines().find(|l| l.starts_with(&format!("| {label}"))).unwrap();
        line.split('|')
            .skip(2)
            .filter(|c| !c.trim().is_empty())
            .map(|c| c.split('/').next().unwrap().trim().parse().unwrap())
            .collect()
    };
    // paper, lsq, robust, robust + fitted speed: rms in mm.
    let echo = cells("one receiver 3% long");
    assert!(
        echo[0] > 10.0 && echo[1] > 10.0 && echo[2] < 1.0 && echo[3] < 1.0,
        "{echo:?}"
    );
    let warm = cells("air +5 °C");
    assert!(warm[0] > 2.0 && warm[3] < 1.0, "{warm:?}");
    let clean = cells("Gaussian");
    assert!(clean.iter().all(|&c| c < 1.0), "{clean:?}");
    assert!(a.contains("300 points a cell"));
}
