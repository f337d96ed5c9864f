use std::process::ExitCode;

use clap::Args;

#[derive(Debug, Args)]
pub struct MeshArgs {}

pub fn run(_args: MeshArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`talkface mesh` is not written yet")
}
