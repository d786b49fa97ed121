//! Criterion benches: the five stages on one sample, and whole blocks through the
//! sequential and the parallel path (the ratio is the parallel speed-up on this machine).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use ulmd::pipeline::{Exec, format_rows, process_block};
use ulmd::rig::Rig;
use ulmd::select::{Start, Tracker};
use ulmd::simulate::{CountModel, Settings, TruthSample, sweep, times};
use ulmd::stages::{self, Sample, arm, average, measure, rotation, wrist};
use ulmd::trajectory::{Table, Units};

fn samples(rig: &Rig, n: usize) -> Vec<Sample> {
    let settings = Settings {
        temp_c: 20.0,
        temp_drift_c_per_s: 0.0,
        noise_counts: 1.0,
        blockages: Vec::new(),
        theta6_column: false,
        seed: 1,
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
    g.bench_function("IJU", |b| {
        b.iter(|| arm::solve_arm(&rig.robot, &rig.thresholds, black_box(&q)))
    });
    g.bench_function("RU", |b| {
        b.iter(|| rotation::orient(black_box(&arms.candidates[0]), 0.1, &q, &p1))
    });
    g.bench_function("FJU", |b| {
        b.iter(|| wrist::solve_wrist(black_box(&arms.candidates[0]), &o.rotation))
    });
    g.bench_function("solve (all five, both arrays, 4 arm x 2 wrist)", |b| {
        b.iter(|| stages::solve(&rig, black_box(&s)))
    });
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
                let mut t = Tracker::new(&rig, Start::default());
                process_block(&rig, black_box(&block), &mut t, exec)
            })
        });
    }
    let mut t = Tracker::new(&rig, Start::default());
    let rows = process_block(&rig, &block, &mut t, Exec::Sequential);
    for (name, exec) in [("sequential", Exec::Sequential), ("parallel", Exec::Parallel)] {
        g.bench_function(format!("format, {name}"), |b| {
            b.iter(|| format_rows(black_box(&rows), Table::Combined, Units::default(), exec))
        });
    }
    g.finish();
}

criterion_group!(benches, stages_bench, block_bench);
criterion_main!(benches);
