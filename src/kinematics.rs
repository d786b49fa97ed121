//! Forward kinematics of the PUMA-like arm (eqns 9–33) in the convention of docs/equations.md §1:
//! the matrices of eqns 11–16 as printed, with d3 = −0.1505 m. Used by the tests (every
//! inverse formula round-trips through here), by `ulmd simulate` and by `ulmd fk`.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Matrix3, Matrix4, Vector3};

use crate::fastmath::{self, atan2};
use crate::rig::Robot;

/// Joint angles θ1…θ6, radians.
pub type Joints = [f64; 6];

/// Shoulder configuration (docs/equations.md §2: right ⇔ k2 = C1·px + S1·py > 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shoulder {
    Right,
    Left,
}

/// Elbow configuration (docs/equations.md §2: above ⇔ k2·k6 < 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Elbow {
    Above,
    Below,
}

/// Wrist configuration (docs/equations.md §3: noflip ⇔ S5 < 0, eqn 59; flip ⇔ S5 > 0, eqn 63).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Wrist {
    NoFlip,
    Flip,
}

macro_rules! label_text {
    ($t:ty { $($v:ident => $s:literal),* }) => {
        impl $t {
            /// The label as it appears in the output.
            pub fn as_str(self) -> &'static str {
                match self { $(<$t>::$v => $s),* }
            }
        }
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }
        impl FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($s => Ok(<$t>::$v),)*
                    _ => Err(format!("expected one of {}, found {s:?}", [$($s),*].join(", "))),
                }
            }
        }
    };
}
label_text!(Shoulder { Right => "right", Left => "left" });
label_text!(Elbow { Above => "above", Below => "below" });
label_text!(Wrist { NoFlip => "noflip", Flip => "flip" });

/// The three labels of one joint solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Configuration {
    pub shoulder: Shoulder,
    pub elbow: Elbow,
    pub wrist: Wrist,
}

impl fmt::Display for Configuration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{},{}", self.shoulder, self.elbow, self.wrist)
    }
}

impl FromStr for Configuration {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        match parts.as_slice() {
            [a, b, c] => Ok(Configuration {
                shoulder: a.parse()?,
                elbow: b.parse()?,
                wrist: c.parse()?,
            }),
            _ => Err(format!(
                "expected shoulder,elbow,wrist (e.g. right,above,noflip), found {s:?}"
            )),
        }
    }
}

