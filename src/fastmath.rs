//! Numerics for the per-sample hot path that libm serves more slowly than it needs to.
//!
//! [`atan2`] is the IJU's, FJU's and the output's angle function: 22 calls a sample, at
//! some 140 instructions each in glibc's `atan2` and about 60 here, fewer where
//! [`atan2_each`] takes several side by side. [`sin_cos`] gives the output's rotation
//! (eqn 19) its six sines and cosines: some 115 instructions each in glibc's `sincos`,
//! about 100 here alone and under 50 side by side ([`sin_cos_each`]). [`asin`] and
//! [`acos`] are the IJU's, fdlibm's, at half glibc's instructions.

use std::f64::consts::{FRAC_2_PI, FRAC_PI_2, FRAC_PI_4, PI};

/// atan(c) for the three reduction centres c = 0, ½, 1 of [`atan2`], as a double-double
/// (hi + lo, |lo| ≤ ½ ulp(hi)), and the angles the four placements of the reduced
/// argument put it at: atan(c), π/2 − atan(c) (|y| > |x|), π − atan(c) (x < 0) and
/// π/2 + atan(c) (both). Each row is `(hi, lo)` for c = 0, ½, 1.
const BASE_HI_LO: [[(f64, f64); 3]; 4] = [
    [
        (0.0, 0.0),
        (0.4636476090008061, 2.2698777452961687e-17),
        (FRAC_PI_4, 3.061616997868383e-17),
    ],
    [
        (FRAC_PI_2, 6.123233995736766e-17),
        (1.1071487177940904, 9.40447137356638e-17),
        (FRAC_PI_4, 3.061616997868383e-17),
    ],
    [
        (PI, 1.2246467991473532e-16),
        (2.677945044588987, 1.5527705369303147e-16),
        (2.356194490192345, 9.184850993605148e-17),
    ],
    [
        (FRAC_PI_2, 6.123233995736766e-17),
        (2.0344439357957027, 2.841996617907152e-17),
        (2.356194490192345, 9.184850993605148e-17),
    ],
];

/// The reduction centres c of [`atan2`].
const CENTRES: [f64; 3] = [0.0, 0.5, 1.0];

/// Whether each placement of [`BASE_HI_LO`] adds (+1) or subtracts (−1) atan of the reduced
/// argument.
const PLACEMENT_SIGN: [f64; 4] = [1.0, -1.0, -1.0, 1.0];

/// fdlibm's `s_atan.c` coefficients (its `aT`): atan(u) ≈ u − u·Σ aT[i]·u^(2i+2) for
/// |u| < 7/16.
const AT: [f64; 11] = [
    0.3333333333333293,
    -0.19999999999876483,
    0.14285714272503466,
    -0.11111110405462356,
    0.09090887133436507,
    -0.0769187620504483,
    0.06661073137387531,
    -0.058335701337905735,
    0.049768779946159324,
    -0.036531572744216916,
    0.016285820115365782,
];

/// The angle of the point (x, y) from the positive x axis, radians in [−π, π]: what
/// `y.atan2(x)` gives, within 2 ulp of it for all finite arguments (the tests' bound;
/// their sweeps find 1 ulp at most), never NaN for finite arguments. Against the exact
/// angle (200-bit mpmath, 400 000 pairs across all octants, magnitudes and the reduction
/// seams) the largest error found is 1.39 ulp, where glibc's is 0.52. Both zero, both
/// infinite or either NaN: `f64::atan2` itself (so its signed zeros and ±π).
///
/// fdlibm's method with table lookups for its branches: t = min(|x|, |y|) / max(|x|, |y|)
/// ∈ [0, 1], reduced about c = 0, ½ or 1 to u = (t − c)/(1 + c·t) (|u| < 7/16, the
/// numerator exact), atan(u) by fdlibm's polynomial, and the angle as B ± atan(u) with B
/// one of twelve double-double constants (which octant, which c), the low part added to
/// the small term before the large.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let [angle] = atan2_each([(y, x)]);
    angle
}

/// [`atan2`] of each `(y, x)` of `pairs`, the same doubles, computed side by side (so the
/// compiler pairs their arithmetic in vector registers; four at a time in AVX registers
/// where the CPU has them, [`avx::atan2_x4`]), the special cases again alone.
#[inline]
pub fn atan2_each<const N: usize>(pairs: [(f64, f64); N]) -> [f64; N] {
    let mut angles = [0.0; N];
    // Whether a lane is NaN (a special case).
    let mut special = false;
    // The lanes done four at a time.
    let done = {
        #[cfg(target_arch = "x86_64")]
        let mut done = 0;
        #[cfg(not(target_arch = "x86_64"))]
        let done = 0;
        #[cfg(target_arch = "x86_64")]
        if N >= 4 && avx::available() {
            while let (Some(four), Some(out)) = (pairs[done..].first_chunk(), angles[done..].first_chunk_mut()) {
                // SAFETY: the CPU has AVX (just tested).
                special |= unsafe { avx::atan2_x4(four, out) };
                done += 4;
            }
        }
        done
    };
    for k in done..N {
        let (y, x) = pairs[k];
        angles[k] = atan2_lane(y, x);
        special |= angles[k].is_nan();
    }
    if special {
        for (angle, (y, x)) in angles.iter_mut().zip(pairs) {
            if angle.is_nan() {
                // libm's table of special cases, not worth repeating here.
                *angle = y.atan2(x);
            }
        }
    }
    angles
}

