//! Criterion benches: the five stages on one sample, and whole blocks through the
//! sequential and the parallel path (the ratio is the parallel speed-up on this machine).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use ulmd::pipeline::{Exec, format_rows, process_log, solve_block};
use ulmd::rig::{Rig, Solver};
use ulmd::select::{Start, Tracker, TrackerKind};
use ulmd::simulate::{CountModel, Settings, TruthSample, sweep, times};
use ulmd::stages::{self, Sample, arm, average, measure, rotation, wrist};
use ulmd::table::Format;
use ulmd::trajectory::{Layout, Table, Units};

fn samples(rig: &Rig, n: usize) -> Vec<Sample> {
    let settings = Settings {
        temp_c: 20.0,
        temp_drift_c_per_s: 0.0,
        noise_counts: 1.0,
        blockages: Vec::new(),
        theta6_column: false,
        seed: 1,
        multipath: None,
        log_temp_error_c: 0.0,
    };
    let mut model = CountModel::new(rig, &settings).unwrap();
    let mut text = ulmd::simulate::log_header(&rig.log, false);
    let rate = n as f64 / 10.0;
    for t in times(rate, 10.0) {
        model.line(&mut text, &TruthSample::from_joints(rig, t, sweep(t, 10.0)));
    }
    let mut r = ulmd::log::LogReader::new(text.as_bytes(), "bench".into(), rig, false).unwrap();
    let mut out = Vec::new();
    r.read_block(&mut out, usize::MAX).unwrap();
    out
}

fn stages_bench(c: &mut Criterion) {
    let rig = Rig::default();
    let s = samples(&rig, 100)[10];
    let wr = ulmd::sensor::ranges(&rig.sensor, s.temp_c, &s.wrist);
    let tr = ulmd::sensor::ranges(&rig.sensor, s.temp_c, &s.tool);
    let corners = measure::measure(&rig.geometry, &wr, &tr, 0.005);
    let av = average::average(&rig.geometry, &rig.base_origin_m, &corners);
    let q = av.wrist.fix.unwrap().base_m;
    let p1 = av.tool.fix.unwrap().base_m;
    let arms = arm::solve_arm(&rig.robot, &rig.thresholds, &q).unwrap();
    let o = rotation::orient(&arms.candidates[0], rig.tool_length_m, &q, &p1).unwrap();
    let mut g = c.benchmark_group("stages");
    g.bench_function("MU x8", |b| {
        b.iter(|| measure::measure(&rig.geometry, black_box(&wr), black_box(&tr), 0.005))
    });
    g.bench_function("AU", |b| {
        b.iter(|| average::average(&rig.geometry, &rig.base_origin_m, black_box(&corners)))
    });
    // Issue 8: the AU's refinement on top of eqn 7, per solver; and with an echo planted
    // (receiver 3 +3%), where the robust AU rejects and fits again.
    let eqn7 = average::average(&rig.geometry, &rig.base_origin_m, &corners);
    let c = rig.sensor.speed_mps(s.temp_c, None);
    let mut echo = wr;
    echo.0[2] = echo.0[2].map(|r| r * 1.03);
    let echo_corners = measure::measure(&rig.geometry, &echo, &tr, 0.005);
    let echo_eqn7 = average::average(&rig.geometry, &rig.base_origin_m, &echo_corners);
    for (name, solver, fit_speed, w, start) in [
        ("AU refine: paper (residual only)", Solver::Paper, false, &wr, &eqn7),
        ("AU refine: lsq", Solver::Lsq, false, &wr, &eqn7),
        ("AU refine: robust", Solver::Robust, false, &wr, &eqn7),
        ("AU refine: robust + fitted speed", Solver::Robust, true, &wr, &eqn7),
        ("AU refine: robust, one echo", Solver::Robust, false, &echo, &echo_eqn7),
    ] {
        let settings = average::Refinement {
            solver,
            range_sigma_m: rig.sensor.range_sigma_m(c),
            fit_speed,
            speed_mps: c,
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut out = black_box(*start);
                average::refine(
                    &rig.geometry,
                    &rig.base_origin_m,
                    &mut out,
                    black_box(w),
                    &tr,
                    &settings,
                );
                out
            })
        });
    }
    g.bench_function("IJU", |b| {
        b.iter(|| arm::solve_arm(&rig.robot, &rig.thresholds, black_box(&q)))
    });
    g.bench_function("RU", |b| {
        b.iter(|| rotation::orient(black_box(&arms.candidates[0]), 0.1, &q, &p1))
    });
    g.bench_function("FJU", |b| {
        b.iter(|| wrist::solve_wrist(black_box(&arms.candidates[0]), &o.rotation))
    });
    for solver in [Solver::Paper, Solver::Robust] {
        let mut r = rig.clone();
        r.sensor.solver = solver;
        g.bench_function(
            format!("solve (all five, both arrays, 4 arm x 2 wrist), {}", solver.as_str()),
            |b| b.iter(|| stages::solve(&r, black_box(&s))),
        );
    }
    g.finish();
}

fn block_bench(c: &mut Criterion) {
    let rig = Rig::default();
    let block = samples(&rig, 8192);
    let mut g = c.benchmark_group("block of 8192 samples");
    g.throughput(Throughput::Elements(block.len() as u64));
    g.sample_size(20);
    for (name, exec) in [("sequential", Exec::Sequential), ("parallel", Exec::Parallel)] {
        g.bench_function(format!("solve + select, {name}"), |b| {
            b.iter(|| {
                let t = Tracker::new(&rig, Start::default());
                process_log(&rig, black_box(&block), t, exec)
            })
        });
    }
    let rows = process_log(&rig, &block, Tracker::new(&rig, Start::default()), Exec::Sequential);
    for (name, exec) in [("sequential", Exec::Sequential), ("parallel", Exec::Parallel)] {
        g.bench_function(format!("format, {name}"), |b| {
            b.iter(|| {
                format_rows(
                    black_box(&rows),
                    &Layout::new(Table::Combined, Units::default(), Format::Csv),
                    exec,
                )
            })
        });
    }
    g.finish();
}

/// The one sequential step alone: the observations of a block (stages and candidates
/// already computed) through each tracker. The smoother's budget is 300 ns a sample.
fn tracker_bench(c: &mut Criterion) {
    let rig = Rig::default();
    let block = samples(&rig, 8192);
    let observations = solve_block(&rig, &block, Exec::Parallel).observations;
    let mut g = c.benchmark_group("tracker over 8192 observations");
    g.throughput(Throughput::Elements(observations.len() as u64));
    g.sample_size(20);
    for (name, kind) in [("smooth", TrackerKind::Smooth), ("nearest", TrackerKind::Nearest)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut t = Tracker::with(&rig, Start::default(), kind, ulmd::select::smooth::DEFAULT_LAG_S);
                let mut out = Vec::with_capacity(observations.len());
                for o in &observations {
                    t.push(o, &mut out);
                }
                t.finish(&mut out);
                out
            })
        });
    }
    g.finish();
}

criterion_group!(benches, stages_bench, block_bench, tracker_bench);
criterion_main!(benches);
