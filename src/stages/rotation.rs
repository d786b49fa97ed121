//! Stage 4, the Rotational Unit (RU, paper §7 and §9.2), as corrected by docs/equations.md §2: the
//! frozen-wrist point P2 (eqn 83), the rotation R(r, γ) taking P̄2 onto P̄1 (eqns 79, 84–91
//! with r = P̄2 × P̄1 and γ = atan2(|P̄1 × P̄2|, P̄1 · P̄2)), and R_T6 = R(r, γ) · R_T3 (eqn 92
//! corrected). The FJU needs only its s and a columns; the whole matrix is kept.

use nalgebra::{Matrix3, Vector3};

use crate::kinematics::r03_of;
use crate::stages::arm::{ArmSolution, ArmTrig};

/// Below this |P̄1| (metres) the tool point gives no direction.
pub const MIN_TOOL_OFFSET_M: f64 = 1e-6;

/// The RU's output for one arm configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orientation {
    /// R_T6 = R(r, γ) · R_T3.
    pub rotation: Matrix3<f64>,
    /// |P̄1 × P̄2| and P̄1 · P̄2: γ's sine and cosine, both times |P̄1|·|P̄2| (what eqns 89–90
    /// give; the RU needs γ only as this pair).
    pub gamma_sin_cos_m2: (f64, f64),
    /// |P̄1| = |P1 − Q|, metres (the tool length, if the two fixes agree).
    pub tool_offset_m: f64,
}

impl Orientation {
    /// The angle between P̄1 and P̄2, radians, in [0, π] (= |θ5|).
    pub fn gamma_rad(&self) -> f64 {
        let (s, c) = self.gamma_sin_cos_m2;
        s.atan2(c)
    }
}

/// Eqn 79: rotation by `gamma` about the unit axis `r`.
pub fn axis_angle(r: &Vector3<f64>, gamma: f64) -> Matrix3<f64> {
    let (s, c) = gamma.sin_cos();
    axis_angle_sin_cos(r, s, c)
}

/// Eqn 79 with the angle given by its sine and cosine.
pub fn axis_angle_sin_cos(r: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let v = 1.0 - c;
    let (x, y, z) = (r.x, r.y, r.z);
    Matrix3::new(
        x * x * v + c,
        x * y * v - z * s,
        x * z * v + y * s, //
        x * y * v + z * s,
        y * y * v + c,
        y * z * v - x * s, //
        x * z * v - y * s,
        y * z * v + x * s,
        z * z * v + c,
    )
}

/// The RU for one arm configuration: `None` when P1 coincides with Q.
pub fn orient(arm: &ArmSolution, tool_length_m: f64, q_m: &Vector3<f64>, p1_m: &Vector3<f64>) -> Option<Orientation> {
    orient_with(&ArmTrig::of(arm), tool_length_m, q_m, p1_m)
}

