//! Stage 3, the Initial Joint calculations Unit (IJU, paper §6.3.1 and §9.2): θ1–θ3 from
//! the wrist centre Q for the four arm configurations (eqns 48–58, with the docs/equations.md §2
//! corrections: k6 = C2·pz − S2·k2, labels by the signs of k2 and k2·k6).

use std::f64::consts::PI;

use nalgebra::Vector3;
use thiserror::Error;

use crate::fastmath::{acos, asin, atan2, atan2_each};
use crate::kinematics::{Elbow, Shoulder};
use crate::rig::{Robot, Thresholds};

/// θ1–θ3 of one arm configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSolution {
    pub shoulder: Shoulder,
    pub elbow: Elbow,
    /// θ1, θ2, θ3, radians, each in (−π, π].
    pub theta_rad: [f64; 3],
}

/// The IJU's output: the four arm configurations and how close Q is to the arm's
/// singularities (docs/equations.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSolutions {
    /// In the order right-above, right-below, left-above, left-below.
    pub candidates: [ArmSolution; 4],
    /// |k2| = √(px² + py² − d3²), metres.
    pub k2_abs_m: f64,
    /// |k6|, the wrist centre's distance from the upper-arm line, metres.
    pub k6_abs_m: f64,
    pub shoulder_singular: bool,
    pub elbow_singular: bool,
}

/// Why a wrist centre has no arm solution.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum Unreachable {
    /// px² + py² < d3²: inside the cylinder of radius |d3| about z0 (beyond the tolerance).
    #[error("wrist centre {radial_m:.4} m from the base axis, inside the shoulder offset {offset_m:.4} m")]
    InsideShoulderCylinder { radial_m: f64, offset_m: f64 },
    /// Beyond the stretched arm (eqn 54's acos argument > 1 beyond the tolerance).
    #[error("wrist centre {distance_m:.4} m from the shoulder, beyond the reach {reach_m:.4} m")]
    BeyondReach { distance_m: f64, reach_m: f64 },
    /// Nearer the shoulder than the folded arm allows.
    #[error("wrist centre {distance_m:.4} m from the shoulder, inside the folded reach {reach_m:.4} m")]
    InsideFoldedReach { distance_m: f64, reach_m: f64 },
}

/// Wraps an angle into (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    // Most angles are already inside: for |a| < 3 the formula below returns a itself
    // ((a + π)/2π ∈ (0, 1) floors to 0), so skip it (and floor, a libm call on the
    // baseline target).
    if a.abs() < 3.0 {
        return a;
    }
    // floor rather than rem_euclid: this runs dozens of times per sample in selection.
    let x = a + PI;
    let turns = if a.abs() <= WRAP_BY_COMPARISON_MAX {
        turns_of(x)
    } else {
        floor(x / (2.0 * PI))
    };
    let w = a - 2.0 * PI * turns;
    if w <= -PI { w + 2.0 * PI } else { w.min(PI) }
}

/// Up to this |a|, [`wrap_pi`] counts the turns of a + π by comparisons ([`turns_of`]):
/// a + π then lies in (−2π, 4π).
const WRAP_BY_COMPARISON_MAX: f64 = 9.0;

/// ⌊x / 2π⌋ for x in (−2π, 4π), the quotient rounded as `/` rounds it, without the
/// division: −1, 0 or 1, by whether x ≥ 0 and x ≥ 2π (the double). The same integers:
/// x/2π ≥ 0 exactly when x ≥ 0; and x/2π rounds to 1 or more exactly when x ≥ 2π, since
/// below it x/2π ≤ 1 − ulp(2π)/2π, more than half a spacing (2^-54) under 1, as 2π is
/// not a power of two. Never −0, as ⌊x / 2π⌋ is not: a sum rounds to −0 only when both
/// its terms are −0, and π is not.
#[inline(always)]
fn turns_of(x: f64) -> f64 {
    (f64::from(u8::from(x >= 0.0)) - 1.0) + f64::from(u8::from(x >= 2.0 * PI))
}

/// `x.floor()` without the libm call it is on the baseline target: below 2⁵² in
/// magnitude by truncation (exact there), one less where that rounded a negative value
/// up; beyond, `x` is an integer already (or infinite, or NaN).
fn floor(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        // In range for i64, and the truncation is exact as an f64.
        let t = x as i64 as f64;
        if t > x { t - 1.0 } else { t }
    } else {
        x
    }
}

