//! `talkface render --all --out X.mp4`: the video plays (ffprobe: H.264
//! yuv420p at 60 fps, AAC, both streams from 0 and as long as each other);
//! the parallel PNG pipeline writes the bytes a frame rendered alone has;
//! without ffmpeg, or with an ffmpeg that fails mid-stream, one error line
//! and no file left behind.
#![cfg(feature = "viewer")]

use crate::common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The GPU and (unless `needs_ffmpeg` is false) ffmpeg + ffprobe; a missing
/// one skips the test, or fails it under `TALKFACE_REQUIRE_RENDER=1`.
fn ready(test: &str, needs_ffmpeg: bool) -> bool {
    if !common::gpu_available(4) {
        return false;
    }
    let have = |t: &str| std::process::Command::new(t).arg("-version").output().is_ok_and(|o| o.status.success());
    if needs_ffmpeg && !(have("ffmpeg") && have("ffprobe")) {
        assert!(!std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1"), "{test}: TALKFACE_REQUIRE_RENDER=1 but ffmpeg/ffprobe not found");
        eprintln!("{test}: SKIPPED: ffmpeg or ffprobe not found");
        return false;
    }
    true
}

/// talkface with `args`, and PATH replaced when `path` is given.
fn run(args: &[&OsStr], path: Option<&Path>) -> (i32, String, String) {
    let mut c = common::talkface();
    c.args(args);
    if let Some(p) = path {
        c.env("PATH", p);
    }
    let out = c.output().expect("run talkface");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// `render --model M --audio A --all --size S --out OUT` plus `extra`.
fn render_all(m: &Path, wav: &Path, size: &str, out: &Path, extra: &[&str], path: Option<&Path>) -> (i32, String, String) {
    let mut args: Vec<&OsStr> = vec![
        "render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--all".as_ref(),
        "--size".as_ref(), size.as_ref(), "--out".as_ref(), out.as_os_str(),
    ];
    args.extend(extra.iter().map(|s| OsStr::new(*s)));
    run(&args, path)
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// ffprobe's `key=value` lines of one stream.
fn probe(mp4: &Path, stream: &str) -> std::collections::BTreeMap<String, String> {
    let out = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", stream, "-show_entries"])
        .arg("stream=codec_name,pix_fmt,r_frame_rate,nb_read_frames,start_time,duration,width,height")
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(mp4)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).lines().filter_map(|l| l.split_once('=')).map(|(k, v)| (k.to_owned(), v.to_owned())).collect()
}

/// A model and 0.8 s of a take's speech (48 frames at 60 frames/s).
fn setup(dir: &Path) -> (PathBuf, PathBuf) {
    let (c, m) = common::synth_corpus_and_model(dir, "m.tfmodel");
    (common::short_clip(&c.join("audio/spk1_s01_t3.wav"), 0.8, &dir.join("clip.wav")), m)
}

#[test]
fn mp4_with_sound_plays_and_streams_agree() {
    if !ready("mp4_with_sound_plays_and_streams_agree", true) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (wav, m) = setup(dir.path());
    let mp4 = dir.path().join("talk.mp4");
    let (code, out, err) = render_all(&m, &wav, "160x96", &mp4, &[], None);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("talk.mp4"), "{out}");
    let audio_secs = talkface::audio::read_wav(&wav, 0).unwrap().duration_secs();
    let frames = (audio_secs * 60.0).round();
    let v = probe(&mp4, "v:0");
    let a = probe(&mp4, "a:0");
    assert_eq!((v["codec_name"].as_str(), v["pix_fmt"].as_str(), v["r_frame_rate"].as_str()), ("h264", "yuv420p", "60/1"), "{v:?}");
    assert_eq!((v["width"].as_str(), v["height"].as_str()), ("160", "96"));
    assert_eq!(a["codec_name"], "aac", "{a:?}");
    assert_eq!(v["nb_read_frames"].parse::<f64>().unwrap(), frames, "{v:?} for {audio_secs} s of audio");
    let num = |m: &std::collections::BTreeMap<String, String>, k: &str| m[k].parse::<f64>().unwrap_or_else(|_| panic!("{k} in {m:?}"));
    let frame = 1.0 / 60.0;
    assert!(num(&v, "start_time").abs() < 1e-3 && num(&a, "start_time").abs() < 1e-3, "{v:?} {a:?}");
    assert!((num(&v, "duration") - num(&a, "duration")).abs() <= frame, "{v:?} {a:?}");
    assert!((num(&v, "duration") - audio_secs).abs() <= frame, "{v:?} vs {audio_secs} s of audio");
    // No temporary file beside it; an existing output is refused without --force.
    assert_eq!(names_in(dir.path()).iter().filter(|n| n.ends_with(".tmp")).count(), 0, "{:?}", names_in(dir.path()));
    let before = std::fs::read(&mp4).unwrap();
    let (code, _, err) = render_all(&m, &wav, "160x96", &mp4, &[], None);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("talk.mp4") && err.contains("--force") && err.trim().lines().count() == 1, "{err}");
    assert_eq!(std::fs::read(&mp4).unwrap(), before);
    // An odd size cannot be yuv420p: refused before anything is written.
    let odd = dir.path().join("odd.mp4");
    let (code, _, err) = render_all(&m, &wav, "161x96", &odd, &[], None);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("odd.mp4") && err.contains("even"), "{err}");
    assert!(!odd.exists());
}