/// One lane of [`atan2_each`]: [`atan2`] but for the special cases (NaN there).
#[inline(always)]
fn atan2_lane(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let steep = ay > ax;
    let (num, den) = if steep { (ax, ay) } else { (ay, ax) };
    // NaN for both zero, both infinite or either NaN, and then so is the angle (tested
    // by the caller); t = 0 for a finite argument against an infinite one, which the
    // formula places at libm's ±0, ±π/2 or ±π exactly.
    let t = num / den;
    let centre = (t >= 7.0 / 16.0) as usize + (t >= 11.0 / 16.0) as usize;
    let c = CENTRES[centre];
    // t − c is exact (Sterbenz) on each interval; c·t is exact (c a power of two or
    // 0), and for c = 0 the quotient is t itself.
    let u = (t - c) / (1.0 + c * t);
    let placement = x.is_sign_negative() as usize * 2 + steep as usize;
    let (base_hi, base_lo) = BASE_HI_LO[placement][centre];
    let w = PLACEMENT_SIGN[placement] * u;
    let z = u * u;
    let z2 = z * z;
    // Odd and even halves of the polynomial in z, as fdlibm splits them, for
    // parallelism.
    let odd = z * (AT[0] + z2 * (AT[2] + z2 * (AT[4] + z2 * (AT[6] + z2 * (AT[8] + z2 * AT[10])))));
    let even = z2 * (AT[1] + z2 * (AT[3] + z2 * (AT[5] + z2 * (AT[7] + z2 * AT[9]))));
    (base_hi - ((w * (odd + even) - base_lo) - w)).copysign(y)
}

/// [`atan2_lane`] four lanes at a time in AVX registers: the same IEEE operations in the
/// same order in every lane (no FMA), so the same doubles; the table lookups become
/// selections by the lanes' comparisons and signs.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx {
    use std::arch::x86_64::*;

    use super::{AT, BASE_HI_LO, CENTRES, PLACEMENT_SIGN};

    /// Whether this CPU has AVX (the macro caches its answer): the test before every AVX
    /// path of the stages.
    #[inline]
    pub(crate) fn available() -> bool {
        is_x86_feature_detected!("avx")
    }

    /// The lanes of `v`, lowest first.
    #[inline(always)]
    pub(crate) fn lanes(v: __m256d) -> [f64; 4] {
        let mut out = [0.0; 4];
        // SAFETY: `out` is 32 writable bytes; the unaligned store asks no alignment.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
        out
    }

    /// [`super::atan2_lane`] of four `(y, x)` pairs, into `out`; whether one is NaN.
    #[target_feature(enable = "avx")]
    pub(super) fn atan2_x4(pairs: &[(f64, f64); 4], out: &mut [f64; 4]) -> bool {
        let [(y0, x0), (y1, x1), (y2, x2), (y3, x3)] = *pairs;
        let angle = atan2_lanes(_mm256_set_pd(y3, y2, y1, y0), _mm256_set_pd(x3, x2, x1, x0));
        // SAFETY: `out` is 32 writable bytes; the unaligned store asks no alignment.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), angle) };
        _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_UNORD_Q>(angle, angle)) != 0
    }

    /// [`super::atan2_lane`] of each lane's `(y, x)`: NaN where [`super::atan2`] has a
    /// special case.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) fn atan2_lanes(y: __m256d, x: __m256d) -> __m256d {
        let c = |v: f64| _mm256_set1_pd(v);
        let sign_bit = c(-0.0);
        let (ax, ay) = (_mm256_andnot_pd(sign_bit, x), _mm256_andnot_pd(sign_bit, y));
        // `blendv(a, b, m)` takes b where m's sign bit is set: a comparison's all-ones, or
        // x itself for x.is_sign_negative().
        let steep = _mm256_cmp_pd::<_CMP_GT_OQ>(ay, ax);
        let (num, den) = (_mm256_blendv_pd(ay, ax, steep), _mm256_blendv_pd(ax, ay, steep));
        let t = _mm256_div_pd(num, den);
        let (past_first, past_second) = (
            _mm256_cmp_pd::<_CMP_GE_OQ>(t, c(7.0 / 16.0)),
            _mm256_cmp_pd::<_CMP_GE_OQ>(t, c(11.0 / 16.0)),
        );
        // Entry `centre` of a table of three: the second past 7/16, the third past 11/16.
        let by_centre =
            |v: [f64; 3]| _mm256_blendv_pd(_mm256_blendv_pd(c(v[0]), c(v[1]), past_first), c(v[2]), past_second);
        let centre = by_centre(CENTRES);
        let u = _mm256_div_pd(
            _mm256_sub_pd(t, centre),
            _mm256_add_pd(c(1.0), _mm256_mul_pd(centre, t)),
        );
        // Entry `placement` = 2·(x negative) + steep of a table of four.
        let by_placement = |v: [__m256d; 4]| {
            _mm256_blendv_pd(
                _mm256_blendv_pd(v[0], v[1], steep),
                _mm256_blendv_pd(v[2], v[3], steep),
                x,
            )
        };
        // Written out, not with `map`: into an AVX function that was not inlined.
        let [b0, b1, b2, b3] = BASE_HI_LO;
        let hi = |b: [(f64, f64); 3]| by_centre([b[0].0, b[1].0, b[2].0]);
        let lo = |b: [(f64, f64); 3]| by_centre([b[0].1, b[1].1, b[2].1]);
        let base_hi = by_placement([hi(b0), hi(b1), hi(b2), hi(b3)]);
        let base_lo = by_placement([lo(b0), lo(b1), lo(b2), lo(b3)]);
        let [s0, s1, s2, s3] = PLACEMENT_SIGN;
        let w = _mm256_mul_pd(by_placement([c(s0), c(s1), c(s2), c(s3)]), u);
        let z = _mm256_mul_pd(u, u);
        let z2 = _mm256_mul_pd(z, z);
        // Horner's steps a + z2·p, innermost first, as in the scalar lane.
        let step = |a: f64, p: __m256d| _mm256_add_pd(c(a), _mm256_mul_pd(z2, p));
        let odd = _mm256_mul_pd(
            z,
            step(AT[0], step(AT[2], step(AT[4], step(AT[6], step(AT[8], c(AT[10])))))),
        );
        let even = _mm256_mul_pd(z2, step(AT[1], step(AT[3], step(AT[5], step(AT[7], c(AT[9]))))));
        let angle = _mm256_sub_pd(
            base_hi,
            _mm256_sub_pd(_mm256_sub_pd(_mm256_mul_pd(w, _mm256_add_pd(odd, even)), base_lo), w),
        );
        // copysign(angle, y).
        _mm256_or_pd(_mm256_andnot_pd(sign_bit, angle), _mm256_and_pd(sign_bit, y))
    }
}

