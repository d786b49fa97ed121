//! stub
use anyhow::Result;
pub fn run(_args: &crate::cli::SampleArgs) -> Result<()> {
    anyhow::bail!("not yet")
}
