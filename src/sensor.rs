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

/// Where Cramer's (1993) interpolating equation was fitted: 0–30 °C. Outside it a row is
/// flagged `sound_speed_extrapolated`.
pub const CRAMER_TEMPERATURE_RANGE_C: std::ops::RangeInclusive<f64> = 0.0..=30.0;
/// Cramer's pressure range, kPa (a rig outside it is refused).
pub const CRAMER_PRESSURE_RANGE_KPA: std::ops::RangeInclusive<f64> = 75.0..=102.0;
/// Cramer's CO₂ mole fractions, ppm: up to 1%.
pub const CRAMER_CO2_RANGE_PPM: std::ops::RangeInclusive<f64> = 0.0..=10_000.0;
/// Relative humidity, %.
pub const RH_RANGE_PCT: std::ops::RangeInclusive<f64> = 0.0..=100.0;

/// The state of the air a speed of sound is computed for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Air {
    pub temp_c: f64,
    /// Relative humidity, %.
    pub rh_pct: f64,
    pub pressure_kpa: f64,
    /// CO₂ mole fraction, ppm.
    pub co2_ppm: f64,
}

/// Speed of sound in humid air, m/s: Cramer, O. (1993), "The variation of the specific
/// heat ratio and the speed of sound in air with temperature, pressure, humidity, and CO₂
/// concentration", J. Acoust. Soc. Am. 93(5), 2510–2516, the interpolating equation of
/// p. 2514 (coefficients a0…a15), with the water-vapour mole fraction x_w = h·f·p_sv/p from
/// the enhancement factor f = 1.00062 + 3.14e-8·p + 5.6e-7·t² and the saturation vapour
/// pressure of Davis (1992), Metrologia 29, 67–70 — as NPL's calculator does. Valid for
/// 0–30 °C, 75–102 kPa, x_w < 0.06, CO₂ up to 1%.
pub fn cramer_mps(air: &Air) -> f64 {
    const A: [f64; 16] = [
        331.5024, 0.603055, -0.000528, 51.471935, 0.1495874, -0.000782, -1.82e-7, 3.73e-8, -2.93e-10, -85.20931,
        -0.228525, 5.91e-5, -2.835149, -2.15e-13, 29.179762, 0.000486,
    ];
    let t = air.temp_c;
    let t_k = t + 273.15;
    let p = air.pressure_kpa * 1e3;
    // Davis (1992): p_sv = exp(A·T² + B·T + C + D/T) Pa, T in kelvin.
    let p_sv = (1.2378847e-5 * t_k * t_k - 1.9121316e-2 * t_k + 33.93711047 - 6.3431645e3 / t_k).exp();
    let f = 1.00062 + 3.14e-8 * p + 5.6e-7 * t * t;
    let xw = air.rh_pct / 100.0 * f * p_sv / p;
    let xc = air.co2_ppm * 1e-6;
    A[0] + A[1] * t
        + A[2] * t * t
        + (A[3] + A[4] * t + A[5] * t * t) * xw
        + (A[6] + A[7] * t + A[8] * t * t) * p
        + (A[9] + A[10] * t + A[11] * t * t) * xc
        + A[12] * xw * xw
        + A[13] * p * p
        + A[14] * xc * xc
        + A[15] * xw * p * xc
}

/// Speed of sound, m/s, for `air` under `model` (eqn 2: c = 331.4 · √(T_K / 273),
/// T_K = temp_c + 273.15; or Cramer (1993); or a fixed speed).
pub fn speed_of_sound_mps(model: SoundSpeed, air: &Air) -> f64 {
    match model {
        SoundSpeed::Paper => 331.4 * ((air.temp_c + 273.15) / 273.0).sqrt(),
        SoundSpeed::Cramer => cramer_mps(air),
        SoundSpeed::Fixed(c) => c,
    }
}

/// The air temperature, °C, at which `model` gives `speed_mps` (the other properties of
/// `air` held): eqn 2 inverted, or Cramer's equation solved by Newton's method. `None` for a
/// fixed speed (no temperature implied) or a speed no temperature in
/// [`TEMPERATURE_RANGE_C`] gives.
pub fn temperature_for_speed_c(model: SoundSpeed, speed_mps: f64, air: &Air) -> Option<f64> {
    let t = match model {
        SoundSpeed::Fixed(_) => return None,
        SoundSpeed::Paper => 273.0 * (speed_mps / 331.4).powi(2) - 273.15,
        SoundSpeed::Cramer => {
            // About 0.6 m/s per °C: Newton from the logged temperature converges in a few
            // steps; the derivative is taken numerically over 0.01 °C.
            let mut t = air.temp_c;
            for _ in 0..8 {
                let at = |tc: f64| cramer_mps(&Air { temp_c: tc, ..*air });
                let slope = (at(t + 0.005) - at(t - 0.005)) / 0.01;
                if !(slope.is_finite() && slope > 0.0) {
                    return None;
                }
                let step = (speed_mps - at(t)) / slope;
                t += step;
                if !t.is_finite() || !TEMPERATURE_RANGE_C.contains(&t) {
                    return None;
                }
                if step.abs() < 1e-9 {
                    break;
                }
            }
            t
        }
    };
    (t.is_finite() && TEMPERATURE_RANGE_C.contains(&t)).then_some(t)
}