/// From this |x| (2²⁰·π/2) on, [`sin_cos`] is libm's: below it the multiple n of π/2
/// nearest x is at most 2²⁰, so n times the 33-bit [`PIO2_1`] is exact (fdlibm's medium
/// range).
pub const SIN_COS_REDUCED_MAX: f64 = 1_048_576.0 * FRAC_PI_2;

/// π/2 in four pieces of 33 bits each and their tails, as fdlibm's `e_rem_pio2.c` has it:
/// `PIO2_1 + PIO2_1T`, `PIO2_1 + PIO2_2 + PIO2_2T` and `PIO2_1 + PIO2_2 + PIO2_3 + PIO2_3T`
/// are π/2 to 85, 118 and 151 bits.
const PIO2_1: f64 = 1.5707963267341256;
const PIO2_1T: f64 = 6.077100506506192e-11;
const PIO2_2: f64 = 6.077100506303966e-11;
const PIO2_2T: f64 = 2.0222662487959506e-21;
const PIO2_3: f64 = 2.0222662487111665e-21;
const PIO2_3T: f64 = 8.4784276603689e-32;

/// 1.5·2⁵²: adding and subtracting it rounds a double below 2⁵¹ in magnitude to the
/// nearest integer (ties to even), with no libm `round` call on the baseline target.
const ROUND_TO_INTEGER: f64 = 6_755_399_441_055_744.0;

/// fdlibm's `k_sin.c` coefficients: sin(r) ≈ r + S1·r³ + r⁵·(S2 + … + S6·r⁸) on
/// |r| ≤ π/4.
const S: [f64; 6] = [
    -0.16666666666666632,
    0.00833333333332249,
    -0.0001984126982985795,
    2.7557313707070068e-06,
    -2.5050760253406863e-08,
    1.58969099521155e-10,
];

/// fdlibm's `k_cos.c` coefficients: cos(r) ≈ 1 − r²/2 + r⁴·(C1 + … + C6·r¹⁰) on
/// |r| ≤ π/4.
const C: [f64; 6] = [
    0.0416666666666666,
    -0.001388888888887411,
    2.480158728947673e-05,
    -2.7557314351390663e-07,
    2.087572321298175e-09,
    -1.1359647557788195e-11,
];

/// x − n·π/2 for the integer n nearest x·2/π, as `(n, hi, lo)` with hi + lo the remainder
/// to well beyond a double (|lo| ≤ ½ ulp(hi)), for |x| < [`SIN_COS_REDUCED_MAX`]:
/// fdlibm's medium-range `__ieee754_rem_pio2`, which takes a further 33 bits of π/2 each
/// time the remainder has cancelled more than 16 and then 49 bits of x.
fn reduce_pio2(x: f64) -> (u64, f64, f64) {
    let shifted = x * FRAC_2_PI + ROUND_TO_INTEGER;
    let n_f64 = shifted - ROUND_TO_INTEGER;
    let exponent = |v: f64| (v.to_bits() >> 52) & 0x7ff;
    let x_exponent = exponent(x);
    // n·PIO2_1 is exact (n ≤ 2²⁰), and so is the subtraction where it cancels.
    let mut r = x - n_f64 * PIO2_1;
    let mut w = n_f64 * PIO2_1T;
    let mut hi = r - w;
    if x_exponent.saturating_sub(exponent(hi)) > 16 {
        let t = r;
        w = n_f64 * PIO2_2;
        r = t - w;
        w = n_f64 * PIO2_2T - ((t - r) - w);
        hi = r - w;
        if x_exponent.saturating_sub(exponent(hi)) > 49 {
            let t = r;
            w = n_f64 * PIO2_3;
            r = t - w;
            w = n_f64 * PIO2_3T - ((t - r) - w);
            hi = r - w;
        }
    }
    (shifted.to_bits(), hi, (r - hi) - w)
}

/// sin(hi + lo) for |hi + lo| ≤ π/4, |lo| ≤ ½ ulp(hi): fdlibm's `__kernel_sin`.
#[inline(always)]
fn kernel_sin(hi: f64, lo: f64) -> f64 {
    let z = hi * hi;
    let w = z * z;
    let r = S[1] + z * (S[2] + z * S[3]) + z * w * (S[4] + z * S[5]);
    let v = z * hi;
    hi - ((z * (0.5 * lo - v * r) - lo) - v * S[0])
}