/// Eqn 9 with the twist given by its sine and cosine (exact 0/±1 for the PUMA).
fn dh(theta: f64, s_alpha: f64, c_alpha: f64, d: f64, a: f64) -> Matrix4<f64> {
    let (s, c) = theta.sin_cos();
    Matrix4::new(
        c,
        -c_alpha * s,
        s_alpha * s,
        a * c, //
        s,
        c_alpha * c,
        -s_alpha * c,
        a * s, //
        0.0,
        s_alpha,
        c_alpha,
        d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// The six link transforms T_i^{i−1} of eqns 11–16, as printed (twists +90, 0, −90, +90, −90, 0).
pub fn link_transforms(robot: &Robot, theta: &Joints) -> [Matrix4<f64>; 6] {
    [
        dh(theta[0], 1.0, 0.0, 0.0, 0.0),
        dh(theta[1], 0.0, 1.0, 0.0, robot.a2_m),
        dh(theta[2], -1.0, 0.0, robot.d3_m, robot.a3_m),
        dh(theta[3], 1.0, 0.0, robot.d4_m, 0.0),
        dh(theta[4], -1.0, 0.0, 0.0, 0.0),
        dh(theta[5], 0.0, 1.0, 0.0, 0.0),
    ]
}

/// T_6^0 (eqns 10, 19): the product of the six link transforms.
pub fn t06(robot: &Robot, theta: &Joints) -> Matrix4<f64> {
    link_transforms(robot, theta)
        .iter()
        .fold(Matrix4::identity(), |acc, t| acc * t)
}

/// The rotation of T_6^0 (eqn 19) alone, for a twentieth of [`t06`]'s work: the product
/// of [`rotation06_of`] with the sines and cosines of [`fastmath::sin_cos_each`] (within
/// 2 ulp of libm's, which `t06` takes).
pub fn rotation06(theta: &Joints) -> Matrix3<f64> {
    rotation06_of(fastmath::sin_cos_each(*theta))
}

/// Eqn 19's rotation from the joints' (sine, cosine) pairs: the rotation parts of the six
/// link transforms multiplied in [`t06`]'s order with the entries the twists make exactly
/// 0 or ±1 left out (their terms add nothing), so the same as `t06`'s rotation to the bit
/// wherever that is not zero, given the same sines and cosines.
fn rotation06_of(sc: [(f64, f64); 6]) -> Matrix3<f64> {
    // T1 (twist +90°): [[C1, 0, S1], [S1, 0, −C1], [0, 1, 0]].
    let (s1, c1) = sc[0];
    let mut r = [[c1, 0.0, s1], [s1, 0.0, -c1], [0.0, 1.0, 0.0]];
    // Row i of R·T for the twists 0, −90°, +90°, with T's rotation [[C, −S, 0], [S, C, 0],
    // [0, 0, 1]], [[C, 0, −S], [S, 0, C], [0, −1, 0]], [[C, 0, S], [S, 0, −C], [0, 1, 0]].
    let twist_0 = |[a0, a1, a2]: [f64; 3], (s, c): (f64, f64)| [a0 * c + a1 * s, a0 * -s + a1 * c, a2];
    let twist_minus_90 = |[a0, a1, a2]: [f64; 3], (s, c): (f64, f64)| [a0 * c + a1 * s, -a2, a0 * -s + a1 * c];
    let twist_plus_90 = |[a0, a1, a2]: [f64; 3], (s, c): (f64, f64)| [a0 * c + a1 * s, a2, a0 * s + a1 * -c];
    r = r.map(|row| twist_0(row, sc[1]));
    r = r.map(|row| twist_minus_90(row, sc[2]));
    r = r.map(|row| twist_plus_90(row, sc[3]));
    r = r.map(|row| twist_minus_90(row, sc[4]));
    r = r.map(|row| twist_0(row, sc[5]));
    Matrix3::from_fn(|i, j| r[i][j])
}

/// The rotation of T_3^0 (eqn 17), from θ1…θ3.
pub fn r03(theta1: f64, theta23: f64) -> Matrix3<f64> {
    let (s1, c1) = theta1.sin_cos();
    let (s23, c23) = theta23.sin_cos();
    r03_of(s1, c1, s23, c23)
}

/// Eqn 17's rotation from the sines and cosines of θ1 and θ2 + θ3.
pub fn r03_of(s1: f64, c1: f64, s23: f64, c23: f64) -> Matrix3<f64> {
    Matrix3::new(
        c1 * c23,
        -s1,
        -c1 * s23, //
        s1 * c23,
        c1,
        -s1 * s23, //
        s23,
        0.0,
        c23,
    )
}

/// The wrist centre Q (eqns 29–31): X = a2·C2 + a3·C23 − d4·S23, px = C1·X + d3·S1,
/// py = S1·X − d3·C1, pz = a2·S2 + a3·S23 + d4·C23.
pub fn wrist_centre(robot: &Robot, theta1: f64, theta2: f64, theta3: f64) -> Vector3<f64> {
    let (s1, c1) = theta1.sin_cos();
    let (s2, c2) = theta2.sin_cos();
    let (s23, c23) = (theta2 + theta3).sin_cos();
    let x = robot.a2_m * c2 + robot.a3_m * c23 - robot.d4_m * s23;
    Vector3::new(
        c1 * x + robot.d3_m * s1,
        s1 * x - robot.d3_m * c1,
        robot.a2_m * s2 + robot.a3_m * s23 + robot.d4_m * c23,
    )
}

/// What forward kinematics gives for one joint vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Wrist centre Q, base frame, metres.
    pub wrist_m: Vector3<f64>,
    /// Tool point P1 = Q + l_tool · a, base frame, metres.
    pub tool_m: Vector3<f64>,
    /// R_T6 = [n s a] (eqn 19).
    pub rotation: Matrix3<f64>,
}

/// Forward kinematics: joints → wrist centre, tool point and rotation.
pub fn forward(robot: &Robot, tool_length_m: f64, theta: &Joints) -> Pose {
    let t = t06(robot, theta);
    let rotation: Matrix3<f64> = t.fixed_view::<3, 3>(0, 0).into();
    let wrist_m: Vector3<f64> = t.fixed_view::<3, 1>(0, 3).into();
    Pose {
        wrist_m,
        tool_m: wrist_m + rotation.column(2) * tool_length_m,
        rotation,
    }
}

/// Below this |sin γ| the Euler angles of eqn 32 are degenerate: only φ ± ψ is defined,
/// and ψ is set to 0.
pub const EULER_DEGENERATE_SIN: f64 = 1e-9;

/// The Z–X–Z Euler angles (φ, γ, ψ) of eqn 32/33 (with the docs/equations.md §2 correction of the
/// (1,2) entry): R = Rz(φ)·Rx(γ)·Rz(ψ), γ ∈ [0, π].
pub fn euler_zxz(r: &Matrix3<f64>) -> [f64; 3] {
    let (ax, ay, az) = (r[(0, 2)], r[(1, 2)], r[(2, 2)]);
    // sin γ = |(ax, ay)|: the entries of a rotation, at most 1, so no libm `hypot`.
    let s_gamma = (ax * ax + ay * ay).sqrt();
    // The three side by side; φ and ψ are wasted in the rare degenerate case.
    let [phi, gamma, psi] = fastmath::atan2_each([(ax, -ay), (s_gamma, az), (r[(2, 0)], r[(2, 1)])]);
    if s_gamma < EULER_DEGENERATE_SIN {
        // γ ≈ 0: R = Rz(φ + ψ); γ ≈ π: R = Rz(φ − ψ)·Rx(π). Either way n = (Cφ', Sφ', 0).
        return [atan2(r[(1, 0)], r[(0, 0)]), gamma, 0.0];
    }
    [phi, gamma, psi]
}

/// Eqn 32: the rotation of Euler angles (φ, γ, ψ).
pub fn rotation_zxz(angles: [f64; 3]) -> Matrix3<f64> {
    let [phi, gamma, psi] = angles;
    let rz = |t: f64| {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    };
    let (s, c) = gamma.sin_cos();
    rz(phi) * Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c) * rz(psi)
}

