//! Stage 5, the Final Joint calculations Unit (FJU, paper §6.3.2 and §9.2): θ4–θ6 from
//! θ1–θ3 and the s and a columns of R_T6 (eqns 59–74), both wrist configurations.

use nalgebra::Matrix3;

use crate::fastmath::{atan2, atan2_each};
use crate::kinematics::Wrist;
use crate::stages::arm::{ArmSolution, ArmTrig, wrap_pi};

/// θ4–θ6 of one wrist configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristSolution {
    pub wrist: Wrist,
    /// θ4, θ5, θ6, radians, each in (−π, π].
    pub theta_rad: [f64; 3],
    /// S5 = k10 (eqn 65).
    pub s5: f64,
}

/// The approach and slide vectors expressed as the eqns 60–62 and 70–73 combinations.
struct Frame3 {
    k7: f64,
    k9: f64,
    k11: f64,
    k15: f64,
    k16: f64,
    k17: f64,
}

fn frame3(trig: &ArmTrig, r: &Matrix3<f64>) -> Frame3 {
    let ArmTrig { s1, c1, s23, c23 } = *trig;
    let (sx, sy, sz) = (r[(0, 1)], r[(1, 1)], r[(2, 1)]);
    let (ax, ay, az) = (r[(0, 2)], r[(1, 2)], r[(2, 2)]);
    let k7 = c1 * ay - s1 * ax; // eqn 60
    let k8 = c1 * ax + s1 * ay; // eqn 61
    let k9 = c23 * k8 + s23 * az; // eqn 62
    let k11 = -s23 * k8 + c23 * az; // eqn 66
    let k14 = c1 * sx + s1 * sy; // eqn 70
    let k15 = s1 * sx - c1 * sy; // eqn 71
    let k16 = -s23 * k14 + c23 * sz; // eqn 72
    let k17 = c23 * k14 + s23 * sz; // eqn 73
    Frame3 {
        k7,
        k9,
        k11,
        k15,
        k16,
        k17,
    }
}

fn with_theta4(f: &Frame3, theta4: f64, wrist: Wrist) -> WristSolution {
    let (s4, c4) = theta4.sin_cos();
    let [theta5_of, theta6_of] = eqns_64_to_74(f, s4, c4);
    let [theta5, theta6] = atan2_each([theta5_of, theta6_of]);
    solution(wrist, [theta4, theta5, theta6], theta5_of.0)
}

/// Eqns 64–74 for a θ4 of sine and cosine `s4`, `c4`: the pairs (k10, k11) whose atan2
/// is θ5 (eqn 64, k10 = S5 by eqn 65) and (k12, k13) whose atan2 is θ6 (eqn 67).
fn eqns_64_to_74(f: &Frame3, s4: f64, c4: f64) -> [(f64, f64); 2] {
    let k10 = -c4 * f.k9 - s4 * f.k7; // eqn 65
    let k18 = c4 * f.k17 - s4 * f.k15; // eqn 74
    let k12 = -f.k11 * k18 - k10 * f.k16; // eqn 68
    let k13 = -s4 * f.k17 - c4 * f.k15; // eqn 69
    [(k10, f.k11), (k12, k13)]
}

/// θ4–θ6, each wrapped into (−π, π], and S5.
fn solution(wrist: Wrist, [theta4, theta5, theta6]: [f64; 3], s5: f64) -> WristSolution {
    WristSolution {
        wrist,
        theta_rad: [wrap_pi(theta4), wrap_pi(theta5), wrap_pi(theta6)],
        s5,
    }
}

/// The FJU: `[noflip, flip]` for one arm configuration and the RU's rotation.
/// Noflip is eqn 59 (S5 ≤ 0), flip eqn 63 (S5 ≥ 0): (θ4 + 180°, −θ5, θ6 + 180°).
pub fn solve_wrist(arm: &ArmSolution, rotation: &Matrix3<f64>) -> [WristSolution; 2] {
    solve_wrist_with(&ArmTrig::of(arm), rotation)
}

/// [`solve_wrist`] from the configuration's sines and cosines (the RU's).
pub fn solve_wrist_with(trig: &ArmTrig, rotation: &Matrix3<f64>) -> [WristSolution; 2] {
    let (pairs, s5) = angle_pairs(trig, rotation);
    both_wrists(atan2_each(pairs), s5)
}

