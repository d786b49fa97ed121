//! stub
use anyhow::Result;
pub fn run(_args: &crate::cli::FkArgs) -> Result<()> {
    anyhow::bail!("not yet")
}