impl Sensor {
    /// The air of a sample: its temperature, its relative humidity if the log has one, the
    /// rig's humidity, pressure and CO₂ otherwise.
    pub fn air(&self, temp_c: f64, rh_pct: Option<f64>) -> Air {
        Air {
            temp_c,
            rh_pct: rh_pct.unwrap_or(self.rh_pct),
            pressure_kpa: self.pressure_kpa,
            co2_ppm: self.co2_ppm,
        }
    }

    /// Speed of sound, m/s, for a sample's temperature and humidity.
    pub fn speed_mps(&self, temp_c: f64, rh_pct: Option<f64>) -> f64 {
        speed_of_sound_mps(self.sound_speed, &self.air(temp_c, rh_pct))
    }

    /// Standard deviation of a range from count noise and rounding, metres, at `speed_mps`:
    /// √(noise_counts² + 1/12) counts (a rounded count is uniform within ±½).
    pub fn range_sigma_m(&self, speed_mps: f64) -> f64 {
        let counts = (self.noise_counts * self.noise_counts + 1.0 / 12.0).sqrt();
        counts * speed_mps / self.clock_hz
    }
}

/// Whether a count is an echo: not 0, below `max_count`, and after the latency.
#[inline(always)]
fn is_echo(sensor: &Sensor, count: u32) -> bool {
    // `&`, not `&&`: three compares and no branch.
    (count != 0) & (count < sensor.max_count) & (f64::from(count) > sensor.latency_counts)
}

/// Distance for a count, m (eqn 1: l = c · t, t = (count − latency) / clock), whether or
/// not the count is an echo.
#[inline(always)]
fn distance_m(sensor: &Sensor, speed_m_per_s: f64, count: u32) -> f64 {
    speed_m_per_s * (f64::from(count) - sensor.latency_counts) / sensor.clock_hz
}

/// One array's ranges as the MUs read them: each receiver's distance (0 where blocked)
/// and a bit per receiver that heard an echo (bit k for receiver k), so that a triple's
/// test is one mask.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Heard {
    /// Metres, 0 where blocked.
    pub range_m: [f64; RECEIVERS],
    pub valid: u8,
}

impl Heard {
    /// The ranges' values and which receivers have one.
    pub fn of(ranges: &Ranges) -> Heard {
        let mut h = Heard::default();
        for (k, r) in ranges.0.iter().enumerate() {
            if let Some(r) = r {
                h.range_m[k] = *r;
                h.valid |= 1 << k;
            }
        }
        h
    }

    /// As [`Ranges`], into `out` (an array built aside was copied).
    pub fn ranges_into(&self, out: &mut Ranges) {
        for (k, r) in out.0.iter_mut().enumerate() {
            *r = (self.valid >> k & 1 != 0).then_some(self.range_m[k]);
        }
    }
}

/// Distances of one array at a speed of sound, as the MUs read them.
pub fn heard(sensor: &Sensor, speed_mps: f64, counts: &Counts) -> Heard {
    #[cfg(target_arch = "x86_64")]
    return sse2::heard(sensor, speed_mps, counts);
    #[cfg(not(target_arch = "x86_64"))]
    heard_each(sensor, speed_mps, counts)
}

/// [`heard`] count by count: the portable path, and what the SSE2 one is held to.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn heard_each(sensor: &Sensor, speed_mps: f64, counts: &Counts) -> Heard {
    let mut h = Heard::default();
    for (k, &n) in counts.0.iter().enumerate() {
        if is_echo(sensor, n) {
            h.range_m[k] = distance_m(sensor, speed_mps, n);
            h.valid |= 1 << k;
        }
    }
    h
}

