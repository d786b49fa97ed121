//! `ulmd rig`: prints the built-in rig file.

use anyhow::Result;

use crate::rig::DEFAULT_RIG_TOML;

pub fn run() -> Result<()> {
    super::print(DEFAULT_RIG_TOML.as_bytes())?;
    Ok(())
}
