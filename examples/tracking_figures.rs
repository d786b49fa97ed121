//! The figures of issue 7, for `--tracker nearest` and the smoother side by side: random
//! smooth joint trajectories (sinusoids per joint crossing the singularities freely, 20 s
//! each), the library's count model with noise σ, trackers started from the true first
//! joints; wrong-branch rows among the unflagged (status ok) and logs stuck on a wrong
//! branch for 25 rows or more with status ok.
//!
//! ```text
//! cargo run --release --example tracking_figures -- [LOGS_PER_CELL] [DURATION_S]
//! ```
//!
//! `TRACKING_SOLVER=paper|lsq|robust` picks the AU (default the rig's, robust);
//! `TRACKING_LAG` the smoother's lag, seconds; `TRACKING_SEEDS_FROM` the first seed (0),
//! so that other logs than the tests' can be looked at; `TRACKING_TRAJ_BASE` the
//! trajectories' first seed (1000; the random-trajectory test's logs start at 5000); `TRACKING_DETAIL=rate,σ,seed`
//! prints the smoother's rows of one log beside the truth. `TRACKING_SCENARIOS=1`: the
//! scenario tests' passes instead (stretched elbow, shoulder axis, wrist crossing, 3 s each,
//! at 20, 50 and 200 Hz, σ = 0, 1 and 2): logs that end on a wrong branch, per tracker;
//! with `TRACKING_DETAIL=name,rate,σ,seed` the rows of one.

#[path = "../tests/integration/tracking_eval.rs"]
mod tracking_eval;

use tracking_eval::{Figures, figures, random_trajectory, sampled, samples, track_lag};
use ulmd::rig::Rig;
use ulmd::select::TrackerKind;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let logs: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let duration_s: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let mut rig = Rig::default();
    if let Ok(s) = std::env::var("TRACKING_SOLVER") {
        rig.sensor.solver = s.parse().expect("TRACKING_SOLVER: robust, lsq or paper");
    }
    // The trajectories' seeds start here (the random-trajectory test's start at 5000).
    let traj_base: u64 = std::env::var("TRACKING_TRAJ_BASE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let seeds_from: u64 = std::env::var("TRACKING_SEEDS_FROM")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    // The smoother's lag, seconds (TRACKING_LAG; default the tool's).
    let lag_s: f64 = std::env::var("TRACKING_LAG")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(ulmd::select::smooth::DEFAULT_LAG_S);
    if std::env::var_os("TRACKING_SCENARIOS").is_some() {
        scenarios(&rig, logs, seeds_from, lag_s);
        return;
    }
    if let Ok(d) = std::env::var("TRACKING_DETAIL") {
        let v: Vec<f64> = d.split(',').map(|x| x.parse().unwrap()).collect();
        let f = random_trajectory(&rig, traj_base + v[2] as u64);
        let traj = sampled(&f, v[0], duration_s);
        let s = samples(&rig, &traj, v[1], v[2] as u64, &|_, _| {});
        let rows = track_lag(&rig, &traj, &s, TrackerKind::Smooth, lag_s);
        print_rows(&rig, &rows, &traj);
        return;
    }
    println!(
        "solver {:?}; seeds {seeds_from}..{}",
        rig.sensor.solver,
        seeds_from + logs
    );
    println!(
        "lag {lag_s} s; {logs} logs of {duration_s} s per cell; wrong % of unflagged rows / logs stuck (>= 25 wrong ok rows)"
    );
    println!("| rate | σ | nearest | smooth |");
    println!("|---|---|---|---|");
    let mut totals = [Figures::default(), Figures::default()];
    for rate_hz in [20.0, 50.0, 200.0] {
        for sigma in [0.0, 1.0, 2.0] {
            let mut cell = [Figures::default(), Figures::default()];
            for seed in seeds_from..seeds_from + logs {
                let f = random_trajectory(&rig, traj_base + seed);
                let traj = sampled(&f, rate_hz, duration_s);
                let s = samples(&rig, &traj, sigma, seed, &|_, _| {});
                for (k, kind) in [TrackerKind::Nearest, TrackerKind::Smooth].into_iter().enumerate() {
                    let rows = track_lag(&rig, &traj, &s, kind, lag_s);
                    let f = figures(&rig, &rows, &traj);
                    if k == 1 && (f.stuck_logs > 0 || f.wrong_unflagged > 0) {
                        // Which logs to look at (TRACKING_DETAIL=rate,σ,seed).
                        eprintln!(
                            "smooth {rate_hz},{sigma},{seed}: {} wrong of {} unflagged{}",
                            f.wrong_unflagged,
                            f.unflagged,
                            if f.stuck_logs > 0 { ", stuck" } else { "" }
                        );
                    }
                    cell[k].add(&f);
                }
            }
            println!(
                "| {rate_hz} Hz | {sigma} | {:.2}% / {} of {} | {:.2}% / {} of {} |",
                cell[0].wrong_pct(),
                cell[0].stuck_logs,
                cell[0].logs,
                cell[1].wrong_pct(),
                cell[1].stuck_logs,
                cell[1].logs
            );
            for k in 0..2 {
                totals[k].add(&cell[k]);
            }
        }
    }
    println!(
        "| all | all | {:.2}% / {} of {} ({} unflagged rows) | {:.2}% / {} of {} ({} unflagged rows) |",
        totals[0].wrong_pct(),
        totals[0].stuck_logs,
        totals[0].logs,
        totals[0].unflagged,
        totals[1].wrong_pct(),
        totals[1].stuck_logs,
        totals[1].logs,
        totals[1].unflagged
    );
}

