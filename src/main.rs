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
