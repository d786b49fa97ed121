//! Counts → time of flight → distance (eqns 1–2), and which receivers heard an echo.

use crate::rig::{RECEIVERS, Sensor, SoundSpeed};

/// The raw counter values of one transmitter array at the eight receivers. A count of 0
/// (also what an empty field reads as) or ≥ `max_count` means no echo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counts(pub [u32; RECEIVERS]);

/// Distances from one transmitter array to the eight receivers, metres; `None` where the
/// receiver is blocked.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ranges(pub [Option<f64>; RECEIVERS]);

/// Air temperatures the speed-of-sound model is used for, °C. Outside it a log value is
/// an input error rather than a silently absurd speed.
pub const TEMPERATURE_RANGE_C: std::ops::RangeInclusive<f64> = -100.0..=200.0;

/// Speed of sound, m/s, at `temp_c` (eqn 2: c = 331.4 · √(T_K / 273), T_K = temp_c + 273.15).
pub fn speed_of_sound_m_per_s(model: SoundSpeed, temp_c: f64) -> f64 {
    match model {
        SoundSpeed::Paper => 331.4 * ((temp_c + 273.15) / 273.0).sqrt(),
        SoundSpeed::Fixed(c) => c,
    }
}

/// Whether a count is an echo: not 0, below `max_count`, and after the latency.
fn is_echo(sensor: &Sensor, count: u32) -> bool {
    count != 0 && count < sensor.max_count && f64::from(count) > sensor.latency_counts
}

/// Distance for one count (eqn 1: l = c · t, t = (count − latency) / clock), or `None`
/// for a blocked receiver.
fn range_m(sensor: &Sensor, speed_m_per_s: f64, count: u32) -> Option<f64> {
    is_echo(sensor, count).then(|| speed_m_per_s * (f64::from(count) - sensor.latency_counts) / sensor.clock_hz)
}

/// Distances of one array at one temperature.
pub fn ranges(sensor: &Sensor, temp_c: f64, counts: &Counts) -> Ranges {
    let c = speed_of_sound_m_per_s(sensor.sound_speed, temp_c);
    Ranges(counts.0.map(|n| range_m(sensor, c, n)))
}

/// The inverse, for the forward model: the count a range would give (unrounded).
pub fn count_for_range(sensor: &Sensor, temp_c: f64, range_m: f64) -> f64 {
    let c = speed_of_sound_m_per_s(sensor.sound_speed, temp_c);
    range_m / c * sensor.clock_hz + sensor.latency_counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;

    #[test]
    fn speed_of_sound_follows_eqn_2() {
        // Hand calculation: 331.4 * sqrt(293.15 / 273) = 331.4 * 1.03625 = 343.41 m/s at 20 °C.
        let c = speed_of_sound_m_per_s(SoundSpeed::Paper, 20.0);
        assert!((c - 331.4 * (293.15f64 / 273.0).sqrt()).abs() < 1e-12);
        assert!((c - 343.41).abs() < 0.01, "{c}");
        assert!((speed_of_sound_m_per_s(SoundSpeed::Paper, -0.15) - 331.4).abs() < 1e-12);
    }

    #[test]
    fn blocked_counts_have_no_range() {
        let s = Rig::default().sensor;
        assert_eq!(range_m(&s, 340.0, 0), None);
        assert_eq!(range_m(&s, 340.0, 65535), None);
        assert_eq!(range_m(&s, 340.0, 70000), None);
        // 1000 counts at 1 MHz = 1 ms; at 340 m/s that is 0.34 m.
        assert!((range_m(&s, 340.0, 1000).unwrap() - 0.34).abs() < 1e-12);
    }

    #[test]
    fn latency_is_subtracted_and_counts_inside_it_are_no_echo() {
        let mut s = Rig::default().sensor;
        s.latency_counts = 100.0;
        assert!((range_m(&s, 340.0, 1100).unwrap() - 0.34).abs() < 1e-12);
        assert_eq!(range_m(&s, 340.0, 100), None);
        assert!((count_for_range(&s, 20.0, ranges(&s, 20.0, &Counts([1234; 8])).0[0].unwrap()) - 1234.0).abs() < 1e-9);
    }
}
