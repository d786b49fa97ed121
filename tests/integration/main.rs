//! Integration tests: one binary, one module per topic. They run the real `ulmd` binary.

mod alloc;
mod comfort;
mod commands;
mod common;
mod determinism;
mod end_to_end;
mod errors;
mod fixtures;
mod forward;
mod fuzz;
mod live;
mod paper;
mod plot;
mod rig_file;
mod robustness;
mod safety;
mod shell;
mod solvers;
mod tracking;
mod tracking_eval;
