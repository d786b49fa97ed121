//! Tracking through the singularities (issue 7), against the truth: joint trajectories
//! through the library's forward and count models, the pipeline with the smoother (and,
//! for contrast, the greedy rule it replaced), labels compared with the true
//! configuration row by row (`tracking_eval`).

use super::tracking_eval::{
    SCENARIOS, Verdict, ends_right, figures, random_trajectory, sampled, samples, track, track_lag, verdict,
};
use ulmd::rig::Rig;
use ulmd::select::TrackerKind;
use ulmd::simulate::sweep;

#[test]
fn passes_through_each_singularity_end_on_the_true_branch() {
    // The default AU (what users get) and the paper's.
    for solver in [ulmd::rig::Solver::default(), ulmd::rig::Solver::Paper] {
        let mut rig = Rig::default();
        rig.sensor.solver = solver;
        passes_end_on_the_true_branch(&rig);
    }
}

/// 270 logs: each pass at 20, 50 and 200 Hz, σ = 0, 1 and 2, 10 seeds.
fn passes_end_on_the_true_branch(rig: &Rig) {
    let rig = rig.clone();
    let mut nearest_wrong = 0;
    let mut smooth_wrong = Vec::new();
    for (name, f) in SCENARIOS {
        for rate_hz in [20.0, 50.0, 200.0] {
            let traj = sampled(&f, rate_hz, 3.0);
            for sigma in [0.0, 1.0, 2.0] {
                for seed in 0..10 {
                    let s = samples(&rig, &traj, sigma, seed, &|_, _| {});
                    let rows = track(&rig, &traj, &s, TrackerKind::Smooth);
                    if !ends_right(&rig, &rows, &traj) {
                        smooth_wrong.push(format!("{name} {rate_hz} Hz σ = {sigma} seed {seed}"));
                    }
                    if seed < 2 {
                        let rows = track(&rig, &traj, &s, TrackerKind::Nearest);
                        nearest_wrong += usize::from(!ends_right(&rig, &rows, &traj));
                    }
                }
            }
        }
    }
    // Every one of the 270.
    assert!(smooth_wrong.is_empty(), "{:?}: {smooth_wrong:?}", rig.sensor.solver);
    // The greedy rule cannot tell a pass from a turn-back: the same logs catch it.
    assert!(nearest_wrong > 0, "the greedy rule passed every scenario");
}

#[test]
fn single_row_outliers_never_change_the_branch() {
    // The sweep (right, above, noflip throughout, clear of the singularities), 20 s at
    // 50 Hz, σ = 1 count; one count of one row made 3% or 10% long, every receiver of
    // both arrays, 32 rows spread over the log.
    let rig = Rig::default();
    let traj = sampled(&|t| sweep(t, 20.0), 50.0, 20.0);
    let outlier_rows: Vec<usize> = (0..32).map(|k| 20 + 30 * k).collect();
    let edit = |row: usize, s: &mut ulmd::stages::Sample| {
        if let Some(k) = outlier_rows.iter().position(|&r| r == row) {
            let receiver = k % 16;
            let factor = if k < 16 { 1.03 } else { 1.10 };
            let counts = if receiver < 8 { &mut s.wrist.0 } else { &mut s.tool.0 };
            counts[receiver % 8] = (f64::from(counts[receiver % 8]) * factor).round() as u32;
        }
    };
    for seed in [1, 2, 3] {
        let s = samples(&rig, &traj, 1.0, seed, &edit);
        let rows = track(&rig, &traj, &s, TrackerKind::Smooth);
        for (i, (row, (_, j))) in rows.iter().zip(&traj).enumerate() {
            if outlier_rows.contains(&i) {
                // Its own candidate, flagged.
                assert_ne!(
                    row.status.as_str(),
                    "ok",
                    "seed {seed} row {i}: an outlier row is flagged"
                );
                continue;
            }
            assert_eq!(
                verdict(&rig, row, j),
                Verdict::Right,
                "seed {seed} row {i}: {:?}",
                row.flags.to_string()
            );
        }
    }
}

/// Wrong-branch rows among the unflagged rows of random smooth trajectories through the
/// singularities, percent, that the smoother (default lag) stays under: the 1%.
const RANDOM_WRONG_PCT_MAX: f64 = 1.0;

/// The smoother flags more rows than the greedy rule (ambiguity), but most of those the
/// greedy rule leaves unflagged stay so: at least this fraction of them. (Relative to the
/// greedy rule: at σ = 2, above the rig's stated count noise of 1, the robust AU itself
/// flags most rows `inconsistent_ranges`, whatever the tracker.)
const RANDOM_UNFLAGGED_MIN_FRACTION: f64 = 0.8;

