//! File → Export motion in the viewer: the formats are in the menu, and an
//! export runs on a worker thread (progress bar under the transport) and
//! writes the same files as `talkface export`.
#![cfg(feature = "viewer")]

use crate::common;

use std::time::Duration;

use egui_kittest::kittest::Queryable;
use talkface::export::job::Format;
use talkface::mesh::io::gltf;
use talkface::ui::ViewerOptions;

#[test]
fn file_menu_exports_the_shown_motion() {
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = common::synth_corpus_and_model(dir.path(), "spk1.tfmodel");
    let options =
        ViewerOptions { corpus: Some(c), utterance: Some("spk1_s01_t3".into()), models: vec![m], muted: true, ..Default::default() };
    let mut h = common::viewer::app_harness(options, false);
    h.run();
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    h.get_by_label("File").click();
    h.run();
    h.get_by_label("Export motion").click();
    h.run();
    for f in Format::ALL {
        assert!(h.query_by_label(talkface::ui::export_panel::label(f)).is_some(), "{f:?} in the menu");
    }
    let frames = h.state().view().unwrap().frames();
    for format in [Format::Glb, Format::C3d, Format::ArkitCsv] {
        let out = dir.path().join(format!("take.{}", format.extension()));
        h.state_mut().start_export(format, out.clone()).unwrap();
        assert!(h.state().exporting());
        for _ in 0..1000 {
            h.step();
            if !h.state().exporting() {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(!h.state().exporting(), "{format:?} did not finish");
        assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
        assert!(h.state().status().starts_with(&format!("wrote {}", out.display())), "{}", h.state().status());
        match format {
            Format::Glb => {
                let anim = gltf::load_weight_animations(&out).unwrap();
                assert_eq!(anim[0].times_s.len(), frames);
                assert_eq!(anim[0].targets, gltf::load(&out).unwrap().target_names.len());
            }
            Format::C3d => assert_eq!(talkface::corpus::c3d::read_c3d(&out).unwrap().0.frames(), frames),
            _ => assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), frames + 1),
        }
    }
}

/// File → Export motion → mp4: the shown take rendered (measured | each
/// estimate) on a worker thread with the take's audio; ffprobe reads H.264
/// + AAC with a frame per 1/60 s of the audio. Skips without ffmpeg.
#[test]
fn file_menu_exports_an_mp4_with_sound() {
    let have = |t: &str| std::process::Command::new(t).arg("-version").output().is_ok_and(|o| o.status.success());
    if !common::gpu_available(4) || !(have("ffmpeg") && have("ffprobe")) {
        eprintln!("file_menu_exports_an_mp4_with_sound: SKIPPED: no GPU adapter or no ffmpeg/ffprobe");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = common::synth_corpus_and_model(dir.path(), "spk1.tfmodel");
    // 0.8 s of the take's speech with the model's estimates (no measured
    // pane): every frame is rendered, and the whole take took 46 s.
    let wav = common::short_clip(&c.join("audio/spk1_s01_t3.wav"), 0.8, &dir.path().join("clip.wav"));
    let options = ViewerOptions { audio: Some(wav.clone()), models: vec![m], muted: true, ..Default::default() };
    let mut h = common::viewer::app_harness(options, false);
    h.run();
    h.get_by_label("File").click();
    h.run();
    h.get_by_label("Export motion").click();
    h.run();
    assert!(h.query_by_label(talkface::ui::export_panel::label(Format::Mp4)).is_some(), "mp4 in the menu");
    // The size picker's smallest choice keeps the test short (at 1280×720
    // it rendered for 46 s on the 2-core VM); the size is what ffprobe sees.
    h.get_by_label("640×360").click();
    h.run();
    assert_eq!(h.state().state.video_size, [640, 360]);
    let out = dir.path().join("take.mp4");
    h.state_mut().start_export(Format::Mp4, out.clone()).unwrap();
    for _ in 0..60_000 {
        h.step();
        if !h.state().exporting() {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!h.state().exporting(), "the mp4 did not finish");
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    assert!(h.state().status().starts_with(&format!("wrote {}", out.display())), "{}", h.state().status());
    let probe = |stream: &str| {
        let o = std::process::Command::new("ffprobe")
            .args(["-v", "error", "-count_frames", "-select_streams", stream, "-show_entries", "stream=codec_name,nb_read_frames,width", "-of", "csv=p=0"])
            .arg(&out)
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout).trim().to_owned()
    };
    let frames = (talkface::audio::read_wav(&wav, 0).unwrap().duration_secs() * 60.0).round();
    assert_eq!(probe("v:0"), format!("h264,640,{frames}"));
    assert!(probe("a:0").starts_with("aac"), "{}", probe("a:0"));
}