/// One line per row: the verdict, the labels against the truth's, how near the truth is to
/// each singularity, the flags.
fn print_rows(rig: &Rig, rows: &[ulmd::trajectory::Row], traj: &[(f64, ulmd::kinematics::Joints)]) {
    for (k, (row, (t, j))) in rows.iter().zip(traj).enumerate() {
        let verdict = tracking_eval::verdict(rig, row, j);
        let c = ulmd::kinematics::configuration_of(&rig.robot, j);
        println!(
            "{k} {t:.3} {:?} {} {:?} {:?} {:?} | {} | k2 {:.3} k6 {:.3} th5 {:.1} | {:?}",
            verdict,
            row.status.as_str(),
            row.shoulder,
            row.elbow,
            row.wrist,
            c,
            ulmd::kinematics::k2_of(&rig.robot, j),
            ulmd::kinematics::k6_of(&rig.robot, j),
            j[4].to_degrees(),
            row.flags.to_string()
        );
    }
}

/// The scenario tests' passes, `logs` seeds each: which end on a wrong branch.
fn scenarios(rig: &Rig, logs: u64, seeds_from: u64, lag_s: f64) {
    let detail = std::env::var("TRACKING_DETAIL").ok();
    println!("| pass | rate | σ | nearest wrong at the end | smooth wrong at the end |");
    println!("|---|---|---|---|---|");
    let mut totals = [0usize; 2];
    let mut n = 0;
    for (name, f) in tracking_eval::SCENARIOS {
        for rate_hz in [20.0, 50.0, 200.0] {
            let traj = sampled(&f, rate_hz, 3.0);
            for sigma in [0.0, 1.0, 2.0] {
                let mut wrong = [0usize; 2];
                for seed in seeds_from..seeds_from + logs {
                    let this = format!("{name},{rate_hz},{sigma},{seed}");
                    if detail.as_ref().is_some_and(|d| *d != this) {
                        continue;
                    }
                    let s = samples(rig, &traj, sigma, seed, &|_, _| {});
                    for (k, kind) in [TrackerKind::Nearest, TrackerKind::Smooth].into_iter().enumerate() {
                        let rows = track_lag(rig, &traj, &s, kind, lag_s);
                        let ok = tracking_eval::ends_right(rig, &rows, &traj);
                        wrong[k] += usize::from(!ok);
                        if k == 1 && !ok {
                            eprintln!("smooth {name},{rate_hz},{sigma},{seed}: ends on a wrong branch");
                        }
                        if k == 1 && detail.is_some() {
                            print_rows(rig, &rows, &traj);
                        }
                    }
                }
                n += logs as usize;
                println!(
                    "| {name} | {rate_hz} Hz | {sigma} | {} of {logs} | {} of {logs} |",
                    wrong[0], wrong[1]
                );
                totals[0] += wrong[0];
                totals[1] += wrong[1];
            }
        }
    }
    println!("| all | all | all | {} of {n} | {} of {n} |", totals[0], totals[1]);
}