/// [`orient`] from the configuration's sines and cosines.
pub fn orient_with(trig: &ArmTrig, tool_length_m: f64, q_m: &Vector3<f64>, p1_m: &Vector3<f64>) -> Option<Orientation> {
    let r3 = r03_of(trig.s1, trig.c1, trig.s23, trig.c23);
    // Eqns 80–83 with θ4 = θ5 = θ6 = 0: the frozen approach vector is R_T3's third column.
    let a_frozen: Vector3<f64> = r3.column(2).into();
    let p2_m = q_m + a_frozen * tool_length_m;
    // Eqns 84–85.
    let p1_bar = p1_m - q_m;
    let p2_bar = p2_m - q_m;
    let tool_offset_m = p1_bar.norm();
    if tool_offset_m < MIN_TOOL_OFFSET_M {
        return None;
    }
    // Eqns 86–88 corrected: r = P̄2 × P̄1, so that R(r, γ) takes P̄2 onto P̄1.
    let big_r = p2_bar.cross(&p1_bar);
    let r_norm = big_r.norm();
    // Eqns 89–90 corrected: γ from both sine and cosine, so γ may exceed 90°. Only its
    // sine and cosine are needed: the pair normalised, no atan2 and back.
    let dot = p1_bar.dot(&p2_bar);
    let gamma_below_right_angle = dot > 0.0 || (dot == 0.0 && r_norm == 0.0 && dot.is_sign_positive());
    let rotation_change = if r_norm > 1e-12 * tool_offset_m * tool_length_m {
        let n = (r_norm * r_norm + dot * dot).sqrt();
        axis_angle_sin_cos(&(big_r / r_norm), r_norm / n, dot / n)
    } else if gamma_below_right_angle {
        Matrix3::identity()
    } else {
        // P̄1 opposite P̄2: any axis ⊥ P̄2 will do; take the frozen slide vector.
        axis_angle(&r3.column(1).into(), std::f64::consts::PI)
    };
    Some(Orientation {
        // Eqn 92 corrected: the base-frame rotation pre-multiplies.
        rotation: rotation_change * r3,
        gamma_sin_cos_m2: (r_norm, dot),
        tool_offset_m,
    })
}

/// [`orient_with`] for the four arm configurations, into `out`: the same doubles. Four at
/// a time in AVX registers where the CPU has them (one configuration a lane); a lane
/// whose P̄2 lies along P̄1 (no axis) or that meets a non-finite value is done alone.
pub fn orient_each(
    trig: &[ArmTrig; 4],
    tool_length_m: f64,
    q_m: &Vector3<f64>,
    p1_m: &Vector3<f64>,
    out: &mut [Option<Orientation>; 4],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::fastmath::avx::available() {
        // SAFETY: the CPU has AVX (just tested).
        let alone = unsafe { avx::orient_x4(trig, tool_length_m, q_m, p1_m, out) };
        for k in (0..4).filter(|k| alone & 1 << k != 0) {
            out[k] = orient_with(&trig[k], tool_length_m, q_m, p1_m);
        }
        return;
    }
    for (o, t) in out.iter_mut().zip(trig) {
        *o = orient_with(t, tool_length_m, q_m, p1_m);
    }
}