/// k2 = C1·px + S1·py for a joint vector: the wrist centre's distance along the arm plane
/// (eqn 52 evaluated from the joints: k2 = a2·C2 + a3·C23 − d4·S23).
pub fn k2_of(robot: &Robot, theta: &Joints) -> f64 {
    robot.a2_m * theta[1].cos() + robot.a3_m * (theta[1] + theta[2]).cos() - robot.d4_m * (theta[1] + theta[2]).sin()
}

/// k6 = a3·S3 + d4·C3 (eqn 58 corrected): the wrist centre's distance from the upper-arm line.
pub fn k6_of(robot: &Robot, theta: &Joints) -> f64 {
    robot.a3_m * theta[2].sin() + robot.d4_m * theta[2].cos()
}

/// The configuration labels of a joint vector, by the definitions of docs/equations.md §2–3. At the
/// boundaries (k2 = 0, k6 = 0, S5 = 0) the label is that of the branch the inverse
/// formulas reach there: right (eqn 48), the eqn 51 branch, noflip (eqn 59).
pub fn configuration_of(robot: &Robot, theta: &Joints) -> Configuration {
    let k2 = k2_of(robot, theta);
    let k6 = k6_of(robot, theta);
    let shoulder = if k2 >= 0.0 { Shoulder::Right } else { Shoulder::Left };
    // Eqn 51 gives k6 ≤ 0: "above" for a right shoulder, "below" for a left one.
    let eqn51 = k6 <= 0.0;
    let elbow = match (shoulder, eqn51) {
        (Shoulder::Right, true) | (Shoulder::Left, false) => Elbow::Above,
        _ => Elbow::Below,
    };
    let wrist = if theta[4].sin() <= 0.0 {
        Wrist::NoFlip
    } else {
        Wrist::Flip
    };
    Configuration { shoulder, elbow, wrist }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;

    fn robot() -> Robot {
        Rig::default().robot
    }

    fn close(a: Vector3<f64>, b: Vector3<f64>, tol: f64) -> bool {
        (a - b).norm() < tol
    }

    #[test]
    fn all_joints_zero_by_hand() {
        // θ = 0: T1 maps z1 → y0 … by hand from eqns 29–31: X = a2 + a3, px = X, py = −d3,
        // pz = d4; the approach vector is a = (0, 0, 1) (eqns 26–28).
        let r = robot();
        let p = forward(&r, 0.1, &[0.0; 6]);
        assert!(close(p.wrist_m, Vector3::new(0.4318 - 0.0191, 0.1505, 0.4331), 1e-12));
        assert!(close(p.rotation.column(2).into(), Vector3::new(0.0, 0.0, 1.0), 1e-12));
        assert!(close(p.tool_m, p.wrist_m + Vector3::new(0.0, 0.0, 0.1), 1e-12));
    }

    #[test]
    fn theta2_ninety_by_hand() {
        // θ2 = 90°: C2 = 0, S2 = 1, C23 = 0, S23 = 1 → X = −d4, pz = a2 + a3.
        let r = robot();
        let p = forward(&r, 0.1, &[0.0, 90f64.to_radians(), 0.0, 0.0, 0.0, 0.0]);
        assert!(close(p.wrist_m, Vector3::new(-0.4331, 0.1505, 0.4318 - 0.0191), 1e-12));
        // a = (−C1·S23·C5, …, C23·C5) = (−1, 0, 0).
        assert!(close(p.rotation.column(2).into(), Vector3::new(-1.0, 0.0, 0.0), 1e-12));
    }

    #[test]
    fn product_of_matrices_matches_closed_forms_of_eqns_20_to_31() {
        let r = robot();
        let mut seed = 7u64;
        for _ in 0..500 {
            let th: Joints = std::array::from_fn(|_| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * std::f64::consts::PI
            });
            let t = t06(&r, &th);
            let q = wrist_centre(&r, th[0], th[1], th[2]);
            assert!(close(t.fixed_view::<3, 1>(0, 3).into(), q, 1e-12));
            let (s1, c1) = th[0].sin_cos();
            let (s23, c23) = (th[1] + th[2]).sin_cos();
            let (s4, c4) = th[3].sin_cos();
            let (s5, c5) = th[4].sin_cos();
            let (s6, c6) = th[5].sin_cos();
            // Eqns 26–28 (a) and 25 (s_z), 22 (n_z) written out from the paper.
            let ax = s5 * s1 * s4 - c1 * c23 * c4 * s5 - c1 * s23 * c5;
            let ay = -s1 * c23 * c4 * s5 - s5 * c1 * s4 - s1 * s23 * c5;
            let az = c23 * c5 - s23 * c4 * s5;
            let sz = -s23 * c4 * c5 * s6 - s23 * s4 * c6 - c23 * s5 * s6;
            let nz = s23 * c4 * c5 * c6 - s23 * s4 * s6 + c23 * s5 * c6;
            assert!((t[(0, 2)] - ax).abs() < 1e-12 && (t[(1, 2)] - ay).abs() < 1e-12 && (t[(2, 2)] - az).abs() < 1e-12);
            assert!((t[(2, 1)] - sz).abs() < 1e-12 && (t[(2, 0)] - nz).abs() < 1e-12);
            // Eqn 17's rotation.
            let t3 = link_transforms(&r, &th)[..3]
                .iter()
                .fold(Matrix4::identity(), |acc, m| acc * m);
            let r3: Matrix3<f64> = t3.fixed_view::<3, 3>(0, 0).into();
            assert!((r3 - r03(th[0], th[1] + th[2])).norm() < 1e-12);
        }
    }

    #[test]
    fn the_closed_form_rotation_is_t06s_to_the_bit() {
        // rotation06_of leaves out the terms the twists make zero: wherever t06's entry is not
        // zero it must be the same double; where it is zero, zero (of either sign).
        let r = robot();
        let mut seed = 99u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 4.0 * std::f64::consts::PI
        };
        let special = [0.0, -0.0, std::f64::consts::FRAC_PI_2, -std::f64::consts::PI, 1e-300];
        for n in 0..5000 {
            let th: Joints = std::array::from_fn(|k| {
                if n % 5 == 0 {
                    special[(n / 5 + k) % special.len()]
                } else {
                    next()
                }
            });
            let t = t06(&r, &th);
            let closed_form = rotation06_of(th.map(f64::sin_cos));
            for i in 0..3 {
                for j in 0..3 {
                    let want = t[(i, j)];
                    if want != 0.0 {
                        assert_eq!(closed_form[(i, j)].to_bits(), want.to_bits(), "{th:?} ({i},{j})");
                    } else {
                        assert_eq!(closed_form[(i, j)], 0.0, "{th:?} ({i},{j})");
                    }
                }
            }
            // With our own sines (2 ulp of libm's at most), the same to rounding.
            let fast = rotation06(&th);
            assert!((fast - t.fixed_view::<3, 3>(0, 0)).amax() < 1e-15, "{th:?}");
            // And it is a rotation whose Euler angles give it back (eqn 32).
            let back = rotation_zxz(euler_zxz(&fast));
            assert!((back - fast).norm() < 1e-9, "{th:?}");
        }
    }

    #[test]
    fn figure_18_wrist_point_is_reached_by_the_papers_joints() {
        // Figure 18: joints (−176.16, −86.60, 14.80)° give the selected wrist point
        // (−420, −180, −277) mm. The printed values are rounded to 0.01° and 1 mm.
        let r = robot();
        let q = wrist_centre(
            &r,
            (-176.16f64).to_radians(),
            (-86.60f64).to_radians(),
            14.80f64.to_radians(),
        );
        assert!(close(q, Vector3::new(-0.420, -0.180, -0.277), 0.002), "{q}");
    }

    #[test]
    fn euler_angles_round_trip() {
        for &angles in &[[0.3, 0.7, -1.2], [-2.0, 2.9, 0.4], [1.0, 0.01, 2.0]] {
            let back = euler_zxz(&rotation_zxz(angles));
            for k in 0..3 {
                assert!((back[k] - angles[k]).abs() < 1e-9, "{angles:?} → {back:?}");
            }
        }
        // Degenerate γ = 0: only φ + ψ is defined.
        let back = euler_zxz(&rotation_zxz([0.5, 0.0, 0.25]));
        assert!((back[0] - 0.75).abs() < 1e-12 && back[2] == 0.0);
    }

    #[test]
    fn eqn_33_matches_the_product_of_eqn_32_with_the_errata_entry() {
        let [phi, gamma, psi] = [0.4f64, 1.1, -0.7];
        let r = rotation_zxz([phi, gamma, psi]);
        let (sf, cf) = phi.sin_cos();
        let (sg, cg) = gamma.sin_cos();
        let (sp, cp) = psi.sin_cos();
        // The corrected (1,2) entry: −Cφ·Sψ − Sφ·Cγ·Cψ.
        assert!((r[(0, 1)] - (-cf * sp - sf * cg * cp)).abs() < 1e-12);
        assert!((r[(0, 0)] - (cf * cp - sf * cg * sp)).abs() < 1e-12);
        assert!((r[(2, 1)] - sg * cp).abs() < 1e-12);
        assert!((r[(1, 2)] - (-cf * sg)).abs() < 1e-12);
    }
}