/// The sines and cosines of one arm configuration's θ1 and θ2 + θ3: all of θ1–θ3 that
/// R_T3 (eqn 17), the RU and the FJU's eqns 60–73 take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTrig {
    pub s1: f64,
    pub c1: f64,
    pub s23: f64,
    pub c23: f64,
}

impl ArmTrig {
    /// From the configuration's angles.
    pub fn of(arm: &ArmSolution) -> ArmTrig {
        let [t1, t2, t3] = arm.theta_rad;
        let (s1, c1) = t1.sin_cos();
        let (s23, c23) = (t2 + t3).sin_cos();
        ArmTrig { s1, c1, s23, c23 }
    }
}

/// (sin, cos) of the angle of (x, y) = (`cos_part`, `sin_part`) with length `norm`: the
/// normalised pair, or (where there is no length to normalise by) those of `angle`, its atan2.
fn unit_or(sin_part: f64, cos_part: f64, norm: f64, angle: f64) -> (f64, f64) {
    if norm > 0.0 && norm.is_finite() {
        (sin_part / norm, cos_part / norm)
    } else {
        angle.sin_cos()
    }
}

/// What eqns 51–58 take of one shoulder: θ1 (wrapped) with its sine and cosine, k2 (eqn 52)
/// and φ2 = atan2(pz, k2) with its sine and cosine.
#[derive(Clone, Copy)]
struct ArmPlane {
    s1: f64,
    c1: f64,
    k2: f64,
    phi2: f64,
    s_phi2: f64,
    c_phi2: f64,
    w1: f64,
}

/// What eqns 51–58 take of the arm and the wrist centre, the same for both shoulders:
/// the link lengths, pz, and k4 (eqn 54) with its sine and cosine.
#[derive(Clone, Copy)]
struct ElbowTriangle {
    a2: f64,
    a3: f64,
    d4: f64,
    pz: f64,
    k4: f64,
    s_k4: f64,
    c_k4: f64,
}

/// θ2 of one configuration with its sine and cosine, and (y3, x3), the pair whose atan2
/// is θ3 (eqn 56).
#[derive(Clone, Copy)]
struct ElbowAngles {
    t2: f64,
    s2: f64,
    c2: f64,
    y3: f64,
    x3: f64,
}

impl ElbowTriangle {
    /// What eqns 51–58 take of one shoulder: θ1 and its sine and cosine, k2 (eqn 52) and
    /// φ2 = atan2(pz, k2).
    #[inline(always)]
    fn plane(&self, theta1: f64, (s1, c1): (f64, f64), k2: f64, phi2: f64) -> ArmPlane {
        let pz = self.pz;
        let (s_phi2, c_phi2) = unit_or(pz, k2, (pz * pz + k2 * k2).sqrt(), phi2);
        ArmPlane {
            s1,
            c1,
            k2,
            phi2,
            s_phi2,
            c_phi2,
            w1: wrap_pi(theta1),
        }
    }

    /// Eqns 51 (`sign` +1) or 55 (−1) and 57–58 for one shoulder: θ2 and the pair of
    /// eqn 56.
    #[inline(always)]
    fn elbow_angles(&self, plane: &ArmPlane, sign: f64) -> ElbowAngles {
        let ElbowTriangle {
            a2,
            a3,
            d4,
            pz,
            k4,
            s_k4,
            c_k4,
        } = *self;
        let ArmPlane {
            k2,
            phi2,
            s_phi2,
            c_phi2,
            ..
        } = *plane;
        let t2 = phi2 + sign * k4;
        let (s2, c2) = (
            s_phi2 * c_k4 + sign * (c_phi2 * s_k4),
            c_phi2 * c_k4 - sign * (s_phi2 * s_k4),
        );
        let k5 = c2 * k2 + s2 * pz - a2; // eqn 57
        let k6 = c2 * pz - s2 * k2; // eqn 58 corrected
        // Eqn 56, θ3 = β − atan2(k5, k6) with β = atan2(a3, d4), as one angle: the
        // difference's sine and cosine are (a3·k6 − d4·k5, d4·k6 + a3·k5) / (ρ·|k5, k6|).
        let (y3, x3) = (a3 * k6 - d4 * k5, d4 * k6 + a3 * k5);
        ElbowAngles { t2, s2, c2, y3, x3 }
    }
}

