use std::process::ExitCode;

fn main() -> ExitCode {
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