/// Every frame the parallel PNG pipeline writes is byte-identical to the
/// frame at the same time rendered alone (`--time k/60`, written serially).
#[test]
fn png_folder_from_the_queue_matches_frames_rendered_alone() {
    if !ready("png_folder_from_the_queue_matches_frames_rendered_alone", false) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (wav, m) = setup(dir.path());
    let seq = dir.path().join("seq");
    let (code, _, err) = render_all(&m, &wav, "96x64", &seq, &[], None);
    assert_eq!(code, 0, "{err}");
    let n = names_in(&seq).len();
    assert!(n > 30, "{n} frames");
    for k in [0, 1, n / 2, n - 1] {
        let one = dir.path().join(format!("one_{k}.png"));
        let t = format!("{:?}", k as f64 / 60.0);
        let args: Vec<&OsStr> = vec![
            "render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--time".as_ref(), t.as_ref(),
            "--size".as_ref(), "96x64".as_ref(), "--out".as_ref(), one.as_os_str(),
        ];
        let (code, _, err) = run(&args, None);
        assert_eq!(code, 0, "{err}");
        let queued = std::fs::read(seq.join(format!("frame_{k:05}.png"))).unwrap();
        assert!(queued == std::fs::read(&one).unwrap(), "frame {k} differs from --time {t}");
    }
}