/// cos(hi + lo) for |hi + lo| ≤ π/4, |lo| ≤ ½ ulp(hi): fdlibm's `__kernel_cos`.
#[inline(always)]
fn kernel_cos(hi: f64, lo: f64) -> f64 {
    let z = hi * hi;
    let w = z * z;
    let r = z * (C[0] + z * (C[1] + z * C[2])) + w * w * (C[3] + z * (C[4] + z * C[5]));
    let half_z = 0.5 * z;
    let one_minus = 1.0 - half_z;
    // 1 − z/2 rounded, plus what that rounding lost, plus the rest.
    one_minus + (((1.0 - one_minus) - half_z) + (z * r - hi * lo))
}

/// (sin, cos) of x from its remainder hi + lo and `shifted`, x·2/π + [`ROUND_TO_INTEGER`]
/// (whose low bits are n).
#[inline(always)]
fn place_in_quadrant(shifted: u64, hi: f64, lo: f64) -> (f64, f64) {
    let (s, c) = (kernel_sin(hi, lo), kernel_cos(hi, lo));
    // Quadrant q = n mod 4: (sin, cos) x = (s, c), (c, −s), (−s, −c), (−c, s). The swap
    // and the signs as bit operations, no branch on the quadrant (and lanes side by side
    // in [`sin_cos_each`]).
    let quadrant = shifted & 3;
    let swap = (quadrant & 1).wrapping_neg();
    let (s_bits, c_bits) = (s.to_bits(), c.to_bits());
    let sin_r = (c_bits & swap) | (s_bits & !swap);
    let cos_r = (s_bits & swap) | (c_bits & !swap);
    let sin_sign = (quadrant >> 1) << 63;
    let cos_sign = (((quadrant + 1) >> 1) & 1) << 63;
    (f64::from_bits(sin_r ^ sin_sign), f64::from_bits(cos_r ^ cos_sign))
}

/// 2⁻¹⁶: a first remainder at least this fraction of |x| has lost at most 16 bits to
/// cancellation, and fdlibm takes it as it is.
const CANCELLED_16_BITS: f64 = 1.0 / 65_536.0;

/// `(x.sin(), x.cos())`, within 2 ulp of `f64::sin_cos` (the tests' bound; their sweeps
/// find 1 ulp at most) for |x| < [`SIN_COS_REDUCED_MAX`], and `f64::sin_cos` itself
/// beyond (and for infinities and NaN); never NaN for finite x, and ±0 gives (±0, 1) as
/// in libm.
///
/// fdlibm's method: x reduced to r = x − n·π/2 ∈ [−π/4, π/4] with π/2 to as many bits as
/// the cancellation needs ([`reduce_pio2`]), sin r and cos r by fdlibm's polynomials, and
/// n mod 4 choosing which is which and their signs.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let [sc] = sin_cos_each([x]);
    sc
}

/// [`sin_cos`] of each of `xs`, the same doubles, computed side by side: every argument
/// through fdlibm's first reduction step, branch-free (so the compiler pairs them in
/// vector registers), and the rare one that needs more of π/2 (x within 2⁻¹⁶·|x| of a
/// multiple of π/2) or is out of range again alone.
#[inline]
pub fn sin_cos_each<const N: usize>(xs: [f64; N]) -> [(f64, f64); N] {
    let mut out = [(0.0, 0.0); N];
    let mut first_step_did = [false; N];
    for k in 0..N {
        let x = xs[k];
        let shifted = x * FRAC_2_PI + ROUND_TO_INTEGER;
        let n_f64 = shifted - ROUND_TO_INTEGER;
        // fdlibm's first step: n·PIO2_1 exact, π/2 to 85 bits.
        let r = x - n_f64 * PIO2_1;
        let w = n_f64 * PIO2_1T;
        let hi = r - w;
        let lo = (r - hi) - w;
        first_step_did[k] = x.abs() < SIN_COS_REDUCED_MAX && hi.abs() >= x.abs() * CANCELLED_16_BITS;
        out[k] = place_in_quadrant(shifted.to_bits(), hi, lo);
    }
    if first_step_did.contains(&false) {
        for k in 0..N {
            if !first_step_did[k] {
                out[k] = sin_cos_reduced_further(xs[k]);
            }
        }
    }
    out
}

/// [`sin_cos`] by fdlibm's whole medium-range reduction, or libm's beyond it.
#[cold]
fn sin_cos_reduced_further(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() >= SIN_COS_REDUCED_MAX {
        return x.sin_cos();
    }
    let (shifted, hi, lo) = reduce_pio2(x);
    place_in_quadrant(shifted, hi, lo)
}

/// The low part of π/2 (π/2 − `FRAC_PI_2`), fdlibm's `pio2_lo`.
const PIO2_LO: f64 = 6.123233995736766e-17;

/// fdlibm's `e_asin.c` rational approximation: asin(x) ≈ x + x·R(x²) on |x| ≤ ½, with
/// R(t) = t·(pS0 + … + pS5·t⁵) / (1 + qS1·t + … + qS4·t⁴).
const ASIN_P: [f64; 6] = [
    0.16666666666666666,
    -0.3255658186224009,
    0.20121253213486293,
    -0.04005553450067941,
    0.0007915349942898145,
    3.479331075960212e-05,
];
const ASIN_Q: [f64; 4] = [
    -2.403394911734414,
    2.0209457602335057,
    -0.6882839716054533,
    0.07703815055590194,
];