/// [`heard`] two counts at a time on SSE2 (part of every x86-64 CPU, so no target flag is
/// needed): each lane [`distance_m`]'s operations in its order and [`is_echo`]'s tests,
/// so the result is [`heard_each`]'s to the bit, with four divisions for eight counts
/// and no branch.
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use std::arch::x86_64::*;

    use super::{Counts, Heard};
    use crate::rig::{RECEIVERS, Sensor};

    pub(super) fn heard(sensor: &Sensor, speed_mps: f64, counts: &Counts) -> Heard {
        let mut h = Heard::default();
        // SAFETY: the intrinsics need SSE2, which every x86-64 CPU has (it is in the
        // baseline target); the loads take 16 bytes from within `counts` (32 bytes) and the
        // stores write 16 bytes within `h.range_m` (64 bytes), unaligned.
        unsafe {
            // A u32 below 2^52 as the low bits of 2^52's mantissa: that double less 2^52 is
            // the count, exactly (SSE2 converts only signed 32-bit integers).
            let two_52 = _mm_set1_pd(4_503_599_627_370_496.0);
            let (zero, zero_i) = (_mm_setzero_pd(), _mm_setzero_si128());
            let latency = _mm_set1_pd(sensor.latency_counts);
            let max = _mm_set1_pd(f64::from(sensor.max_count));
            let (speed, clock) = (_mm_set1_pd(speed_mps), _mm_set1_pd(sensor.clock_hz));
            for q in 0..RECEIVERS / 4 {
                let four = _mm_loadu_si128(counts.0[4 * q..4 * q + 4].as_ptr().cast());
                let halves = [_mm_unpacklo_epi32(four, zero_i), _mm_unpackhi_epi32(four, zero_i)];
                for (i, half) in halves.into_iter().enumerate() {
                    let k = 4 * q + 2 * i;
                    let count = _mm_sub_pd(_mm_or_pd(_mm_castsi128_pd(half), two_52), two_52);
                    // Exact, as the scalar comparisons of the integers are: both sides are
                    // integers a double holds exactly.
                    let echo = _mm_and_pd(
                        _mm_and_pd(_mm_cmpneq_pd(count, zero), _mm_cmplt_pd(count, max)),
                        _mm_cmpgt_pd(count, latency),
                    );
                    let range = _mm_div_pd(_mm_mul_pd(speed, _mm_sub_pd(count, latency)), clock);
                    _mm_storeu_pd(h.range_m[k..k + 2].as_mut_ptr(), _mm_and_pd(range, echo));
                    h.valid |= (_mm_movemask_pd(echo) as u8) << k;
                }
            }
        }
        h
    }
}

/// Distances of one array at a speed of sound.
pub fn ranges_at(sensor: &Sensor, speed_mps: f64, counts: &Counts) -> Ranges {
    let mut out = Ranges([None; RECEIVERS]);
    heard(sensor, speed_mps, counts).ranges_into(&mut out);
    out
}

/// Distances of one array at one temperature (the rig's humidity).
pub fn ranges(sensor: &Sensor, temp_c: f64, counts: &Counts) -> Ranges {
    ranges_at(sensor, sensor.speed_mps(temp_c, None), counts)
}

/// The inverse, for the forward model: the count a range would give (unrounded), at a
/// temperature and the rig's humidity.
pub fn count_for_range(sensor: &Sensor, temp_c: f64, range_m: f64) -> f64 {
    count_for_range_at(sensor, sensor.speed_mps(temp_c, None), range_m)
}