/// One configuration's θ1–θ3 and the sines and cosines the RU and FJU take, from its
/// shoulder, its elbow and θ3 = atan2(y3, x3).
#[inline(always)]
fn configuration(plane: &ArmPlane, elbow: &ElbowAngles, t3: f64) -> ([f64; 3], ArmTrig) {
    let ElbowAngles { t2, s2, c2, y3, x3 } = *elbow;
    let (s3, c3) = unit_or(y3, x3, (y3 * y3 + x3 * x3).sqrt(), t3);
    let trig = ArmTrig {
        s1: plane.s1,
        c1: plane.c1,
        s23: s2 * c3 + c2 * s3,
        c23: c2 * c3 - s2 * s3,
    };
    ([plane.w1, wrap_pi(t2), wrap_pi(t3)], trig)
}

/// θ1–θ3 and the sines and cosines of the four configurations, in candidate order (right
/// above, right below, left above, left below), from the two shoulders' planes: eqn 51
/// (+k4) and eqn 55 (−k4) of each. The same doubles four lanes at a time in AVX registers
/// where the CPU has them ([`avx::configurations`]), else the four written out.
#[inline(always)]
fn four_configurations(elbow: &ElbowTriangle, right: &ArmPlane, left: &ArmPlane) -> ([[f64; 3]; 4], [ArmTrig; 4]) {
    #[cfg(target_arch = "x86_64")]
    if crate::fastmath::avx::available() {
        // SAFETY: the CPU has AVX (just tested).
        if let Some(four) = unsafe { avx::configurations(elbow, right, left) } {
            return four;
        }
    }
    scalar_configurations(elbow, right, left)
}

/// [`four_configurations`] one configuration at a time.
#[inline(always)]
fn scalar_configurations(elbow: &ElbowTriangle, right: &ArmPlane, left: &ArmPlane) -> ([[f64; 3]; 4], [ArmTrig; 4]) {
    // Two shoulders × two elbows written out through always-inlined helpers: as loops
    // filling slots, the compiler kept the candidates in selects and stack spills
    // (~200 instructions a sample more). The four θ3 go through atan2 side by side.
    let elbows = [
        elbow.elbow_angles(right, 1.0),
        elbow.elbow_angles(right, -1.0),
        elbow.elbow_angles(left, 1.0),
        elbow.elbow_angles(left, -1.0),
    ];
    let [t3_r51, t3_r55, t3_l51, t3_l55] = atan2_each(elbows.map(|e| (e.y3, e.x3)));
    // Eqn 51 gives k6 ≤ 0: "above" for a right shoulder, "below" for a left one
    // (docs/equations.md §2).
    let (right_51, right_51_trig) = configuration(right, &elbows[0], t3_r51);
    let (right_55, right_55_trig) = configuration(right, &elbows[1], t3_r55);
    let (left_51, left_51_trig) = configuration(left, &elbows[2], t3_l51);
    let (left_55, left_55_trig) = configuration(left, &elbows[3], t3_l55);
    (
        [right_51, right_55, left_55, left_51],
        [right_51_trig, right_55_trig, left_55_trig, left_51_trig],
    )
}

/// The IJU: all four (θ1, θ2, θ3) for a wrist centre in the base frame.
///
/// Tolerances: a wrist centre inside the shoulder cylinder by at most `shoulder_m`, or
/// beyond (or inside) the elbow's reach by at most `elbow_m`, is clamped onto the boundary
/// and flagged singular; further out it is [`Unreachable`].
pub fn solve_arm(robot: &Robot, thresholds: &Thresholds, q_m: &Vector3<f64>) -> Result<ArmSolutions, Unreachable> {
    solve_arm_trig(robot, thresholds, q_m).map(|(arms, _)| arms)
}

