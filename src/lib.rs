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
//! Equations follow `ERRATA.md` where the printed paper is wrong.

pub mod cli;
pub mod commands;
pub mod diff;
pub mod error;
pub mod kinematics;
pub mod log;
pub mod output;
pub mod pipeline;
pub mod rig;
pub mod select;
pub mod sensor;
pub mod simulate;
pub mod stages;
pub mod trajectory;
