//! Writing files so that nothing already on disk is lost: the content goes to
//! a temporary file beside the target, which is renamed over it only once
//! complete and flushed.

use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes `path` atomically: `fill` writes into a temporary file in the same
/// folder, which is synced and renamed to `path`. On any error the temporary
/// file is removed and `path` is untouched.
pub fn write_atomic<F>(path: &Path, fill: F) -> std::io::Result<()>
where
    F: FnOnce(&mut BufWriter<&mut std::fs::File>) -> std::io::Result<()>,
{
    write_atomic_with(path, fill)
}

/// [`write_atomic`] with the filler's own error type (an I/O error of the
/// temporary file converts into it), for content produced by a computation
/// that can fail half-way, such as a stream of features.
pub fn write_atomic_with<E, F>(path: &Path, fill: F) -> Result<(), E>
where
    E: From<std::io::Error>,
    F: FnOnce(&mut BufWriter<&mut std::fs::File>) -> Result<(), E>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut tmp = tempfile::Builder::new().prefix(&format!(".{name}.")).suffix(".tmp").tempfile_in(dir)?;
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        fill(&mut w)?;
        w.flush()?;
    }
    stall_for_tests(path, tmp.path());
    // tempfile creates files readable by their owner only; an output is an
    // ordinary file (rw-r--r-- before the umask).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let umask = current_umask();
        tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o666 & !umask))?;
    }
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Fault injection for the crash tests: with `TALKFACE_TEST_STALL_WRITE`
/// set to a file name, a write of that name stops for a minute once its
/// content is in the temporary file and before the rename, after saying so
/// on stderr, so that a test can kill the process in the middle of the write.
fn stall_for_tests(path: &Path, tmp: &Path) {
    let Some(name) = std::env::var_os("TALKFACE_TEST_STALL_WRITE") else { return };
    if path.file_name() == Some(name.as_os_str()) {
        eprintln!("talkface: test stall: {} written to {}, not yet renamed", path.display(), tmp.display());
        std::thread::sleep(std::time::Duration::from_secs(60));
    }
}

/// The process umask (read by setting it and restoring it).
#[cfg(unix)]
fn current_umask() -> u32 {
    // SAFETY: umask only swaps a process-wide mode mask; restored at once.
    unsafe {
        let old = libc::umask(0o022);
        libc::umask(old);
        old as u32
    }
}

/// "line L: not UTF-8 text (byte N is 0xXX)" for text that failed
/// [`std::str::from_utf8`] with `e` (bytes and lines count from 1).
pub fn not_utf8_message(bytes: &[u8], e: &std::str::Utf8Error) -> String {
    let at = e.valid_up_to();
    let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
    match bytes.get(at) {
        Some(b) => format!("line {line}: not UTF-8 text (byte {} is 0x{b:02x})", at + 1),
        None => format!("line {line}: not UTF-8 text (it ends inside a character)"),
    }
}

/// [`write_atomic`] of a byte buffer.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_bytes_atomic(&p, b"old").unwrap();
        let r = write_atomic(&p, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "temp file left behind");
    }

    #[cfg(unix)]
    #[test]
    fn outputs_are_ordinary_files() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_bytes_atomic(&p, b"x").unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o666 & !current_umask(), "{mode:o}");
    }
}
