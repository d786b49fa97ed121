//! `ulmd rig`: prints the built-in rig file.

use std::io::Write;

use anyhow::Result;

use crate::rig::DEFAULT_RIG_TOML;

pub fn run() -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(DEFAULT_RIG_TOML.as_bytes())?;
    out.flush()?;
    Ok(())
}
