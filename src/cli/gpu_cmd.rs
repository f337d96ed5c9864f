//! `talkface gpu`: the adapters wgpu offers on this machine, what each can
//! do, and the one the renderer opens (what to send with a rendering bug).

use std::process::ExitCode;

use clap::Args;

#[derive(Debug, Args)]
pub struct GpuArgs {}

pub fn run(_args: GpuArgs) -> anyhow::Result<ExitCode> {
    let adapters = talkface::render::context::list_adapters();
    if let Ok(b) = std::env::var("WGPU_BACKEND") {
        println!("WGPU_BACKEND={b}");
    }
    for caps in &adapters {
        println!("adapter: {}", caps.summary());
    }
    // The one `render`, `figure` and the demo open (the viewer's is eframe's
    // choice among the same, with WebGL 2 limits on GL).
    let ctx = talkface::render::GpuContext::new_headless()?;
    println!("talkface renders on: {}", ctx.caps.summary());
    Ok(ExitCode::SUCCESS)
}
