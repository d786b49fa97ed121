//! `ulmd fk θ1,…,θ6`: forward kinematics (eqns 19–33).

use anyhow::Result;

use crate::cli::FkArgs;
use crate::kinematics::{configuration_of, euler_zxz, forward};
use crate::select::fit_to_limits;

pub fn run(args: &FkArgs) -> Result<()> {
    let rig = super::load_rig(&args.rig)?;
    let theta = args.joints.map(f64::to_radians);
    let pose = forward(&rig.robot, rig.tool_length_m, &theta);
    let e = euler_zxz(&pose.rotation).map(f64::to_degrees);
    let c = configuration_of(&rig.robot, &theta);
    let outside: Vec<String> = theta
        .iter()
        .zip(rig.robot.limits_rad)
        .enumerate()
        .filter(|(_, (t, l))| !fit_to_limits(**t, *l, None).1)
        .map(|(k, _)| format!("theta{}", k + 1))
        .collect();
    let r = &pose.rotation;
    let mut s = String::new();
    let v = |p: nalgebra::Vector3<f64>| format!("{:>11.6} {:>11.6} {:>11.6}", p.x, p.y, p.z);
    s += &format!("wrist_m      {}\n", v(pose.wrist_m));
    s += &format!("tool_m       {}\n", v(pose.tool_m));
    s += "rotation     [n s a], base frame\n";
    for i in 0..3 {
        s += &format!(
            "             {:>11.6} {:>11.6} {:>11.6}\n",
            r[(i, 0)],
            r[(i, 1)],
            r[(i, 2)]
        );
    }
    s += &format!(
        "euler_deg    {:>11.4} {:>11.4} {:>11.4}   (phi, gamma, psi: eqn 32, Z-X-Z)\n",
        e[0], e[1], e[2]
    );
    s += &format!("config       {},{},{}\n", c.shoulder, c.elbow, c.wrist);
    s += &format!(
        "limits       {}\n",
        if outside.is_empty() {
            "inside".to_string()
        } else {
            format!("outside: {}", outside.join(", "))
        }
    );
    super::print(s.as_bytes())?;
    Ok(())
}
