//! stub
use anyhow::Result;
pub fn run(_args: &crate::cli::IkArgs) -> Result<()> {
    anyhow::bail!("not yet")
}
