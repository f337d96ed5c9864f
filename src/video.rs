//! Frames out while the next ones render: a bounded queue to encoder
//! threads ([`FrameQueue`]), and an H.264 + AAC mp4 written by an `ffmpeg`
//! subprocess that reads raw RGBA frames on its stdin ([`VideoWriter`]).
//!
//! The mp4 goes to a temporary file beside the output, renamed over it only
//! once ffmpeg has exited cleanly; any failure (ffmpeg's own, a write to its
//! pipe, the process killed, the producer giving up) removes it.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::image::Image;

/// The video's frame rate (the `render --all` timeline's).
pub const FPS: u32 = 60;

/// What the install hint says when there is no ffmpeg.
pub const INSTALL_FFMPEG: &str = "ffmpeg not found on PATH: install it (Debian/Ubuntu: apt-get install ffmpeg)";

/// Errors of writing a video; each names the output.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("{path}: {INSTALL_FFMPEG}")]
    NoFfmpeg { path: PathBuf },
    #[error("{path}: {width}x{height}: H.264 yuv420p needs an even width and height (use e.g. --size {even_w}x{even_h})", even_w = width + width % 2, even_h = height + height % 2)]
    OddSize { path: PathBuf, width: u32, height: u32 },
    #[error("{path}: frame of {got_w}x{got_h}, the video is {width}x{height}")]
    FrameSize { path: PathBuf, width: u32, height: u32, got_w: u32, got_h: u32 },
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    /// ffmpeg exited with an error (or was killed): its status and last stderr line.
    #[error("{path}: ffmpeg failed ({status}): {last_line}")]
    Ffmpeg { path: PathBuf, status: String, last_line: String },
}

/// What goes into the mp4.
#[derive(Debug, Clone)]
pub struct VideoParams {
    pub width: u32,
    pub height: u32,
    /// The number of frames that will be written; the audio is padded with
    /// silence or cut to last exactly `frames / FPS` seconds.
    pub frames: usize,
    /// A WAV muxed as AAC; `None`: a silent video.
    pub audio: Option<PathBuf>,
}

/// An mp4 being written by ffmpeg: [`VideoWriter::frame`] each frame in
/// order, then [`VideoWriter::finish`]. Dropped unfinished, it kills ffmpeg
/// and removes the temporary file.
pub struct VideoWriter {
    out: PathBuf,
    params: VideoParams,
    tmp: Option<tempfile::TempPath>,
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<JoinHandle<String>>,
    _sigpipe: SigpipeIgnored,
}

/// SIGPIPE ignored while ffmpeg's pipe is open (talkface's `main` restores
/// the default disposition, which would kill the process when ffmpeg exits
/// early): a write to a dead ffmpeg is then an error that names it.
struct SigpipeIgnored {
    #[cfg(unix)]
    old: libc::sighandler_t,
}

impl SigpipeIgnored {
    fn new() -> SigpipeIgnored {
        // SAFETY: swaps the process's SIGPIPE disposition; restored on drop.
        #[cfg(unix)]
        return SigpipeIgnored { old: unsafe { libc::signal(libc::SIGPIPE, libc::SIG_IGN) } };
        #[cfg(not(unix))]
        SigpipeIgnored {}
    }
}

impl Drop for SigpipeIgnored {
    fn drop(&mut self) {
        // SAFETY: puts back the disposition saved in `new`.
        #[cfg(unix)]
        unsafe {
            libc::signal(libc::SIGPIPE, self.old);
        }
    }
}