/// [`solve_wrist_with`] for the four arm configurations at once (`None` where the RU gave
/// no rotation), into `out`: the same doubles as one at a time, four configurations in the
/// lanes of AVX registers where the CPU has them (a lane whose θ4 is undefined or that meets
/// a special case of atan2 done alone), else their twelve atan2 side by side.
pub fn solve_wrists_with(
    trig: &[ArmTrig; 4],
    rotations: [Option<&Matrix3<f64>>; 4],
    out: &mut [Option<[WristSolution; 2]>; 4],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::fastmath::avx::available() {
        // SAFETY: the CPU has AVX (just tested).
        let alone = unsafe { avx::wrists_x4(trig, rotations, out) };
        for k in (0..4).filter(|k| alone & 1 << k != 0) {
            out[k] = rotations[k].map(|r| solve_wrist_with(&trig[k], r));
        }
        return;
    }
    // A configuration without a rotation takes atan2(0, 1) = 0, never used.
    let mut pairs = [(0.0, 1.0); 12];
    let mut s5 = [0.0; 4];
    for k in 0..4 {
        if let Some(r) = rotations[k] {
            let (p, s) = angle_pairs(&trig[k], r);
            pairs[3 * k..3 * k + 3].copy_from_slice(&p);
            s5[k] = s;
        }
    }
    let angles = atan2_each(pairs);
    for k in 0..4 {
        out[k] = rotations[k].map(|_| both_wrists([angles[3 * k], angles[3 * k + 1], angles[3 * k + 2]], s5[k]));
    }
}

/// The pairs whose atan2 are the noflip wrist's θ4, θ5 and θ6 (eqns 59, 64 and 67), and
/// its S5 (eqn 65).
#[inline(always)]
fn angle_pairs(trig: &ArmTrig, rotation: &Matrix3<f64>) -> ([(f64, f64); 3], f64) {
    let f = frame3(trig, rotation);
    let r2 = f.k7 * f.k7 + f.k9 * f.k9;
    if r2 > 0.0 {
        // θ4's sine and cosine are (k7, k9)/r, r = |(k7, k9)| (eqn 59). An atan2 takes its
        // pair at any positive scale, so θ6's pair is eqns 68, 69 and 74 times r, which
        // needs neither r nor a division: the three atan2 depend on nothing but the frame
        // and go side by side. k10 = −(C4·k9 + S4·k7) = −r (eqn 65).
        let k10 = -r2.sqrt();
        let k18_r = f.k9 * f.k17 - f.k7 * f.k15; // eqn 74 · r
        let k12_r = -f.k11 * k18_r + r2 * f.k16; // eqn 68 · r (k10·r = −r²)
        let k13_r = -f.k7 * f.k17 - f.k9 * f.k15; // eqn 69 · r
        return ([(f.k7, f.k9), (k10, f.k11), (k12_r, k13_r)], k10);
    }
    // θ4 undefined (k7 = k9 = 0, or NaN): atan2's own answer for it.
    let (s4, c4) = atan2(f.k7, f.k9).sin_cos();
    let [theta5_of, theta6_of] = eqns_64_to_74(&f, s4, c4);
    ([(f.k7, f.k9), theta5_of, theta6_of], theta5_of.0)
}

/// `[noflip, flip]` from the noflip wrist's angles and S5.
#[inline(always)]
fn both_wrists(angles: [f64; 3], s5: f64) -> [WristSolution; 2] {
    let noflip = solution(Wrist::NoFlip, angles, s5);
    // Eqn 63 negates k7 and k9, so S4, C4, k10 (S5), k12 and k13 all change sign: the
    // flip is (θ4 + π, −θ5, θ6 + π), not a second solve.
    let [t4, t5, t6] = noflip.theta_rad;
    let flip = WristSolution {
        wrist: Wrist::Flip,
        theta_rad: [
            wrap_pi(t4 + std::f64::consts::PI),
            wrap_pi(-t5),
            wrap_pi(t6 + std::f64::consts::PI),
        ],
        s5: -noflip.s5,
    };
    [noflip, flip]
}

/// The FJU with θ4 held (inside the wrist threshold, docs/design.md §3): θ5 and θ6 from eqns
/// 64–74 with the given θ4, and its flip (θ4 + 180°). Labels follow the sign of S5; at
/// S5 = 0 the held value is labelled noflip.
pub fn solve_wrist_held(arm: &ArmSolution, rotation: &Matrix3<f64>, theta4_rad: f64) -> [WristSolution; 2] {
    let f = frame3(&ArmTrig::of(arm), rotation);
    [theta4_rad, theta4_rad + std::f64::consts::PI].map(|t4| {
        let mut w = with_theta4(&f, t4, Wrist::NoFlip);
        if w.s5 > 0.0 || (w.s5 == 0.0 && t4 != theta4_rad) {
            w.wrist = Wrist::Flip;
        }
        w
    })
}