/// The count a range would give (unrounded) at a speed of sound.
pub fn count_for_range_at(sensor: &Sensor, speed_mps: f64, range_m: f64) -> f64 {
    range_m / speed_mps * sensor.clock_hz + sensor.latency_counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;

    fn air(temp_c: f64, rh_pct: f64) -> Air {
        Air {
            temp_c,
            rh_pct,
            pressure_kpa: 101.325,
            co2_ppm: 400.0,
        }
    }

    #[test]
    fn speed_of_sound_follows_eqn_2() {
        // Hand calculation: 331.4 * sqrt(293.15 / 273) = 331.4 * 1.03625 = 343.41 m/s at 20 °C.
        let c = speed_of_sound_mps(SoundSpeed::Paper, &air(20.0, 50.0));
        assert!((c - 331.4 * (293.15f64 / 273.0).sqrt()).abs() < 1e-12);
        assert!((c - 343.41).abs() < 0.01, "{c}");
        assert!((speed_of_sound_mps(SoundSpeed::Paper, &air(-0.15, 0.0)) - 331.4).abs() < 1e-12);
    }

    /// Published value: NPL's speed-of-sound calculator (Cramer 1993 with Davis 1992), as
    /// published: 343.99 m/s at 20 °C, 50% RH, 101.325 kPa, 400 ppm CO₂ (printed to
    /// 0.01 m/s, so within 0.005).
    const NPL_20C_50RH_MPS: f64 = 343.99;
    const PRINTED_HALF_ULP_MPS: f64 = 0.005;

    #[test]
    fn cramer_matches_the_published_value_and_its_bias_against_eqn_2() {
        let c = cramer_mps(&air(20.0, 50.0));
        assert!((c - NPL_20C_50RH_MPS).abs() <= PRINTED_HALF_ULP_MPS, "{c}");
        // The 1.7 mm per metre: (343.99 − 343.41) / 343.41.
        let paper = speed_of_sound_mps(SoundSpeed::Paper, &air(20.0, 50.0));
        let bias_mm_per_m = (c - paper) / paper * 1000.0;
        assert!((bias_mm_per_m - 1.7).abs() < 0.05, "{bias_mm_per_m}");
    }

    #[test]
    fn cramer_behaves_as_the_physics_says() {
        // Dry air at 0 °C: a0 plus the pressure and CO₂ terms, by hand:
        // 331.5024 − 1.82e-7·101325 − 85.20931·4e-4 − 2.15e-13·101325² + 29.179762·(4e-4)²
        // = 331.5024 − 0.018441 − 0.034084 − 0.002207 + 0.000005 = 331.4477 m/s.
        assert!((cramer_mps(&air(0.0, 0.0)) - 331.4477).abs() < 1e-4);
        // Water vapour is lighter than air: humidity raises the speed, more when warm.
        let dc = |t: f64| cramer_mps(&air(t, 100.0)) - cramer_mps(&air(t, 0.0));
        assert!(dc(5.0) > 0.0 && dc(25.0) > dc(5.0));
        // CO₂ is heavier: it lowers the speed.
        let more_co2 = Air {
            co2_ppm: 2000.0,
            ..air(20.0, 50.0)
        };
        assert!(cramer_mps(&more_co2) < cramer_mps(&air(20.0, 50.0)));
        // About 0.6 m/s per °C (a1).
        let slope = cramer_mps(&air(21.0, 0.0)) - cramer_mps(&air(20.0, 0.0));
        assert!((slope - 0.58).abs() < 0.03, "{slope}");
    }

    #[test]
    fn temperature_for_speed_inverts_both_models() {
        for model in [SoundSpeed::Paper, SoundSpeed::Cramer] {
            for t in [0.5, 12.0, 20.0, 29.0] {
                let a = air(t, 40.0);
                let c = speed_of_sound_mps(model, &a);
                let back = temperature_for_speed_c(model, c, &air(20.0, 40.0)).unwrap();
                assert!((back - t).abs() < 1e-6, "{model:?} {t} → {back}");
            }
        }
        assert_eq!(
            temperature_for_speed_c(SoundSpeed::Fixed(340.0), 340.0, &air(20.0, 0.0)),
            None
        );
        assert_eq!(temperature_for_speed_c(SoundSpeed::Paper, 1e6, &air(20.0, 0.0)), None);
        assert_eq!(
            temperature_for_speed_c(SoundSpeed::Cramer, f64::NAN, &air(20.0, 0.0)),
            None
        );
    }

    /// The range of receiver 1 for `count`.
    fn range_m(sensor: &Sensor, speed_mps: f64, count: u32) -> Option<f64> {
        let mut counts = Counts([1000; RECEIVERS]);
        counts.0[0] = count;
        ranges_at(sensor, speed_mps, &counts).0[0]
    }

    #[test]
    fn the_lanes_give_each_count_as_one_at_a_time_does_to_the_bit() {
        let mut seed = 3u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as u32
        };
        let mut sensor = Rig::default().sensor;
        let (mut echoes, mut blocked) = (0, 0);
        for n in 0..20_000 {
            sensor.latency_counts = f64::from(next() % 200) + if n % 3 == 0 { 0.5 } else { 0.0 };
            sensor.max_count = [65_535, u32::MAX, 3000][n % 3];
            let speed_mps = 300.0 + f64::from(next() % 100_000) / 1000.0;
            // Around the limits and anywhere, up to u32::MAX (beyond i32's range).
            let counts = Counts(std::array::from_fn(|_| match next() % 6 {
                0 => 0,
                1 => sensor.latency_counts as u32 + next() % 3,
                2 => sensor.max_count - next() % 2,
                3 => u32::MAX - next() % 2,
                4 => next() << (next() % 8),
                _ => next() % 20_000,
            }));
            let h = heard(&sensor, speed_mps, &counts);
            let each = heard_each(&sensor, speed_mps, &counts);
            assert_eq!(h.valid, each.valid, "{counts:?}");
            assert_eq!(
                h.range_m.map(f64::to_bits),
                each.range_m.map(f64::to_bits),
                "{counts:?}"
            );
            echoes += h.valid.count_ones();
            blocked += h.valid.count_zeros();
        }
        assert!(echoes > 50_000 && blocked > 50_000, "{echoes} {blocked}");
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
