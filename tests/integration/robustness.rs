//! Any counts at all through the library: no panic, no NaN, every row well formed.

use proptest::prelude::*;
use ulmd::pipeline::{Exec, format_rows, process_log};
use ulmd::rig::{Rig, Solver, SoundSpeed};
use ulmd::select::{Start, Tracker, TrackerKind};
use ulmd::sensor::Counts;
use ulmd::stages::Sample;
use ulmd::table::Format;
use ulmd::trajectory::{Layout, Table, Units};

fn count() -> impl Strategy<Value = u32> {
    prop_oneof![Just(0u32), 1u32..20_000, Just(65535u32), any::<u32>()]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
    #[test]
    fn arbitrary_counts_never_give_nan(
        rows in prop::collection::vec((prop::array::uniform8(count()), prop::array::uniform8(count()), -50.0f64..60.0, prop::option::of(-400.0f64..400.0), prop::option::of(0.0f64..100.0)), 1..20),
        variant in 0usize..4,
    ) {
        // Every AU: the paper's, least squares, robust, robust with the speed fitted and
        // Cramer's speed of sound.
        let mut rig = Rig::default();
        rig.sensor.solver = [Solver::Paper, Solver::Lsq, Solver::Robust, Solver::Robust][variant];
        if variant == 3 {
            rig.sensor.fit_sound_speed = true;
            rig.sensor.sound_speed = SoundSpeed::Cramer;
        }
        let samples: Vec<Sample> = rows.iter().enumerate().map(|(i, (w, t, temp, th6, rh))| Sample {
            time_s: i as f64,
            temp_c: *temp,
            wrist: Counts(*w),
            tool: Counts(*t),
            theta6_rad: th6.map(f64::to_radians),
            rh_pct: *rh,
        }).collect();
        for kind in [TrackerKind::Smooth, TrackerKind::Nearest] {
            let out = process_log(&rig, &samples, Tracker::with(&rig, Start::default(), kind, 1.0), Exec::Sequential);
            prop_assert_eq!(out.len(), samples.len());
            let text = String::from_utf8(format_rows(&out, &Layout::new(Table::Combined, Units::default(), Format::Csv), Exec::Sequential)).unwrap();
            prop_assert!(!text.to_lowercase().contains("nan") && !text.contains("inf"), "{}", text);
            for line in text.lines() {
                prop_assert_eq!(line.split(',').count(), 31);
            }
        }
    }
}