/// [`solve_wrist_with`]'s common case for four configurations, a lane each: the same IEEE
/// operations in the same order (no FMA), so the same doubles.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use nalgebra::Matrix3;

    use super::WristSolution;
    use crate::fastmath::avx::{atan2_lanes, lanes};
    use crate::kinematics::Wrist;
    use crate::stages::arm::ArmTrig;
    use crate::stages::arm::avx::wrap_pi_lanes;

    /// The configurations with a rotation into `out` (`None` for those without); returns
    /// the lanes (bit k: configuration k) left for [`super::solve_wrist_with`].
    #[target_feature(enable = "avx")]
    pub(super) fn wrists_x4(
        trig: &[ArmTrig; 4],
        rotations: [Option<&Matrix3<f64>>; 4],
        out: &mut [Option<[WristSolution; 2]>; 4],
    ) -> u8 {
        use std::f64::consts::PI;
        let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
        let c = |v: f64| _mm256_set1_pd(v);
        let neg = |v: __m256d| _mm256_xor_pd(v, c(-0.0));
        let identity = Matrix3::identity();
        let r = [
            rotations[0].unwrap_or(&identity),
            rotations[1].unwrap_or(&identity),
            rotations[2].unwrap_or(&identity),
            rotations[3].unwrap_or(&identity),
        ];
        let entry = |i: usize, j: usize| _mm256_set_pd(r[3][(i, j)], r[2][(i, j)], r[1][(i, j)], r[0][(i, j)]);
        let of = |f: fn(&ArmTrig) -> f64| _mm256_set_pd(f(&trig[3]), f(&trig[2]), f(&trig[1]), f(&trig[0]));
        let (s1, c1, s23, c23) = (of(|t| t.s1), of(|t| t.c1), of(|t| t.s23), of(|t| t.c23));
        let (sx, sy, sz) = (entry(0, 1), entry(1, 1), entry(2, 1));
        let (ax, ay, az) = (entry(0, 2), entry(1, 2), entry(2, 2));
        // Eqns 60–62 and 66, 70–73 (`frame3`).
        let k7 = sub(mul(c1, ay), mul(s1, ax));
        let k8 = add(mul(c1, ax), mul(s1, ay));
        let k9 = add(mul(c23, k8), mul(s23, az));
        let k11 = add(mul(neg(s23), k8), mul(c23, az));
        let k14 = add(mul(c1, sx), mul(s1, sy));
        let k15 = sub(mul(s1, sx), mul(c1, sy));
        let k16 = add(mul(neg(s23), k14), mul(c23, sz));
        let k17 = add(mul(c23, k14), mul(s23, sz));
        // θ6's pair times r = |(k7, k9)|, and k10 = −r (as `angle_pairs`); a lane where
        // k7 = k9 = 0 (or NaN) goes alone.
        let r2 = add(mul(k7, k7), mul(k9, k9));
        let defined = _mm256_cmp_pd::<_CMP_GT_OQ>(r2, c(0.0));
        let k10 = neg(_mm256_sqrt_pd(r2));
        let k18 = sub(mul(k9, k17), mul(k7, k15));
        let k12 = add(mul(neg(k11), k18), mul(r2, k16));
        let k13 = sub(mul(neg(k7), k17), mul(k9, k15));
        let (t4, t5, t6) = (atan2_lanes(k7, k9), atan2_lanes(k10, k11), atan2_lanes(k12, k13));
        // A special case of atan2 (NaN here) goes alone.
        let nan = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_UNORD_Q>(t4, t5),
            _mm256_cmp_pd::<_CMP_UNORD_Q>(t6, t6),
        );
        let alone = (!(_mm256_movemask_pd(defined) as u8) | _mm256_movemask_pd(nan) as u8) & 0b1111;
        // The noflip wrist, and the flip: (θ4 + π, −θ5, θ6 + π), −S5 (`both_wrists`).
        let noflip = [wrap_pi_lanes(t4), wrap_pi_lanes(t5), wrap_pi_lanes(t6)];
        let flip = [
            wrap_pi_lanes(add(noflip[0], c(PI))),
            wrap_pi_lanes(neg(noflip[1])),
            wrap_pi_lanes(add(noflip[2], c(PI))),
        ];
        // Written out, not with `map`: into an AVX function that was not inlined.
        let (n4, n5, n6) = (lanes(noflip[0]), lanes(noflip[1]), lanes(noflip[2]));
        let (f4, f5, f6, s5) = (lanes(flip[0]), lanes(flip[1]), lanes(flip[2]), lanes(k10));
        for k in 0..4 {
            if alone & 1 << k == 0 {
                out[k] = rotations[k].map(|_| {
                    [
                        WristSolution {
                            wrist: Wrist::NoFlip,
                            theta_rad: [n4[k], n5[k], n6[k]],
                            s5: s5[k],
                        },
                        WristSolution {
                            wrist: Wrist::Flip,
                            theta_rad: [f4[k], f5[k], f6[k]],
                            s5: -s5[k],
                        },
                    ]
                });
            }
        }
        // Only the configurations with a rotation need doing alone.
        let mut with = 0;
        for (k, r) in rotations.iter().enumerate() {
            with |= u8::from(r.is_some()) << k;
        }
        alone & with
    }
}
