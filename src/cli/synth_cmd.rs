use std::process::ExitCode;

use clap::Args;

#[derive(Debug, Args)]
pub struct SynthArgs {}

pub fn run(_args: SynthArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`talkface synth` is not written yet")
}

/// `talkface bench synth`.
pub fn bench() -> anyhow::Result<ExitCode> {
    anyhow::bail!("`talkface bench synth` is not written yet")
}
