use std::process::ExitCode;

fn main() -> ExitCode {
    // Like other command-line tools: output into a closed pipe (`| head`)
    // ends the program quietly instead of panicking in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE at start-up,
    // before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Mesa's Vulkan device-select layer connects to Wayland to rank the
    // GPUs, and libwayland prints "error: XDG_RUNTIME_DIR is invalid or not
    // set in the environment." when there is no session (ssh, CI, cron):
    // harmless, but it reads like a failure. Without a runtime folder there
    // is no Wayland compositor to ask, so the layer is switched off
    // (NODEVICE_SELECT=1, its documented off switch); wgpu still picks the
    // adapter itself. A user's own NODEVICE_SELECT is left alone.
    #[cfg(target_os = "linux")]
    if std::env::var_os("XDG_RUNTIME_DIR").is_none_or(|v| !std::path::Path::new(&v).is_dir())
        && std::env::var_os("NODEVICE_SELECT").is_none()
    {
        // SAFETY: at start-up, before any other thread exists.
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
    talkface_cli::init_logging();
    match talkface_cli::run() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("talkface: error: {err:#}");
            ExitCode::from(2)
        }
    }
}

#[path = "cli/mod.rs"]
mod talkface_cli;