impl VideoWriter {
    /// Starts ffmpeg writing `out` (through a temporary file beside it).
    pub fn create(out: &Path, params: VideoParams) -> Result<VideoWriter, VideoError> {
        let io_err = |error| VideoError::Io { path: out.to_owned(), error };
        if params.width % 2 != 0 || params.height % 2 != 0 {
            return Err(VideoError::OddSize { path: out.to_owned(), width: params.width, height: params.height });
        }
        let dir = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = tempfile::Builder::new().prefix(&format!(".{name}.")).suffix(".tmp").tempfile_in(dir).map_err(io_err)?.into_temp_path();
        let sigpipe = SigpipeIgnored::new();
        let mut child = match ffmpeg_command(&params, &tmp).spawn() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(VideoError::NoFfmpeg { path: out.to_owned() }),
            Err(e) => return Err(io_err(e)),
        };
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().map(|s| std::thread::spawn(move || last_line(s)));
        Ok(VideoWriter { out: out.to_owned(), params, tmp: Some(tmp), child, stdin, stderr, _sigpipe: sigpipe })
    }

    /// Pipes one frame (of the video's size) to ffmpeg.
    pub fn frame(&mut self, image: &Image) -> Result<(), VideoError> {
        let p = &self.params;
        if (image.width, image.height) != (p.width, p.height) || image.rgba.len() != 4 * p.width as usize * p.height as usize {
            return Err(VideoError::FrameSize { path: self.out.clone(), width: p.width, height: p.height, got_w: image.width, got_h: image.height });
        }
        let stdin = self.stdin.as_mut().expect("stdin until finish");
        if let Err(e) = stdin.write_all(&image.rgba) {
            // A closed pipe means ffmpeg stopped: its own message says why.
            return Err(self.failure().unwrap_or(VideoError::Io { path: self.out.clone(), error: e }));
        }
        Ok(())
    }

    /// Closes ffmpeg's input, waits for it, and renames the mp4 into place.
    pub fn finish(mut self) -> Result<(), VideoError> {
        drop(self.stdin.take());
        if let Some(e) = self.failure() {
            return Err(e);
        }
        let tmp = self.tmp.take().expect("temp until finish");
        let io_err = |error| VideoError::Io { path: self.out.clone(), error };
        std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(io_err)?;
        tmp.persist(&self.out).map_err(|e| io_err(e.error))
    }

    /// Waits for ffmpeg to exit; `Some` error when it failed.
    fn failure(&mut self) -> Option<VideoError> {
        drop(self.stdin.take());
        let status = match self.child.wait() {
            Ok(s) => s,
            Err(error) => return Some(VideoError::Io { path: self.out.clone(), error }),
        };
        let last_line = self.stderr.take().and_then(|h| h.join().ok()).unwrap_or_default();
        if status.success() {
            return None;
        }
        let last_line = if last_line.is_empty() { "(no message)".to_owned() } else { last_line };
        Some(VideoError::Ffmpeg { path: self.out.clone(), status: status.to_string(), last_line })
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if self.tmp.is_some() {
            drop(self.stdin.take());
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        // `tmp`, when still held, removes the temporary file as it drops.
    }
}

/// `ffmpeg … -i - [-i audio.wav] … TMP`: raw RGBA at [`FPS`] on stdin,
/// H.264 yuv420p and AAC, the audio padded or cut to the video's length.
fn ffmpeg_command(p: &VideoParams, tmp: &Path) -> Command {
    let mut c = Command::new("ffmpeg");
    c.args(["-hide_banner", "-loglevel", "error", "-y"]);
    c.args(["-f", "rawvideo", "-pix_fmt", "rgba", "-s", &format!("{}x{}", p.width, p.height), "-r", &FPS.to_string(), "-i", "-"]);
    if let Some(a) = &p.audio {
        c.arg("-i").arg(a);
        c.args(["-map", "0:v:0", "-map", "1:a:0", "-c:a", "aac", "-b:a", "128k", "-af", "apad"]);
    }
    c.args(["-c:v", "libx264", "-pix_fmt", "yuv420p", "-preset", "veryfast", "-crf", "20"]);
    c.args(["-t", &format!("{:.6}", p.frames as f64 / FPS as f64), "-movflags", "+faststart", "-f", "mp4"]);
    c.arg(tmp);
    c.stdin(Stdio::piped()).stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

/// The last non-empty line of a stream (ffmpeg's stderr), read to its end.
fn last_line(r: impl std::io::Read) -> String {
    let mut last = String::new();
    for line in std::io::BufReader::new(r).lines().map_while(Result::ok) {
        if !line.trim().is_empty() {
            last = line.trim().to_owned();
        }
    }
    last
}

/// The end of a frame stream: each frame `k` in turn, then `finish` once
/// every frame has been given (not when the producer gave up).
pub trait FrameSink: Send + 'static {
    type Error: Send + 'static;
    fn frame(&mut self, k: usize, image: Image) -> Result<(), Self::Error>;
    fn finish(self) -> Result<(), Self::Error>;
}

