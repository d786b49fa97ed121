//! # ulmd — ultrasonic location measurement for a PUMA 560
//!
//! A batch processor for the logs of the rig of Zalzala & Morris, *Ultrasonic Location
//! Measurement for Fast Robot Control: A Transputer-Based Environment*: 16 time-of-flight
//! counts per sample (8 receivers at the corners of a box × a wrist and a tool transmitter
//! array) in; the wrist centre Q, the tool point P1, the orientation, the joints θ1…θ6
//! and their configuration labels out.
//!
//! The pipeline is the paper's five units (§9), each in its own module under [`stages`]:
//! MU ([`stages::measure`]) → AU ([`stages::average`]) → IJU ([`stages::arm`]) →
//! RU ([`stages::rotation`]) → FJU ([`stages::wrist`]), then the one sequential step,
//! [`select`]. [`kinematics`] is the forward model every inverse formula is tested against.
//! Equations follow `docs/equations.md` where the printed paper is wrong.
//!
//! ```
//! use ulmd::kinematics::forward;
//! use ulmd::pipeline::{Exec, process_log};
//! use ulmd::rig::Rig;
//! use ulmd::select::{Start, Tracker};
//! use ulmd::sensor::{Counts, count_for_range};
//! use ulmd::stages::Sample;
//!
//! // A pose (radians), its wrist and tool points, and the counts the rig would record.
//! let rig = Rig::default();
//! let joints = [0.3, 0.6, -2.4, 0.5, -0.8, 0.2];
//! let pose = forward(&rig.robot, rig.tool_length_m, &joints);
//! let counts = |p: nalgebra::Vector3<f64>| {
//!     Counts(rig.geometry.positions_m.map(|r| {
//!         count_for_range(&rig.sensor, 20.0, (p + rig.base_origin_m - r).norm()).round() as u32
//!     }))
//! };
//! let sample = Sample { time_s: 0.0, temp_c: 20.0, wrist: counts(pose.wrist_m), tool: counts(pose.tool_m), theta6_rad: None, rh_pct: None };
//!
//! // MU → AU → IJU → RU → FJU, then selection from the default start (right, above, noflip).
//! let tracker = Tracker::new(&rig, Start::default());
//! let row = &process_log(&rig, &[sample], tracker, Exec::Sequential)[0];
//! for k in 0..5 {
//!     assert!((row.theta_rad[k].unwrap() - joints[k]).abs() < 0.01); // count rounding
//! }
//! assert_eq!(row.status.as_str(), "ok");
//! ```

pub mod accuracy;
pub mod diff;
pub mod error;
pub mod fastmath;
pub mod input;
pub mod kinematics;
pub mod log;
pub mod pipeline;
pub mod plot;
pub mod rig;
pub mod select;
pub mod sensor;
pub mod simulate;
pub mod stages;
pub mod table;
pub mod trajectory;

/// What the unit tests share.
#[cfg(test)]
pub(crate) mod testing {
    /// Uniform doubles in [0, 1) from a 64-bit LCG (Knuth's MMIX constants), the top 53
    /// bits of each state: the same sequence for the same seed, on every machine.
    pub(crate) fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        }
    }
}