/// [`orient_with`]'s common case four lanes at a time: the same IEEE operations in the
/// same order as it and nalgebra's (no FMA), so the same doubles.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use nalgebra::{Matrix3, Vector3};

    use super::{MIN_TOOL_OFFSET_M, Orientation};
    use crate::fastmath::avx::lanes;
    use crate::stages::arm::ArmTrig;

    /// The configurations whose rotation has an axis into `out`; returns the lanes (bit k:
    /// configuration k) left for [`super::orient_with`].
    #[target_feature(enable = "avx")]
    pub(super) fn orient_x4(
        trig: &[ArmTrig; 4],
        tool_length_m: f64,
        q_m: &Vector3<f64>,
        p1_m: &Vector3<f64>,
        out: &mut [Option<Orientation>; 4],
    ) -> u8 {
        // What the four share: P̄1 and its length.
        let p1_bar = p1_m - q_m;
        let tool_offset_m = p1_bar.norm();
        // Short of the minimum, or not finite (NaN included): all four alone.
        if !(MIN_TOOL_OFFSET_M..f64::INFINITY).contains(&tool_offset_m) {
            return 0b1111;
        }
        let c = |v: f64| _mm256_set1_pd(v);
        let of = |f: fn(&ArmTrig) -> f64| _mm256_set_pd(f(&trig[3]), f(&trig[2]), f(&trig[1]), f(&trig[0]));
        let (s1, c1, s23, c23) = (of(|t| t.s1), of(|t| t.c1), of(|t| t.s23), of(|t| t.c23));
        let neg = |v: __m256d| _mm256_xor_pd(v, c(-0.0));
        let (add, sub, mul, div) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd, _mm256_div_pd);
        // R_T3 (`r03_of`) by rows.
        let r3 = [
            [mul(c1, c23), neg(s1), mul(neg(c1), s23)],
            [mul(s1, c23), c1, mul(neg(s1), s23)],
            [s23, c(0.0), c23],
        ];
        // P2 = Q + a·L, P̄2 = P2 − Q.
        let (q, l) = ([c(q_m.x), c(q_m.y), c(q_m.z)], c(tool_length_m));
        let mut p2_bar = [c(0.0); 3];
        for i in 0..3 {
            p2_bar[i] = sub(add(q[i], mul(r3[i][2], l)), q[i]);
        }
        let p1 = [c(p1_bar.x), c(p1_bar.y), c(p1_bar.z)];
        // r = P̄2 × P̄1, |r|, P̄1 · P̄2 (nalgebra's cross, norm and dot).
        let r = [
            sub(mul(p2_bar[1], p1[2]), mul(p2_bar[2], p1[1])),
            sub(mul(p2_bar[2], p1[0]), mul(p2_bar[0], p1[2])),
            sub(mul(p2_bar[0], p1[1]), mul(p2_bar[1], p1[0])),
        ];
        let r_norm = _mm256_sqrt_pd(add(add(mul(r[0], r[0]), mul(r[1], r[1])), mul(r[2], r[2])));
        let dot = add(add(mul(p1[0], p2_bar[0]), mul(p1[1], p2_bar[1])), mul(p1[2], p2_bar[2]));
        // The axis exists (ordered: NaN takes the lane alone, as does any non-finite dot).
        let threshold = c(1e-12 * tool_offset_m * tool_length_m);
        let finite = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(c(-0.0), dot), c(f64::INFINITY));
        let axis = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(r_norm, threshold), finite);
        let alone = !(_mm256_movemask_pd(axis) as u8) & 0b1111;
        if alone == 0b1111 {
            return alone;
        }
        // Eqn 79 for the unit axis r/|r| and (s, c) = (|r|, dot)/n.
        let n = _mm256_sqrt_pd(add(mul(r_norm, r_norm), mul(dot, dot)));
        let (x, y, z) = (div(r[0], r_norm), div(r[1], r_norm), div(r[2], r_norm));
        let (s, cos) = (div(r_norm, n), div(dot, n));
        let v = sub(c(1.0), cos);
        let change = [
            [
                add(mul(mul(x, x), v), cos),
                sub(mul(mul(x, y), v), mul(z, s)),
                add(mul(mul(x, z), v), mul(y, s)),
            ],
            [
                add(mul(mul(x, y), v), mul(z, s)),
                add(mul(mul(y, y), v), cos),
                sub(mul(mul(y, z), v), mul(x, s)),
            ],
            [
                sub(mul(mul(x, z), v), mul(y, s)),
                add(mul(mul(y, z), v), mul(x, s)),
                add(mul(mul(z, z), v), cos),
            ],
        ];
        // R_T6 = change · R_T3, each entry's products summed in nalgebra's order; stored
        // by columns, as a Matrix3 is. (Loops, not `map`: into an AVX function that was
        // not inlined.)
        let mut rotation = [[0.0; 4]; 9];
        for j in 0..3 {
            for i in 0..3 {
                rotation[3 * j + i] = lanes(add(
                    add(mul(change[i][0], r3[0][j]), mul(change[i][1], r3[1][j])),
                    mul(change[i][2], r3[2][j]),
                ));
            }
        }
        let (r_norm, dot) = (lanes(r_norm), lanes(dot));
        for (k, o) in out.iter_mut().enumerate() {
            if alone & 1 << k == 0 {
                let mut m = [0.0; 9];
                for e in 0..9 {
                    m[e] = rotation[e][k];
                }
                *o = Some(Orientation {
                    rotation: Matrix3::from_column_slice(&m),
                    gamma_sin_cos_m2: (r_norm[k], dot[k]),
                    tool_offset_m,
                });
            }
        }
        alone
    }
}