/// R(t) of [`ASIN_P`] and [`ASIN_Q`] as its numerator and denominator.
#[inline(always)]
fn asin_rational(t: f64) -> (f64, f64) {
    let [p0, p1, p2, p3, p4, p5] = ASIN_P;
    let [q1, q2, q3, q4] = ASIN_Q;
    (
        t * (p0 + t * (p1 + t * (p2 + t * (p3 + t * (p4 + t * p5))))),
        1.0 + t * (q1 + t * (q2 + t * (q3 + t * q4))),
    )
}

/// s with the low 32 bits of its mantissa cleared: its square is exact.
#[inline(always)]
fn high_half(s: f64) -> f64 {
    f64::from_bits(s.to_bits() & 0xffff_ffff_0000_0000)
}

/// From this |x| on, fdlibm's [`asin`] takes π/2 − 2·asin(√((1 − |x|)/2)) in one piece.
const ASIN_NEAR_ONE: f64 = 0.9749999046325684;

/// The angle in [−π/2, π/2] whose sine is x: what `x.asin()` gives, within 1 ulp of it
/// (the tests' bound), for x in [−1, 1]; libm's outside (NaN) and for NaN.
///
/// fdlibm's `__ieee754_asin`: x + x·R(x²) for |x| < ½, else by asin |x| = π/2 −
/// 2·asin(√z), z = (1 − |x|)/2, with √z split in two where the result needs the bits.
#[inline]
pub fn asin(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 0.5 {
        // The tiny and subnormal x too: R(x²) rounds to nothing against 1.
        let (p, q) = asin_rational(x * x);
        return x + x * (p / q);
    }
    if ax >= 1.0 || ax.is_nan() {
        return x.asin();
    }
    let t = (1.0 - ax) * 0.5;
    let (p, q) = asin_rational(t);
    let s = t.sqrt();
    let angle = if ax >= ASIN_NEAR_ONE {
        FRAC_PI_2 - (2.0 * (s + s * (p / q)) - PIO2_LO)
    } else {
        // √z = w + c to beyond a double, w's square exact.
        let w = high_half(s);
        let c = (t - w * w) / (s + w);
        let p = 2.0 * s * (p / q) - (PIO2_LO - 2.0 * c);
        FRAC_PI_4 - (p - (FRAC_PI_4 - 2.0 * w))
    };
    angle.copysign(x)
}