impl FrameSink for VideoWriter {
    type Error = VideoError;
    fn frame(&mut self, _k: usize, image: Image) -> Result<(), VideoError> {
        VideoWriter::frame(self, &image)
    }
    fn finish(self) -> Result<(), VideoError> {
        VideoWriter::finish(self)
    }
}

/// Frames handed to sinks on their own threads through a queue of at most
/// `depth` frames: the producer waits only when the queue is full. With one
/// sink the frames arrive in order; with several, each takes the next free
/// frame (for files per frame, such as PNGs).
pub struct FrameQueue<E: Send + 'static> {
    tx: Option<SyncSender<(usize, Image)>>,
    workers: Vec<JoinHandle<Result<(), E>>>,
    failed: Arc<AtomicBool>,
    abort: Arc<AtomicBool>,
}

impl<E: Send + 'static> FrameQueue<E> {
    pub fn spawn<S: FrameSink<Error = E>>(depth: usize, sinks: Vec<S>) -> FrameQueue<E> {
        let (tx, rx) = sync_channel::<(usize, Image)>(depth.max(1));
        let rx = Arc::new(Mutex::new(rx));
        let (failed, abort) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
        let workers = sinks
            .into_iter()
            .enumerate()
            .map(|(i, sink)| {
                let (rx, failed, abort) = (rx.clone(), failed.clone(), abort.clone());
                std::thread::Builder::new()
                    .name(format!("talkface-encode-{i}"))
                    .spawn(move || drain(sink, &rx, &failed, &abort))
                    .expect("spawn an encoder thread")
            })
            .collect();
        FrameQueue { tx: Some(tx), workers, failed, abort }
    }

    /// Queues frame `k` (waits while the queue is full). A sink's error
    /// comes back here, at the next frame after it happened.
    pub fn send(&mut self, k: usize, image: Image) -> Result<(), E> {
        let sent = !self.failed.load(Ordering::SeqCst) && self.tx.as_ref().expect("tx until finish").send((k, image)).is_ok();
        if sent {
            return Ok(());
        }
        self.abort.store(true, Ordering::SeqCst);
        self.join().map(|_| unreachable!("a sink stopped without an error"))
    }

    /// Waits for every queued frame to be consumed and the sinks to finish.
    pub fn finish(mut self) -> Result<(), E> {
        self.join()
    }

    fn join(&mut self) -> Result<(), E> {
        drop(self.tx.take());
        let mut first = Ok(());
        for w in self.workers.drain(..) {
            let r = w.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

impl<E: Send + 'static> Drop for FrameQueue<E> {
    /// Given up before `finish` (the producer failed): the sinks stop
    /// without finishing (an unfinished video is removed).
    fn drop(&mut self) {
        if self.tx.is_some() {
            self.abort.store(true, Ordering::SeqCst);
            let _ = self.join();
        }
    }
}

/// One sink's thread: frames until the queue closes, then `finish` unless aborted.
fn drain<S: FrameSink>(mut sink: S, rx: &Mutex<Receiver<(usize, Image)>>, failed: &AtomicBool, abort: &AtomicBool) -> Result<(), S::Error> {
    loop {
        let next = rx.lock().map(|r| r.recv()).unwrap_or_else(|p| p.into_inner().recv());
        let Ok((k, image)) = next else { break };
        if abort.load(Ordering::SeqCst) {
            return Ok(());
        }
        if let Err(e) = sink.frame(k, image) {
            failed.store(true, Ordering::SeqCst);
            return Err(e);
        }
    }
    if abort.load(Ordering::SeqCst) { Ok(()) } else { sink.finish() }
}
