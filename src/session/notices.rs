//! Warnings and errors that other crates only log, kept for the viewer to
//! show: a native file dialog that fails (rfd without an XDG portal or
//! zenity) logs an error and returns nothing, which looks exactly like a
//! dialog the user cancelled. The CLI's logger hands such records here
//! ([`record`]); the app shows them with its own errors ([`take`]).

use std::sync::Mutex;

static NOTICES: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Log targets whose warnings and errors the viewer shows.
pub fn wanted(target: &str) -> bool {
    target.starts_with("rfd")
}

/// Keeps one record's text (at most 32 are kept until taken).
pub fn record(target: &str, text: String) {
    if let Ok(mut v) = NOTICES.lock() {
        if v.len() < 32 {
            let what = if target.starts_with("rfd") { "file dialog" } else { target };
            let why = if text.contains("zenity") && text.contains("No such file") {
                " (no XDG desktop portal and no zenity: install one, e.g. `zenity`)"
            } else {
                ""
            };
            v.push(format!("{what}: {text}{why}; drop the file on the window, or name it on the command line"));
        }
    }
}

/// Takes the notices recorded so far.
pub fn take() -> Vec<String> {
    NOTICES.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
}