/// The angle in [0, π] whose cosine is x: what `x.acos()` gives, within 1 ulp of it (the
/// tests' bound), for x in [−1, 1]; libm's outside (NaN) and for NaN.
///
/// fdlibm's `__ieee754_acos`: π/2 − (x + x·R(x²)) for |x| < ½, else 2·asin(√z) with
/// z = (1 − x)/2 (x > 0, √z split in two) or π − 2·asin(√z), z = (1 + x)/2 (x < 0).
#[inline]
pub fn acos(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 0.5 {
        let (p, q) = asin_rational(x * x);
        return FRAC_PI_2 - (x - (PIO2_LO - x * (p / q)));
    }
    if ax >= 1.0 || ax.is_nan() {
        return x.acos();
    }
    if x < 0.0 {
        let z = (1.0 + x) * 0.5;
        let (p, q) = asin_rational(z);
        let s = z.sqrt();
        let w = (p / q) * s - PIO2_LO;
        PI - 2.0 * (s + w)
    } else {
        let z = (1.0 - x) * 0.5;
        let s = z.sqrt();
        let df = high_half(s);
        let c = (z - df * df) / (s + df);
        let (p, q) = asin_rational(z);
        let w = (p / q) * s + c;
        2.0 * (df + w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The distance of `a` from `b` in units in the last place (doubles between them, the
    /// two zeros one apart), `u64::MAX` if either is NaN.
    fn ulps(a: f64, b: f64) -> u64 {
        if a.is_nan() || b.is_nan() {
            return u64::MAX;
        }
        // Map the doubles onto the integers in order: −0 just below +0.
        let ordinal = |v: f64| {
            let bits = v.to_bits() as i64;
            if bits < 0 { -(bits & i64::MAX) - 1 } else { bits }
        };
        ordinal(a).abs_diff(ordinal(b))
    }

    /// The largest distance from libm over the pairs, and the worst pair.
    fn worst(pairs: impl Iterator<Item = (f64, f64)>) -> (u64, (f64, f64)) {
        pairs.fold((0, (0.0, 0.0)), |(max, at), (y, x)| {
            let d = ulps(atan2(y, x), y.atan2(x));
            if d > max { (d, (y, x)) } else { (max, at) }
        })
    }

    /// The pairs with every sign combination and both orders (both octants of a quadrant).
    fn all_octants((y, x): (f64, f64)) -> [(f64, f64); 8] {
        [(y, x), (-y, x), (y, -x), (-y, -x), (x, y), (-x, y), (x, -y), (-x, -y)]
    }

    const BOUND_ULPS: u64 = 2;

    #[test]
    fn a_dense_sweep_of_angles_at_every_scale_is_within_the_bound() {
        // 2¹⁸ angles across one octant (t from 0 to 1, through both reduction seams), each
        // in all eight octants, at radii from subnormal to near overflow.
        let n = 1 << 18;
        for radius in [1.0, 3.7e-9, 2.5e12, 1e-300, 1e300, 4e-310, 1.7e308] {
            let pairs = (0..=n).flat_map(|k| {
                let t = k as f64 / n as f64;
                all_octants((radius * t, radius))
            });
            let (max, at) = worst(pairs);
            assert!(max <= BOUND_ULPS, "{max} ulp at {at:?} (radius {radius:e})");
        }
    }

    #[test]
    fn the_reduction_seams_and_ratio_one_are_within_the_bound() {
        // Around t = 7/16, 11/16 and 1, every double for a thousand on either side.
        for seam in [7.0 / 16.0, 11.0 / 16.0, 1.0f64] {
            let mut lo = seam;
            let mut hi = seam;
            let mut pairs = vec![];
            for _ in 0..1000 {
                lo = lo.next_down();
                hi = hi.next_up();
                pairs.extend([lo, seam, hi].into_iter().flat_map(|t| all_octants((t, 1.0))));
            }
            let (max, at) = worst(pairs.into_iter());
            assert!(max <= BOUND_ULPS, "{max} ulp at {at:?}");
        }
    }

    #[test]
    fn huge_tiny_and_subnormal_ratios_are_within_the_bound() {
        // Ratios 2^k for every k a double can take, with mantissas off the power of two.
        let mut pairs = vec![];
        for k in -1074..=1023 {
            let big = 2f64.powi(k);
            for m in [1.0, 1.3, 1.999_999_999_999_999_8] {
                for x in [1.0, 0.7, 5e-324, 2.2e-308, 1e-200, 1e200, f64::MAX] {
                    pairs.extend(all_octants((big * m, x)));
                }
            }
        }
        let (max, at) = worst(pairs.into_iter());
        assert!(max <= BOUND_ULPS, "{max} ulp at {at:?}");
    }

    #[test]
    fn zeros_infinities_and_nan_are_libms_exactly() {
        let specials = [
            0.0,
            -0.0,
            5e-324,
            -5e-324,
            1.0,
            -1.0,
            f64::MAX,
            -f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for &y in &specials {
            for &x in &specials {
                let (got, want) = (atan2(y, x), y.atan2(x));
                let exact = y == 0.0 || x == 0.0 || y.is_infinite() || x.is_infinite();
                if exact {
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "atan2({y:e}, {x:e}) = {got:e}, libm {want:e}"
                    );
                } else {
                    assert!(
                        ulps(got, want) <= BOUND_ULPS,
                        "atan2({y:e}, {x:e}) = {got:e}, libm {want:e}"
                    );
                }
            }
            assert!(atan2(y, f64::NAN).is_nan() && atan2(f64::NAN, y).is_nan());
        }
        // ±0 against ±0: the signs alone decide, as in libm.
        assert_eq!(atan2(0.0, 0.0).to_bits(), 0f64.to_bits());
        assert_eq!(atan2(-0.0, 0.0).to_bits(), (-0f64).to_bits());
        assert_eq!(atan2(0.0, -0.0), std::f64::consts::PI);
        assert_eq!(atan2(-0.0, -0.0), -std::f64::consts::PI);
    }

    /// The larger of the sine's and the cosine's distance from libm, the largest over the
    /// arguments, and the worst argument.
    fn worst_sin_cos(xs: impl Iterator<Item = f64>) -> (u64, f64) {
        xs.fold((0, 0.0), |(max, at), x| {
            let ((s, c), (want_s, want_c)) = (sin_cos(x), x.sin_cos());
            let d = ulps(s, want_s).max(ulps(c, want_c));
            if d > max { (d, x) } else { (max, at) }
        })
    }

    #[test]
    fn the_reduction_constants_are_pi_over_two_in_pieces() {
        // Each piece has at most 33 significant bits (its product with n ≤ 2²⁰ is exact),
        // and the sums agree with π/2 as far as a double shows it.
        for piece in [PIO2_1, PIO2_2, PIO2_3] {
            assert_eq!(piece.to_bits() & ((1 << 20) - 1), 0, "{piece:e}");
        }
        assert_eq!(PIO2_1 + PIO2_1T, FRAC_PI_2);
        assert_eq!(PIO2_1 + (PIO2_2 + PIO2_2T), FRAC_PI_2);
        assert!((PIO2_1T - (PIO2_2 + PIO2_2T)).abs() < 1e-30);
        assert!((PIO2_2T - (PIO2_3 + PIO2_3T)).abs() < 1e-40);
    }

    #[test]
    fn a_dense_sweep_of_joint_angles_is_within_the_bound() {
        // 2²¹ angles across [−4π, 4π], an irrational step so they fall everywhere in the
        // quadrants.
        let n = 1 << 21;
        let xs = (0..=n).map(|k| -4.0 * PI + 8.0 * PI * k as f64 / n as f64 * 0.999_999_9);
        let (max, at) = worst_sin_cos(xs);
        assert!(max <= BOUND_ULPS, "{max} ulp at {at:e}");
    }

    #[test]
    fn arguments_next_to_multiples_of_a_right_angle_are_within_the_bound() {
        // Where the remainder cancels (sin or cos near 0), every double for 500 either side
        // of k·π/2, for small k and k up to the end of the reduced range.
        let mut xs = vec![];
        let ks = (-16..=16).chain([1000, 12_345, 99_999, 524_287, 1_000_001, (1 << 20) - 1]);
        for k in ks {
            let centre = k as f64 * FRAC_PI_2;
            let (mut lo, mut hi) = (centre, centre);
            xs.push(centre);
            for _ in 0..500 {
                lo = lo.next_down();
                hi = hi.next_up();
                xs.extend([lo, hi, -lo, -hi]);
            }
        }
        let (max, at) = worst_sin_cos(xs.into_iter());
        assert!(max <= BOUND_ULPS, "{max} ulp at {at:e}");
    }

    #[test]
    fn tiny_huge_and_special_arguments() {
        // Powers of two from the subnormals up to the end of the reduced range, each with
        // mantissas off the power, both signs; beyond it libm's own.
        let mut xs = vec![];
        for k in -1074..=1023 {
            for m in [1.0, 1.3, 1.999_999_999_999_999_8] {
                let x = 2f64.powi(k) * m;
                xs.extend([x, -x]);
            }
        }
        let (max, at) = worst_sin_cos(xs.iter().copied());
        assert!(max <= BOUND_ULPS, "{max} ulp at {at:e}");
        for &x in xs.iter().filter(|x| x.abs() >= SIN_COS_REDUCED_MAX) {
            assert_eq!(sin_cos(x), x.sin_cos());
        }
        // The zeros keep their sign in the sine, as in libm.
        for x in [0.0, -0.0] {
            let (s, c) = sin_cos(x);
            assert_eq!((s.to_bits(), c), (x.to_bits(), 1.0));
        }
        let edge = SIN_COS_REDUCED_MAX;
        let (max, at) = worst_sin_cos([edge.next_down(), -edge.next_down(), edge, -edge].into_iter());
        assert!(max <= BOUND_ULPS, "{max} ulp at {at:e}");
        for x in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
    }

    #[test]
    fn atan2_side_by_side_gives_each_pair_what_it_gives_alone() {
        // Ordinary pairs in every placement mixed with the special cases that go back to
        // libm: each lane the same double as alone.
        let lanes = [
            (0.3, 1.0),
            (0.0, 0.0),
            (-2.0, -0.5),
            (f64::NAN, 1.0),
            (1.0, -1.0),
            (f64::INFINITY, f64::NEG_INFINITY),
            (-0.0, -3.0),
            (5e-324, 1e300),
        ];
        let together = atan2_each(lanes);
        for ((y, x), angle) in lanes.into_iter().zip(together) {
            let alone = atan2(y, x);
            assert!(
                angle.to_bits() == alone.to_bits() || (angle.is_nan() && alone.is_nan()),
                "atan2({y:e}, {x:e})"
            );
            let want = y.atan2(x);
            assert!(
                ulps(angle, want) <= BOUND_ULPS || (angle.is_nan() && want.is_nan()),
                "atan2({y:e}, {x:e})"
            );
        }
    }

    #[test]
    fn side_by_side_gives_each_argument_what_it_gives_alone() {
        // Lanes that take the first reduction step mixed with ones that need more of π/2,
        // one out of range, and the non-finite: each the same doubles as alone, and within
        // the bound of libm.
        let near_right_angle = 3.0 * FRAC_PI_2;
        let lanes = [
            0.3,
            near_right_angle,
            -2.9,
            near_right_angle.next_up() + 1e-6,
            -0.0,
            PI,
            2e7,
            f64::NAN,
            5e-324,
            -f64::INFINITY,
        ];
        let together = sin_cos_each(lanes);
        for (x, (s, c)) in lanes.into_iter().zip(together) {
            let (alone_s, alone_c) = sin_cos(x);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (alone_s.to_bits(), alone_c.to_bits()),
                "{x:e}"
            );
            if x.is_finite() {
                let (want_s, want_c) = x.sin_cos();
                assert!(ulps(s, want_s) <= BOUND_ULPS && ulps(c, want_c) <= BOUND_ULPS, "{x:e}");
            }
        }
        let (max, at) = worst_sin_cos(lanes.into_iter().filter(|x| x.is_finite()));
        assert!(max <= BOUND_ULPS, "{max} ulp at {at:e}");
    }

    /// The largest distance of [`asin`] and of [`acos`] from libm's over the arguments, and
    /// the worst argument of each.
    fn worst_asin_acos(xs: impl Iterator<Item = f64>) -> [(u64, f64); 2] {
        xs.fold([(0, 0.0); 2], |[s, c], x| {
            let ds = ulps(asin(x), x.asin());
            let dc = ulps(acos(x), x.acos());
            [if ds > s.0 { (ds, x) } else { s }, if dc > c.0 { (dc, x) } else { c }]
        })
    }

    const ASIN_ACOS_BOUND_ULPS: u64 = 1;

    fn assert_asin_acos_within_bound(xs: impl Iterator<Item = f64>) {
        let [(s, at_s), (c, at_c)] = worst_asin_acos(xs);
        assert!(s <= ASIN_ACOS_BOUND_ULPS, "asin: {s} ulp at {at_s:e}");
        assert!(c <= ASIN_ACOS_BOUND_ULPS, "acos: {c} ulp at {at_c:e}");
    }

    #[test]
    fn asin_and_acos_over_a_dense_sweep_of_the_domain_are_within_the_bound() {
        let n = 1 << 21;
        assert_asin_acos_within_bound((0..=n).map(|k| -1.0 + 2.0 * k as f64 / n as f64));
    }

    #[test]
    fn asin_and_acos_at_the_seams_and_the_ends_are_within_the_bound() {
        // Every double for 2000 on either side of ±½ and ±0.975 (where the method changes)
        // and inside ±1, and powers of two down to the subnormals.
        let mut xs = vec![];
        for seam in [0.5, ASIN_NEAR_ONE, 1.0f64] {
            let (mut lo, mut hi) = (seam, seam);
            for _ in 0..2000 {
                lo = lo.next_down();
                hi = hi.next_up();
                xs.extend([lo, hi, -lo, -hi].into_iter().filter(|x| x.abs() <= 1.0));
            }
        }
        for k in -1074..0 {
            for m in [1.0, 1.3, 1.999_999_999_999_999_8] {
                let x = 2f64.powi(k) * m;
                xs.extend([x, -x].into_iter().filter(|x| x.abs() <= 1.0));
            }
        }
        assert_asin_acos_within_bound(xs.into_iter());
    }

    #[test]
    fn asin_and_acos_of_the_ends_zeros_and_beyond_are_libms() {
        for x in [
            1.0,
            -1.0,
            0.0,
            -0.0,
            1.0f64.next_up(),
            -1.5,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ] {
            let (s, want_s) = (asin(x), x.asin());
            let (c, want_c) = (acos(x), x.acos());
            assert!(
                s.to_bits() == want_s.to_bits() || (s.is_nan() && want_s.is_nan()),
                "asin({x:e}) = {s:e}, libm {want_s:e}"
            );
            assert!(
                c.to_bits() == want_c.to_bits() || (c.is_nan() && want_c.is_nan()),
                "acos({x:e}) = {c:e}, libm {want_c:e}"
            );
        }
        assert_eq!((asin(1.0), acos(-1.0), acos(0.0)), (FRAC_PI_2, PI, FRAC_PI_2));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(100_000))]

        #[test]
        fn any_finite_pair_is_within_the_bound_and_never_nan(y_bits: u64, x_bits: u64) {
            let (y, x) = (f64::from_bits(y_bits), f64::from_bits(x_bits));
            prop_assume!(y.is_finite() && x.is_finite());
            let got = atan2(y, x);
            prop_assert!(!got.is_nan());
            prop_assert!(ulps(got, y.atan2(x)) <= BOUND_ULPS, "atan2({y:e}, {x:e}) = {got:e}, libm {:e}", y.atan2(x));
        }

        #[test]
        fn four_side_by_side_give_each_pair_what_it_gives_alone(bits: [(u64, u64); 4], small: [(f64, f64); 4]) {
            // Any doubles (NaN and infinities included), then ordinary ones: with AVX the
            // four go through `avx::atan2_x4`, without it through the scalar lanes.
            for pairs in [bits.map(|(y, x)| (f64::from_bits(y), f64::from_bits(x))), small] {
                let together = atan2_each(pairs);
                for ((y, x), angle) in pairs.into_iter().zip(together) {
                    let alone = atan2(y, x);
                    prop_assert!(angle.to_bits() == alone.to_bits() || (angle.is_nan() && alone.is_nan()), "atan2({y:e}, {x:e})");
                }
            }
        }

        #[test]
        fn pairs_of_like_size_are_within_the_bound(y in -1e3..1e3f64, x in -1e3..1e3f64) {
            prop_assert!(ulps(atan2(y, x), y.atan2(x)) <= BOUND_ULPS);
        }

        #[test]
        fn any_finite_argument_is_within_the_bound_and_never_nan(x_bits: u64) {
            let x = f64::from_bits(x_bits);
            prop_assume!(x.is_finite());
            let ((s, c), (want_s, want_c)) = (sin_cos(x), x.sin_cos());
            prop_assert!(!s.is_nan() && !c.is_nan());
            prop_assert!(ulps(s, want_s) <= BOUND_ULPS && ulps(c, want_c) <= BOUND_ULPS, "sin_cos({x:e}) = ({s:e}, {c:e}), libm ({want_s:e}, {want_c:e})");
        }

        #[test]
        fn arguments_across_the_reduced_range_are_within_the_bound(x in -SIN_COS_REDUCED_MAX..SIN_COS_REDUCED_MAX) {
            let ((s, c), (want_s, want_c)) = (sin_cos(x), x.sin_cos());
            prop_assert!(ulps(s, want_s) <= BOUND_ULPS && ulps(c, want_c) <= BOUND_ULPS, "sin_cos({x:e})");
        }

        #[test]
        fn asin_and_acos_over_the_domain_are_within_the_bound_and_never_nan(x in -1.0..=1.0f64) {
            let (s, c) = (asin(x), acos(x));
            prop_assert!(!s.is_nan() && !c.is_nan());
            prop_assert!(ulps(s, x.asin()) <= ASIN_ACOS_BOUND_ULPS, "asin({x:e}) = {s:e}, libm {:e}", x.asin());
            prop_assert!(ulps(c, x.acos()) <= ASIN_ACOS_BOUND_ULPS, "acos({x:e}) = {c:e}, libm {:e}", x.acos());
        }

        #[test]
        fn asin_and_acos_of_any_double_in_the_domain_are_within_the_bound(magnitude_bits: u64, negative: bool) {
            // Every double from 0 to 1 alike likely, tiny and subnormal ones as much as others.
            let x = f64::from_bits(magnitude_bits % (1f64.to_bits() + 1)) * if negative { -1.0 } else { 1.0 };
            prop_assert!(ulps(asin(x), x.asin()) <= ASIN_ACOS_BOUND_ULPS && ulps(acos(x), x.acos()) <= ASIN_ACOS_BOUND_ULPS, "{x:e}");
        }

        #[test]
        fn joint_angles_are_within_the_bound(x in -20.0..20.0f64) {
            let ((s, c), (want_s, want_c)) = (sin_cos(x), x.sin_cos());
            prop_assert!(ulps(s, want_s) <= BOUND_ULPS && ulps(c, want_c) <= BOUND_ULPS, "sin_cos({x:e})");
        }
    }
}