/// [`solve_arm`], and for each candidate the sines and cosines of θ1 and θ2 + θ3 that the
/// RU and FJU take. They come from the pairs the IJU has (sin and cos of an angle as a
/// normalised pair, and the angle-sum formulas), not from the angles: only the angles the
/// output needs go through atan2, and no angle goes back through sincos.
pub fn solve_arm_trig(
    robot: &Robot,
    thresholds: &Thresholds,
    q_m: &Vector3<f64>,
) -> Result<(ArmSolutions, [ArmTrig; 4]), Unreachable> {
    let (px, py, pz) = (q_m.x, q_m.y, q_m.z);
    let (a2, a3, d3, d4) = (robot.a2_m, robot.a3_m, robot.d3_m, robot.d4_m);
    // Eqn 49 (metres: no overflow to guard against, so no libm `hypot`).
    let k1 = (px * px + py * py).sqrt();
    if d3.abs() - k1 > thresholds.shoulder_m {
        return Err(Unreachable::InsideShoulderCylinder {
            radial_m: k1,
            offset_m: d3.abs(),
        });
    }
    let ratio = if k1 > 0.0 {
        (d3 / k1).clamp(-1.0, 1.0)
    } else if d3 == 0.0 {
        0.0
    } else {
        d3.signum()
    };
    let phi = atan2(py, px);
    let alpha = asin(ratio);
    // Eqn 48 (right) and eqn 50 (left).
    let theta1 = [phi + alpha, phi + PI - alpha];
    // (sin, cos) of φ = atan2(py, px) and of α = asin(ratio) (cos α ≥ 0), and from them
    // of θ1: sin(φ + α), and sin(φ + π − α) = −sin(φ − α); likewise the cosines.
    let (s_phi, c_phi) = unit_or(py, px, k1, phi);
    let (s_alpha, c_alpha) = (ratio, ((1.0 - ratio) * (1.0 + ratio)).max(0.0).sqrt());
    let trig1 = [
        (s_phi * c_alpha + c_phi * s_alpha, c_phi * c_alpha - s_phi * s_alpha),
        (
            -(s_phi * c_alpha - c_phi * s_alpha),
            -(c_phi * c_alpha + s_phi * s_alpha),
        ),
    ];

    // Reach of the elbow: |a2 − ρ| ≤ √k3 ≤ a2 + ρ, ρ = √(a3² + d4²) (eqn 54's |acos arg| ≤ 1).
    let rho = (a3 * a3 + d4 * d4).sqrt();
    let k2_abs = (k1 * k1 - d3 * d3).max(0.0).sqrt();
    let k3 = k2_abs * k2_abs + pz * pz; // eqn 53, the same for both shoulders
    let sqrt_k3 = k3.sqrt();
    if sqrt_k3 > a2 + rho + thresholds.elbow_m {
        return Err(Unreachable::BeyondReach {
            distance_m: sqrt_k3,
            reach_m: a2 + rho,
        });
    }
    if sqrt_k3 < (a2 - rho).abs() - thresholds.elbow_m {
        return Err(Unreachable::InsideFoldedReach {
            distance_m: sqrt_k3,
            reach_m: (a2 - rho).abs(),
        });
    }
    // Eqn 54.
    let arg = if sqrt_k3 > 1e-12 {
        ((a2 * a2 - d4 * d4 - a3 * a3 + k3) / (2.0 * a2 * sqrt_k3)).clamp(-1.0, 1.0)
    } else {
        -1.0
    };
    let k4 = acos(arg);
    // k4 ∈ [0, π]: sin k4 ≥ 0.
    let (s_k4, c_k4) = (((1.0 - arg) * (1.0 + arg)).max(0.0).sqrt(), arg);

    let elbow = ElbowTriangle {
        a2,
        a3,
        d4,
        pz,
        s_k4,
        c_k4,
        k4,
    };
    // The two φ2 go through atan2 side by side.
    let k2_of = |(s1, c1): (f64, f64)| c1 * px + s1 * py; // eqn 52
    let (k2_right, k2_left) = (k2_of(trig1[0]), k2_of(trig1[1]));
    let [phi2_right, phi2_left] = atan2_each([(pz, k2_right), (pz, k2_left)]);
    let right = elbow.plane(theta1[0], trig1[0], k2_right, phi2_right);
    let left = elbow.plane(theta1[1], trig1[1], k2_left, phi2_left);
    let (theta, trig) = four_configurations(&elbow, &right, &left);
    let solution = |shoulder, elbow, theta_rad| ArmSolution {
        shoulder,
        elbow,
        theta_rad,
    };
    let candidates = [
        solution(Shoulder::Right, Elbow::Above, theta[0]),
        solution(Shoulder::Right, Elbow::Below, theta[1]),
        solution(Shoulder::Left, Elbow::Above, theta[2]),
        solution(Shoulder::Left, Elbow::Below, theta[3]),
    ];
    let k6_abs = sqrt_k3 * s_k4;
    debug_assert!(candidates.iter().all(|c| c.theta_rad.iter().all(|t| t.is_finite())));
    let arms = ArmSolutions {
        candidates,
        k2_abs_m: k2_abs,
        k6_abs_m: k6_abs,
        shoulder_singular: k2_abs < thresholds.shoulder_m,
        elbow_singular: k6_abs < thresholds.elbow_m,
    };
    Ok((arms, trig))
}