/// Without ffmpeg on PATH: exit 2, one line saying what to install, nothing written.
#[test]
fn no_ffmpeg_on_path_is_one_line_and_nothing_left() {
    if !ready("no_ffmpeg_on_path_is_one_line_and_nothing_left", false) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (wav, m) = setup(dir.path());
    let empty = dir.path().join("empty-bin");
    std::fs::create_dir(&empty).unwrap();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let mp4 = out_dir.join("talk.mp4");
    let (code, _, err) = render_all(&m, &wav, "64x64", &mp4, &[], Some(&empty));
    assert_eq!(code, 2, "{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].contains("talk.mp4") && errors[0].contains("ffmpeg not found on PATH") && errors[0].contains("apt-get install ffmpeg"), "{err}");
    assert!(names_in(&out_dir).is_empty(), "{:?}", names_in(&out_dir));
}

/// An ffmpeg that reads a little, writes a partial file and exits 1: its
/// last stderr line in one error line, and no output (nor temporary) file.
#[test]
fn ffmpeg_failing_mid_stream_leaves_no_file() {
    if !ready("ffmpeg_failing_mid_stream_leaves_no_file", false) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (wav, m) = setup(dir.path());
    let bin = dir.path().join("fake-bin");
    std::fs::create_dir(&bin).unwrap();
    let fake = bin.join("ffmpeg");
    // The output is ffmpeg's last argument.
    let script = "#!/bin/sh\nfor last; do :; done\nhead -c 40000 >/dev/null\nprintf 'partial' > \"$last\"\necho 'fake ffmpeg: starting' >&2\necho 'fake ffmpeg: encoder on fire' >&2\nexit 1\n";
    std::fs::write(&fake, script).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let mp4 = out_dir.join("talk.mp4");
    // head, printf and echo are shell built-ins or in /usr/bin: PATH keeps it after the fake.
    let path = std::env::join_paths([bin.clone(), PathBuf::from("/usr/bin"), PathBuf::from("/bin")]).unwrap();
    let (code, _, err) = render_all(&m, &wav, "64x64", &mp4, &[], Some(Path::new(&path)));
    assert_eq!(code, 2, "{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].contains("talk.mp4") && errors[0].contains("fake ffmpeg: encoder on fire"), "{err}");
    assert!(names_in(&out_dir).is_empty(), "left behind: {:?}", names_in(&out_dir));
}

/// A sink that records what it got, and fails at frame `fail_at`.
struct Recorder {
    got: std::sync::Arc<std::sync::Mutex<Vec<usize>>>,
    finished: std::sync::Arc<std::sync::atomic::AtomicBool>,
    fail_at: Option<usize>,
}

impl talkface::video::FrameSink for Recorder {
    type Error = String;
    fn frame(&mut self, k: usize, _image: talkface::image::Image) -> Result<(), String> {
        if self.fail_at == Some(k) {
            return Err(format!("failed at {k}"));
        }
        self.got.lock().unwrap().push(k);
        Ok(())
    }
    fn finish(self) -> Result<(), String> {
        self.finished.store(true, std::sync::atomic::Ordering::SeqCst);
        Ok(())
    }
}

/// One sink gets every frame in order and finishes; a sink's error comes
/// back from `send`; a queue dropped before `finish` does not finish its sink.
#[test]
fn frame_queue_orders_reports_errors_and_aborts() {
    use std::sync::atomic::Ordering;
    use talkface::video::FrameQueue;
    let image = || talkface::image::Image { width: 1, height: 1, rgba: vec![0; 4] };
    let new = |fail_at| Recorder { got: Default::default(), finished: Default::default(), fail_at };
    let r = new(None);
    let (got, finished) = (r.got.clone(), r.finished.clone());
    let mut q = FrameQueue::spawn(2, vec![r]);
    for k in 0..50 {
        q.send(k, image()).unwrap();
    }
    q.finish().unwrap();
    assert_eq!(*got.lock().unwrap(), (0..50).collect::<Vec<_>>());
    assert!(finished.load(Ordering::SeqCst));
    // An error at frame 5 surfaces at a later send (at most the queue's depth + 2 later).
    let r = new(Some(5));
    let finished = r.finished.clone();
    let mut q = FrameQueue::spawn(2, vec![r]);
    let err = (0..100).find_map(|k| q.send(k, image()).err().map(|e| (k, e))).expect("the error comes back");
    assert_eq!(err.1, "failed at 5");
    assert!(err.0 <= 5 + 4, "noticed at frame {}", err.0);
    assert!(!finished.load(Ordering::SeqCst));
    // Dropped unfinished (the producer failed): no finish.
    let r = new(None);
    let finished = r.finished.clone();
    let mut q = FrameQueue::spawn(2, vec![r, new(None)]);
    q.send(0, image()).unwrap();
    drop(q);
    assert!(!finished.load(Ordering::SeqCst));
}

/// Faces across the middle row of a rendered frame: runs of 4+ pixels
/// away from the background (sRGB ≈ 246 of linear 0.92), so one per pane.
fn faces_across(img: &talkface::image::Image) -> usize {
    let y = img.height as usize / 2;
    let row = &img.rgba[y * img.width as usize * 4..(y + 1) * img.width as usize * 4];
    let fg: Vec<bool> = row.chunks_exact(4).map(|p| p[..3].iter().any(|&c| c.abs_diff(246) > 12)).collect();
    let mut runs = Vec::new();
    let mut len = 0;
    for f in fg.iter().chain([&false]) {
        if *f {
            len += 1;
        } else if len > 0 {
            runs.push(len);
            len = 0;
        }
    }
    runs.iter().filter(|&&l| l >= 4).count()
}

/// `render --estimator NAME` draws that estimate's pane alone (with
/// --audio) or beside the measured one (with --tracks); a name the model
/// lacks is one line, exit 2. Panes are counted as faces across the frame.
#[test]
fn render_estimator_draws_only_its_pane() {
    if !ready("render_estimator_draws_only_its_pane", false) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let (wav, tracks) = (c.join("audio/spk1_s01_t3.wav"), c.join("tracks/spk1_s01_t3.csv"));
    let estimators = talkface::model::FaceModel::load(&m).unwrap().estimators().len();
    assert!(estimators >= 2, "the synthetic model has {estimators} estimators");
    let faces = |extra: &[&OsStr], name: &str| {
        let out = dir.path().join(name);
        let mut args: Vec<&OsStr> = vec![
            "render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--time".as_ref(), "0.5".as_ref(),
            "--size".as_ref(), "720x160".as_ref(), "--out".as_ref(), out.as_os_str(),
        ];
        args.extend_from_slice(extra);
        let (code, _, err) = run(&args, None);
        assert_eq!(code, 0, "{err}");
        faces_across(&talkface::image::Image::read_png(&out).unwrap())
    };
    assert_eq!(faces(&[], "all.png"), estimators, "every estimator by default");
    assert_eq!(faces(&["--estimator".as_ref(), "linear".as_ref()], "linear.png"), 1);
    assert_eq!(faces(&["--estimator".as_ref(), "neural".as_ref(), "--tracks".as_ref(), tracks.as_os_str()], "pair.png"), 2);
    let out = dir.path().join("none.png");
    let (code, _, err) = run(
        &["render", "--model", m.to_str().unwrap(), "--audio", wav.to_str().unwrap(), "--estimator", "tcn", "--time", "0.5", "--out", out.to_str().unwrap()]
            .map(OsStr::new),
        None,
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--estimator tcn") && err.contains("m.tfmodel") && err.trim().lines().count() == 1, "{err}");
    assert!(!out.exists());
}

/// `export --format mp4 --estimator NAME`: that estimate alone with
/// --audio, measured | it with --tracks too; counted in a decoded frame.
#[test]
fn export_mp4_renders_the_chosen_estimator() {
    if !ready("export_mp4_renders_the_chosen_estimator", true) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let wav = common::short_clip(&c.join("audio/spk1_s01_t3.wav"), 0.8, &dir.path().join("clip.wav"));
    let tracks = c.join("tracks/spk1_s01_t3.csv");
    for (extra, panes) in [(vec![], 1), (vec!["--tracks", tracks.to_str().unwrap()], 2)] {
        let mp4 = dir.path().join(format!("est{panes}.mp4"));
        let mut args = vec!["export", "--model", m.to_str().unwrap(), "--audio", wav.to_str().unwrap(), "--estimator", "linear"];
        args.extend(extra);
        args.extend(["--format", "mp4", "--size", "720x160", "--out", mp4.to_str().unwrap()]);
        let (code, _, err) = run(&args.iter().map(OsStr::new).collect::<Vec<_>>(), None);
        assert_eq!(code, 0, "{err}");
        assert_eq!(probe(&mp4, "v:0")["width"], "720");
        let png = dir.path().join(format!("est{panes}.png"));
        let st = std::process::Command::new("ffmpeg").args(["-loglevel", "error", "-ss", "0.5", "-i"]).arg(&mp4).args(["-frames:v", "1"]).arg(&png).status().unwrap();
        assert!(st.success());
        assert_eq!(faces_across(&talkface::image::Image::read_png(&png).unwrap()), panes, "{args:?}");
    }
    // Both motions are for the mp4 only.
    let out = dir.path().join("both.c3d");
    let (code, _, err) = run(
        &["export", "--model", m.to_str().unwrap(), "--audio", wav.to_str().unwrap(), "--tracks", tracks.to_str().unwrap(), "--format", "c3d", "--out", out.to_str().unwrap()]
            .map(OsStr::new),
        None,
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--format mp4") && err.trim().lines().count() == 1, "{err}");
}
