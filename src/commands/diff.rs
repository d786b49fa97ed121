//! stub
use anyhow::Result;
pub fn run(_args: &crate::cli::DiffArgs) -> Result<super::Done> {
    anyhow::bail!("not yet")
}