/// [`four_configurations`] a configuration a lane: the same IEEE operations in the same
/// order as [`ElbowTriangle::elbow_angles`] and [`configuration`] (no FMA), so the same
/// doubles.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx {
    use std::arch::x86_64::*;

    use super::{ArmPlane, ArmTrig, ElbowTriangle, WRAP_BY_COMPARISON_MAX};
    use crate::fastmath::avx::{atan2_lanes, lanes};

    /// [`super::wrap_pi`] of each lane: its formula, and the lane itself where |a| < 3.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) fn wrap_pi_lanes(a: __m256d) -> __m256d {
        use std::f64::consts::PI;
        let c = |v: f64| _mm256_set1_pd(v);
        let x = _mm256_add_pd(a, c(PI));
        let near = _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_andnot_pd(c(-0.0), a), c(WRAP_BY_COMPARISON_MAX));
        let turns = if _mm256_movemask_pd(near) == 0b1111 {
            // `super::turns_of` in every lane: no division.
            let one = c(1.0);
            let at_least = |m: __m256d| _mm256_cmp_pd::<_CMP_GE_OQ>(x, m);
            _mm256_add_pd(
                _mm256_sub_pd(_mm256_and_pd(at_least(c(0.0)), one), one),
                _mm256_and_pd(at_least(c(2.0 * PI)), one),
            )
        } else {
            // floor as `super::floor` gives it: the two differ only at −0, and (a + π)/2π
            // is never −0. A lane within the bound, by the division, gives what
            // `turns_of` gives (its comment says why).
            _mm256_floor_pd(_mm256_div_pd(x, c(2.0 * PI)))
        };
        let w = _mm256_sub_pd(a, _mm256_mul_pd(c(2.0 * PI), turns));
        // `w.min(π)` and minpd agree: minpd gives its second operand when w is NaN.
        let wrapped = _mm256_blendv_pd(
            _mm256_min_pd(w, c(PI)),
            _mm256_add_pd(w, c(2.0 * PI)),
            _mm256_cmp_pd::<_CMP_LE_OQ>(w, c(-PI)),
        );
        let inside = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(c(-0.0), a), c(3.0));
        _mm256_blendv_pd(wrapped, a, inside)
    }

    /// The four configurations in candidate order (lanes: right +k4, right −k4, left −k4,
    /// left +k4), or `None` where a lane's θ3 pair has no direction or atan2 meets a
    /// special case: then the scalar path does all four.
    #[target_feature(enable = "avx")]
    pub(super) fn configurations(
        elbow: &ElbowTriangle,
        right: &ArmPlane,
        left: &ArmPlane,
    ) -> Option<([[f64; 3]; 4], [ArmTrig; 4])> {
        let (add, sub, mul, div) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd, _mm256_div_pd);
        let c = |v: f64| _mm256_set1_pd(v);
        let of = |f: fn(&ArmPlane) -> f64| _mm256_set_pd(f(left), f(left), f(right), f(right));
        let sign = _mm256_set_pd(1.0, -1.0, -1.0, 1.0);
        let (k2, phi2, s_phi2, c_phi2) = (of(|p| p.k2), of(|p| p.phi2), of(|p| p.s_phi2), of(|p| p.c_phi2));
        let (k4, s_k4, c_k4, pz) = (c(elbow.k4), c(elbow.s_k4), c(elbow.c_k4), c(elbow.pz));
        let (a2, a3, d4) = (c(elbow.a2), c(elbow.a3), c(elbow.d4));
        // `elbow_angles`.
        let t2 = add(phi2, mul(sign, k4));
        let s2 = add(mul(s_phi2, c_k4), mul(sign, mul(c_phi2, s_k4)));
        let c2 = sub(mul(c_phi2, c_k4), mul(sign, mul(s_phi2, s_k4)));
        let k5 = sub(add(mul(c2, k2), mul(s2, pz)), a2);
        let k6 = sub(mul(c2, pz), mul(s2, k2));
        let (y3, x3) = (sub(mul(a3, k6), mul(d4, k5)), add(mul(d4, k6), mul(a3, k5)));
        // `configuration`: (s3, c3) the pair normalised where its norm is positive and
        // finite, as `unit_or` takes it.
        let t3 = atan2_lanes(y3, x3);
        let norm = _mm256_sqrt_pd(add(mul(y3, y3), mul(x3, x3)));
        let normal = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(norm, c(0.0)),
            _mm256_cmp_pd::<_CMP_LT_OQ>(norm, c(f64::INFINITY)),
        );
        let special = _mm256_cmp_pd::<_CMP_UNORD_Q>(t3, t3);
        if _mm256_movemask_pd(normal) != 0b1111 || _mm256_movemask_pd(special) != 0 {
            return None;
        }
        let (s3, c3) = (div(y3, norm), div(x3, norm));
        let s23 = lanes(add(mul(s2, c3), mul(c2, s3)));
        let c23 = lanes(sub(mul(c2, c3), mul(s2, s3)));
        let (t2, t3) = (lanes(wrap_pi_lanes(t2)), lanes(wrap_pi_lanes(t3)));
        let planes = [right, right, left, left];
        let mut theta = [[0.0; 3]; 4];
        let mut trig = [ArmTrig {
            s1: 0.0,
            c1: 0.0,
            s23: 0.0,
            c23: 0.0,
        }; 4];
        for k in 0..4 {
            theta[k] = [planes[k].w1, t2[k], t3[k]];
            trig[k] = ArmTrig {
                s1: planes[k].s1,
                c1: planes[k].c1,
                s23: s23[k],
                c23: c23[k],
            };
        }
        Some((theta, trig))
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// The doubles of four configurations, for comparing bit for bit.
    fn bits((theta, trig): ([[f64; 3]; 4], [ArmTrig; 4])) -> [[u64; 7]; 4] {
        std::array::from_fn(|k| {
            let ([a, b, c], t) = (theta[k], trig[k]);
            [a, b, c, t.s1, t.c1, t.s23, t.c23].map(f64::to_bits)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

        /// The four configurations side by side (AVX lanes where the CPU has them) are
        /// each one's doubles alone, for any wrist centre, shoulder angles and arm
        /// lengths; a θ3 pair with no direction (the wrist centre at the elbow's reach
        /// with a2 = ρ) leaves all four to the scalar path.
        #[test]
        fn four_configurations_side_by_side_are_each_alone(
            q in prop::array::uniform3(-2.0..2.0f64),
            theta1 in prop::array::uniform2(-7.0..7.0f64),
            k4 in 0.0..PI,
            a2 in 0.0..1.0f64,
            a3 in -0.2..0.2f64,
            d4 in -0.6..0.6f64,
            degenerate: bool,
        ) {
            let (s_k4, c_k4) = k4.sin_cos();
            let [_, _, pz] = q;
            // a3 = d4 = 0: y3 = x3 = 0, no direction.
            let (a3, d4) = if degenerate { (0.0, 0.0) } else { (a3, d4) };
            let elbow = ElbowTriangle { a2, a3, d4, pz, k4, s_k4, c_k4 };
            let plane = |t1: f64| {
                let sc = t1.sin_cos();
                let k2 = sc.1 * q[0] + sc.0 * q[1];
                elbow.plane(t1, sc, k2, atan2(pz, k2))
            };
            let (right, left) = (plane(theta1[0]), plane(theta1[1]));
            prop_assert_eq!(
                bits(four_configurations(&elbow, &right, &left)),
                bits(scalar_configurations(&elbow, &right, &left))
            );
            #[cfg(target_arch = "x86_64")]
            if crate::fastmath::avx::available() {
                // SAFETY: the CPU has AVX (just tested).
                let lanes = unsafe { avx::configurations(&elbow, &right, &left) };
                prop_assert_eq!(lanes.is_none(), degenerate);
            }
        }
    }
}
