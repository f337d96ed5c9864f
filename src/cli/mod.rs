//! The `talkface` command line: each subcommand is a thin call into the core.
//! Every error is printed on one line and exits with status 2.

mod bench;
mod corpus_cmd;
mod demo;
mod features_cmd;
mod mesh_cmd;
mod synth_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "talkface",
    version,
    about = "Speech acoustics to facial motion (Yehia, Kuratate & Vatikiotis-Bateson 1999, and beyond)",
    long_about = None,
    propagate_version = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the pipeline on the project's own built-in data (the README's run command).
    Demo(demo::DemoArgs),
    /// Compute the paper's LSP features of a WAV file and write them as CSV.
    Features(features_cmd::FeaturesArgs),
    /// Check a corpus (FORMAT.md layout) and print what it holds and its split.
    Corpus(corpus_cmd::CorpusArgs),
    /// Generate the synthetic talking-face corpus (a stand-in for real recordings).
    Synth(synth_cmd::SynthArgs),
    /// Make or import face meshes (glTF with morph targets).
    Mesh(mesh_cmd::MeshArgs),
    /// Benchmarks that print ratios against a baseline run in the same process.
    Bench(bench::BenchArgs),
}

pub fn run() -> anyhow::Result<ExitCode> {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // --help and --version print and succeed; usage errors exit 2.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return Ok(ExitCode::from(code));
        }
    };
    match cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Features(args) => features_cmd::run(args),
        Command::Corpus(args) => corpus_cmd::run(args),
        Command::Synth(args) => synth_cmd::run(args),
        Command::Mesh(args) => mesh_cmd::run(args),
        Command::Bench(args) => bench::run(args),
    }
}
