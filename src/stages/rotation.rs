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