/// At `--lag 0` the smoother decides each row from the rows up to it and still beats the
/// greedy rule: at most this fraction of its wrong-row rate (measured 13.4% against
/// 16.2% on these logs; on the figures' 20-s logs 3.8% against 14.9%).
const LAG_0_VS_NEAREST_MAX: f64 = 0.9;

#[test]
fn random_smooth_trajectories_through_the_singularities() {
    // 54 logs of 10 s at 50 Hz, σ = 0, 1, 2 counts, with the default AU (what users get).
    let rig = Rig::default();
    let mut all = super::tracking_eval::Figures::default();
    let mut nearest = super::tracking_eval::Figures::default();
    let mut lag0 = super::tracking_eval::Figures::default();
    let mut stuck = Vec::new();
    let mut rows_total = 0;
    for sigma in [0.0, 1.0, 2.0] {
        for seed in 0..18 {
            let f = random_trajectory(&rig, 5000 + seed);
            let traj = sampled(&f, 50.0, 10.0);
            let s = samples(&rig, &traj, sigma, seed, &|_, _| {});
            rows_total += traj.len();
            let rows = track(&rig, &traj, &s, TrackerKind::Smooth);
            let fig = figures(&rig, &rows, &traj);
            if fig.stuck_logs > 0 {
                stuck.push(format!("σ = {sigma} seed {seed}"));
            }
            all.add(&fig);
            nearest.add(&figures(&rig, &track(&rig, &traj, &s, TrackerKind::Nearest), &traj));
            lag0.add(&figures(
                &rig,
                &track_lag(&rig, &traj, &s, TrackerKind::Smooth, 0.0),
                &traj,
            ));
        }
    }
    eprintln!(
        "smooth {:.2}% of {} unflagged, {} stuck; lag 0 {:.2}%, {} stuck; nearest {:.2}% of {} unflagged, {} stuck",
        all.wrong_pct(),
        all.unflagged,
        all.stuck_logs,
        lag0.wrong_pct(),
        lag0.stuck_logs,
        nearest.wrong_pct(),
        nearest.unflagged,
        nearest.stuck_logs
    );
    assert_eq!(all.logs, 54);
    // None of the 54 stuck on a wrong branch (the issue).
    assert!(stuck.is_empty(), "stuck on a wrong branch: {stuck:?}");
    assert!(
        all.unflagged as f64 > RANDOM_UNFLAGGED_MIN_FRACTION * nearest.unflagged as f64,
        "most rows unflagged: {} of {rows_total} (the greedy rule {})",
        all.unflagged,
        nearest.unflagged
    );
    assert!(
        all.wrong_pct() < RANDOM_WRONG_PCT_MAX,
        "{:.2}% of {} unflagged rows on a wrong branch",
        all.wrong_pct(),
        all.unflagged
    );
    // The same logs catch the greedy rule, and the causal smoother beats it.
    assert!(nearest.wrong_pct() > 5.0, "nearest: {:.2}%", nearest.wrong_pct());
    assert!(
        lag0.wrong_pct() < LAG_0_VS_NEAREST_MAX * nearest.wrong_pct(),
        "--lag 0: {:.2}% against nearest's {:.2}%",
        lag0.wrong_pct(),
        nearest.wrong_pct()
    );
}

#[test]
fn where_the_smoother_guesses_it_says_so() {
    // Logs of the figures' 900 (`examples/tracking_figures.rs`: trajectory 1000 + seed,
    // 20 s) where the smoother guessed and wrote 25 rows or more on a wrong branch with
    // status ok: re-acquired on the nearest pose after the mirror path ran into θ4's
    // limit (50 Hz σ 0 seed 26); a shoulder and an elbow crossing in one gap too long
    // to bridge (20 Hz σ 0 seed 89); the arm hovering 9–11 mm off the shoulder axis, no
    // segment ever formed (50 Hz σ 0 seed 58); the greedy rule after an elbow zone no
    // bridge had crossed (20 Hz σ 0 seed 62). Those rows are flagged now: most of each
    // log, all but one row of seed 58's, since the data do not tell the branches apart
    // there (that flags do not swallow ordinary logs is the random trajectories' test).
    let rig = Rig::default();
    let mut stuck = Vec::new();
    for (rate_hz, seed) in [(50.0, 26), (20.0, 89), (50.0, 58), (20.0, 62)] {
        let f = random_trajectory(&rig, 1000 + seed);
        let traj = sampled(&f, rate_hz, 20.0);
        let s = samples(&rig, &traj, 0.0, seed, &|_, _| {});
        let fig = figures(&rig, &track(&rig, &traj, &s, TrackerKind::Smooth), &traj);
        if fig.stuck_logs > 0 {
            stuck.push(format!("{rate_hz} Hz seed {seed}: {fig:?}"));
        }
    }
    assert!(stuck.is_empty(), "stuck on a wrong branch with status ok: {stuck:?}");
}
