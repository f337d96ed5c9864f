//! Blendshape corpora on the faces' morph targets: the FACEGOOD name map
//! onto the ICT face and the built-in face (checked against a table written
//! here by hand), the jaw channel moving the ICT chin, the measured curves
//! moving the mouth with the channel values, `talkface rig` and `talkface
//! render` on facegood, a corpus's `[blendshapes]` table, and the viewer.

use crate::common;

use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use talkface::corpus::Corpus;
use talkface::animate::blendshapes::{BlendMap, BlendPoser};
use talkface::mesh::io::landmarks::Landmarks;
use talkface::mesh::io::gltf;
use talkface::mesh::CpuMesh;
use talkface::synth::default_face;

/// The channels the ICT face and the built-in face (same 12 ARKit targets) show: channel, target, factor.
const MAPPED: [(&str, &str, f32); 15] = [
    ("mouth_funnel_dl", "mouthFunnel", 0.25),
    ("mouth_funnel_dr", "mouthFunnel", 0.25),
    ("mouth_funnel_ul", "mouthFunnel", 0.25),
    ("mouth_funnel_ur", "mouthFunnel", 0.25),
    ("mouth_lipCornerPull_l", "mouthSmile_L", 1.0),
    ("mouth_lipCornerPull_r", "mouthSmile_R", 1.0),
    ("mouth_lipStretch_l", "mouthStretch_L", 1.0),
    ("mouth_lipStretch_r", "mouthStretch_R", 1.0),
    ("mouth_lowerLipDepress_l", "mouthLowerDown_L", 1.0),
    ("mouth_lowerLipDepress_r", "mouthLowerDown_R", 1.0),
    ("mouth_pucker_l", "mouthPucker", 0.5),
    ("mouth_pucker_r", "mouthPucker", 0.5),
    ("mouth_stretch_c", "jawOpen", 1.0),
    ("mouth_upperLipRaise_l", "mouthUpperUp_L", 1.0),
    ("mouth_upperLipRaise_r", "mouthUpperUp_R", 1.0),
];
/// Channels with no ARKit counterpart at all.
const NO_ARKIT: [&str; 10] = [
    "tongue_u_u",
    "tongue_u_d",
    "mouth_stretch_u",
    "tooth_d_d",
    "tooth_d_u",
    "tooth_l",
    "mouth_lipCornerPullOpen_l",
    "mouth_lipCornerPullOpen_r",
    "mouth_oh_c",
    "mouth_oo_c",
];
/// Channels whose ARKit target these two faces lack.
const NOT_ON_FACE: [(&str, &str); 13] = [
    ("jaw_sideways_l", "jawLeft"),
    ("mouth_chinRaise_d", "mouthShrugLower"),
    ("mouth_chinRaise_u", "mouthShrugUpper"),
    ("mouth_dimple_l", "mouthDimple_L"),
    ("mouth_dimple_r", "mouthDimple_R"),
    ("mouth_press_l", "mouthPress_L"),
    ("mouth_press_r", "mouthPress_R"),
    ("mouth_suck_dl", "mouthRollLower"),
    ("mouth_suck_dr", "mouthRollLower"),
    ("mouth_suck_ul", "mouthRollUpper"),
    ("mouth_suck_ur", "mouthRollUpper"),
    ("nose_wrinkle_l", "noseSneer_L"),
    ("nose_wrinkle_r", "noseSneer_R"),
];

fn facegood(test: &str) -> Option<(PathBuf, Corpus)> {
    let shared = common::shared_dir(test)?;
    let c = Corpus::open(&shared.join("data/facegood")).unwrap();
    Some((shared, c))
}

fn ict(shared: &Path) -> (CpuMesh, Landmarks) {
    let dir = shared.join("meshes/ict-face");
    (gltf::load(&dir.join("face.glb")).unwrap(), Landmarks::load(&dir.join("landmarks.toml")).unwrap())
}

fn channels(c: &Corpus) -> Vec<String> {
    c.load_track(&c.utterances[0]).unwrap().columns
}

fn check_map(map: &BlendMap, mesh: &CpuMesh, what: &str) {
    assert_eq!(map.mapped.len() + map.unmapped.len(), 38, "{what}");
    let got: Vec<(&str, &str, f32)> = map.mapped.iter().map(|m| (m.channel.as_str(), m.target_name.as_str(), m.factor)).collect();
    let mut want = MAPPED.to_vec();
    want.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mut got_sorted = got.clone();
    got_sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(got_sorted, want, "{what}: mapped channels");
    for m in &map.mapped {
        assert_eq!(mesh.target_names[m.target], m.target_name, "{what}: {}", m.channel);
    }
    let reason = |c: &str| map.unmapped.iter().find(|u| u.channel == c).map(|u| u.reason.clone());
    for c in NO_ARKIT {
        let r = reason(c).unwrap_or_else(|| panic!("{what}: {c} is mapped"));
        assert!(r.starts_with("no ARKit equivalent"), "{what}: {c}: {r}");
    }
    for (c, t) in NOT_ON_FACE {
        let r = reason(c).unwrap_or_else(|| panic!("{what}: {c} is mapped"));
        assert!(r.contains(&format!("`{t}`")) && r.contains("not on this mesh"), "{what}: {c}: {r}");
    }
    assert_eq!(map.unmapped.len(), NO_ARKIT.len() + NOT_ON_FACE.len(), "{what}");
}

#[test]
fn facegood_channels_map_onto_the_ict_and_the_built_in_face() {
    let Some((shared, c)) = facegood("facegood_channels_map") else { return };
    let ch = channels(&c);
    assert_eq!(ch.len(), 38);
    let (ict, _) = ict(&shared);
    check_map(&BlendMap::for_mesh(&ch, &ict.target_names), &ict, "ICT face");
    let (builtin, _) = default_face::load().unwrap();
    check_map(&BlendMap::for_mesh(&ch, &builtin.target_names), &builtin, "built-in face");
}

/// Skin position of a landmarks marker after posing `row`.
fn marker_after(poser: &mut BlendPoser, lm: &Landmarks, name: &str, row: &[f64]) -> [f32; 3] {
    let (mut p, mut n) = (Vec::new(), Vec::new());
    poser.pose_into(row, &mut p, &mut n).unwrap();
    let m = lm.marker(name).unwrap();
    p[m.primitive][m.vertex]
}

#[test]
fn the_jaw_channel_opens_the_ict_chin_and_a_zero_frame_is_neutral() {
    let Some((shared, c)) = facegood("jaw_channel") else { return };
    let ch = channels(&c);
    let (mesh, lm) = ict(&shared);
    let mut poser = BlendPoser::new(mesh.clone(), &ch, &BTreeMap::new()).unwrap();
    let jaw = ch.iter().position(|c| c == "mouth_stretch_c").unwrap();
    // A zero frame: every position exactly the neutral one.
    let (mut p, mut n) = (Vec::new(), Vec::new());
    poser.pose_into(&vec![0.0; ch.len()], &mut p, &mut n).unwrap();
    for (pi, prim) in mesh.primitives.iter().enumerate() {
        assert_eq!(p[pi], prim.positions_m, "primitive {pi} moved on a zero frame");
    }
    // tooth_d_d at 1 (its largest value in the corpus) moves no skin: it is not the jaw.
    let mut row = vec![0.0; ch.len()];
    row[ch.iter().position(|c| c == "tooth_d_d").unwrap()] = 1.0;
    poser.pose_into(&row, &mut p, &mut n).unwrap();
    assert_eq!(p[0], mesh.primitives[0].positions_m);
    let neutral = lm.marker("chin_lower").unwrap().position_m;
    let mut drop_m = Vec::new();
    for w in [0.35, 0.7056] {
        let mut row = vec![0.0; ch.len()];
        row[jaw] = w;
        let q = marker_after(&mut poser, &lm, "chin_lower", &row);
        drop_m.push(neutral[1] - q[1]);
    }
    // 0.7056: the largest mouth_stretch_c of the corpus (1114_2_01 at 7.03 s).
    eprintln!("chin_lower drop: {:.1} mm at 0.35, {:.1} mm at 0.7056", drop_m[0] * 1e3, drop_m[1] * 1e3);
    assert!((0.008..0.035).contains(&drop_m[1]), "chin drop {} m at the widest opening", drop_m[1]);
    // Morphs are linear in the weight.
    assert!((drop_m[1] / drop_m[0] - 0.7056 / 0.35).abs() < 1e-3, "{drop_m:?}");
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// Every take of facegood drives the ICT face: the chin's drop follows
/// `mouth_stretch_c` (the jaw channel) in every take, and in the take with
/// the most smiling (1114_3_15, RMS `mouth_lipCornerPull_l` 0.074) the left
/// lip corner's motion along the `mouthSmile_L` direction follows
/// `mouth_lipCornerPull_l` (the jaw, pucker and funnel move the corner too,
/// hence the lower bar). Measured: chin r 0.986 to 0.998; corner r 0.54.
#[test]
fn measured_curves_move_the_mouth_with_the_channel_values() {
    let Some((shared, c)) = facegood("measured_curves") else { return };
    let (mesh, lm) = ict(&shared);
    let corner = lm.marker("lip_corner_left").unwrap();
    let smile_dir = mesh.primitives[0].targets[mesh.target_index("mouthSmile_L").unwrap()].position_deltas_m[corner.vertex];
    let len = smile_dir.iter().map(|v| v * v).sum::<f32>().sqrt();
    assert!(len > 0.003, "the smile target barely moves the lip corner: {len} m");
    let chin0 = lm.marker("chin_lower").unwrap().position_m;
    for u in &c.utterances {
        let track = c.load_track(u).unwrap();
        let mut poser = BlendPoser::new(mesh.clone(), &track.columns, &BTreeMap::new()).unwrap();
        let col = |n: &str| track.columns.iter().position(|c| c == n).unwrap();
        let (smile, jaw) = (col("mouth_lipCornerPull_l"), col("mouth_stretch_c"));
        let (mut smile_v, mut along, mut jaw_v, mut chin_dy) = (vec![], vec![], vec![], vec![]);
        for f in (0..track.frames()).step_by(3) {
            let row = track.row(f);
            let p = marker_after(&mut poser, &lm, "lip_corner_left", row);
            let d: f32 = (0..3).map(|k| (p[k] - corner.position_m[k]) * smile_dir[k]).sum::<f32>() / len;
            let chin = marker_after(&mut poser, &lm, "chin_lower", row);
            smile_v.push(row[smile]);
            along.push(f64::from(d));
            jaw_v.push(row[jaw]);
            chin_dy.push(f64::from(chin0[1] - chin[1]));
        }
        let r_chin = pearson(&jaw_v, &chin_dy);
        eprintln!("{}: r(mouth_stretch_c, chin drop) = {r_chin:.3}, r(lipCornerPull_l, corner along smile) = {:.3}", u.id, pearson(&smile_v, &along));
        assert!(r_chin > 0.95, "{}: the chin's drop does not follow the jaw channel: r = {r_chin}", u.id);
        if u.id == "1114_3_15" {
            let r = pearson(&smile_v, &along);
            assert!(r > 0.4, "the left lip corner does not move with lipCornerPull_l: r = {r}");
        }
    }
}

fn run(args: &[&OsStr]) -> (i32, String, String) {
    common::run_talkface(args)
}

#[test]
fn rig_lists_every_channel_and_the_unmapped_ones() {
    let Some((shared, _)) = facegood("rig_table") else { return };
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("t.json");
    let corpus = shared.join("data/facegood");
    let mesh = shared.join("meshes/ict-face/face.glb");
    let (code, out, err) =
        run(&["rig".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--mesh".as_ref(), mesh.as_os_str(), "--json".as_ref(), json.as_os_str()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.lines().next().unwrap().contains("15 mapped onto 11 of its 12 morph targets, 23 unmapped"), "{out}");
    for c in NO_ARKIT.iter().chain(NOT_ON_FACE.iter().map(|(c, _)| c)) {
        assert!(out.lines().any(|l| l.starts_with(c) && l.contains("unmapped: ")), "{c} not listed as unmapped:\n{out}");
    }
    for (c, t, _) in MAPPED {
        assert!(out.lines().any(|l| l.starts_with(c) && l.contains(t)), "{c} -> {t} missing:\n{out}");
    }
    assert!(out.contains("targets no channel drives: mouthClose"), "{out}");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["mapped"].as_array().unwrap().len(), 15);
    assert_eq!(doc["unmapped"].as_array().unwrap().len(), 23);
    // Never overwritten without --force.
    let (code, _, err) =
        run(&["rig".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--json".as_ref(), json.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

/// A tiny blendshape corpus written here: one take, channels `mouth_oh_c`
/// and `jawOpen`, with `[blendshapes]` text appended to the manifest.
fn tiny_weight_corpus(dir: &Path, extra: &str) -> PathBuf {
    let c = dir.join("tiny");
    std::fs::create_dir_all(c.join("audio")).unwrap();
    std::fs::create_dir_all(c.join("tracks")).unwrap();
    let rate = 16000;
    let samples: Vec<f32> = (0..16000).map(|i| 0.1 * (i as f32 * 0.05).sin()).collect();
    talkface::audio::write_wav_i16(&c.join("audio/a.wav"), &talkface::audio::Signal::new(samples, rate)).unwrap();
    let mut csv = String::from("time_s,mouth_oh_c,jawOpen\n");
    for k in 0..30 {
        csv += &format!("{:.6},{},{}\n", k as f64 / 30.0, (k as f64 / 29.0), 0.0);
    }
    std::fs::write(c.join("tracks/a.csv"), csv).unwrap();
    let toml = format!(
        "name = \"tiny\"\nframe_rate_hz = 30.0\nunits = \"weight\"\n{extra}\n[[utterance]]\nid = \"a\"\nspeaker = \"S\"\nsentence = \"a\"\ntake = 1\n"
    );
    std::fs::write(c.join("corpus.toml"), toml).unwrap();
    c
}

#[test]
fn a_corpus_blendshapes_table_overrides_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let c = tiny_weight_corpus(dir.path(), "[blendshapes]\nmouth_oh_c = { target = \"jawOpen\", factor = 0.5 }\njawOpen = \"\"\nno_such = \"mouthFunnel\"\n");
    let corpus = Corpus::open(&c).unwrap();
    let (mesh, _) = default_face::load().unwrap();
    let ch = channels(&corpus);
    let map = BlendMap::for_mesh_with(&ch, &mesh.target_names, &corpus.blendshapes);
    assert_eq!(map.mapped.len(), 1);
    assert_eq!((map.mapped[0].channel.as_str(), map.mapped[0].target_name.as_str(), map.mapped[0].factor), ("mouth_oh_c", "jawOpen", 0.5));
    assert!(map.unmapped[0].channel == "jawOpen" && map.unmapped[0].reason.contains("[blendshapes]"), "{:?}", map.unmapped);
    assert_eq!(map.unused_overrides, ["no_such"]);
    let w = map.weights(&[0.8, 1.0]).unwrap();
    assert_eq!(w[mesh.target_index("jawOpen").unwrap()], 0.4);
    let (code, out, err) = run(&["rig".as_ref(), "--corpus".as_ref(), c.as_os_str()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("[blendshapes]") && out.contains("`no_such` is not a channel"), "{out}");
    // A bad entry: one line naming the manifest, exit 2.
    let bad = tiny_weight_corpus(&dir.path().join("bad"), "[blendshapes]\nmouth_oh_c = { target = \"jawOpen\", factor = nan }\n");
    let (code, _, err) = run(&["rig".as_ref(), "--corpus".as_ref(), bad.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("corpus.toml") && err.contains("mouth_oh_c") && !err.contains("panicked"), "{err}");
}

#[cfg(feature = "viewer")]
/// Mean absolute RGB difference (0..255) of two images inside a box given in fractions of the size.
#[cfg(feature = "viewer")]
fn mean_diff(a: &talkface::image::Image, b: &talkface::image::Image, x: (f32, f32), y: (f32, f32)) -> f64 {
    let (w, h) = (a.width as usize, a.height as usize);
    let (x0, x1) = ((x.0 * w as f32) as usize, (x.1 * w as f32) as usize);
    let (y0, y1) = ((y.0 * h as f32) as usize, (y.1 * h as f32) as usize);
    let mut sum = 0.0;
    for r in y0..y1 {
        for c in x0..x1 {
            let i = 4 * (r * w + c);
            sum += (0..3).map(|k| (f64::from(a.rgba[i + k]) - f64::from(b.rgba[i + k])).abs()).sum::<f64>() / 3.0;
        }
    }
    sum / ((x1 - x0) * (y1 - y0)) as f64
}

/// `talkface render` of facegood frames on the ICT face: frame 211 of
/// 1114_2_01 (the corpus's widest jaw opening) against frame 0 (every
/// channel 0, the neutral): they differ in the mouth region and nowhere above
/// the nose (the camera is the same: it frames what the mapped targets move).
#[cfg(feature = "viewer")]
#[test]
fn render_of_a_facegood_frame_opens_the_mouth() {
    let Some((shared, _)) = facegood("render_facegood") else { return };
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let tracks = shared.join("data/facegood/tracks/1114_2_01.csv");
    let mesh = shared.join("meshes/ict-face/face.glb");
    let mut images = Vec::new();
    for frame in ["0", "211"] {
        let png = dir.path().join(format!("f{frame}.png"));
        let (code, out, err) = run(&[
            "render".as_ref(), "--tracks".as_ref(), tracks.as_os_str(), "--mesh".as_ref(), mesh.as_os_str(),
            "--frame".as_ref(), frame.as_ref(), "--size".as_ref(), "320x240".as_ref(), "--out".as_ref(), png.as_os_str(),
        ]);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains("morph weights of 15 channels, 23 unmapped"), "{out}");
        // Each unmapped channel is noted once.
        assert_eq!(err.lines().filter(|l| l.starts_with("talkface: note: channel `")).count(), 23, "{err}");
        assert_eq!(err.matches("`tooth_d_d`").count(), 1, "{err}");
        images.push(talkface::image::Image::read_png(&png).unwrap());
    }
    let mouth = mean_diff(&images[0], &images[1], (0.4, 0.6), (0.5, 0.75));
    let brow = mean_diff(&images[0], &images[1], (0.0, 1.0), (0.0, 0.3));
    eprintln!("mean |difference| open vs neutral: mouth box {mouth:.2}, top 30% {brow:.3} (of 255)");
    // Measured 2026-12-17 on lavapipe: the mouth box differs by tens of levels; the top not at all.
    assert!(mouth > 8.0, "the mouth region barely changed: {mouth}");
    assert!(brow < 0.05, "the face changed above the nose: {brow}");
}

/// The viewer on facegood (no model) with the ICT face: the face is posed by
/// weights (no error in the pane) and the unmapped channels are one label.
#[cfg(feature = "viewer")]
#[test]
fn the_viewer_poses_a_blendshape_corpus_by_weights() {
    use egui_kittest::kittest::Queryable;
    let Some((shared, _)) = facegood("viewer_facegood") else { return };
    if !common::gpu_available(1) {
        return;
    }
    let options = talkface::ui::ViewerOptions {
        corpus: Some(shared.join("data/facegood")),
        utterance: Some("1114_3_16".into()),
        mesh: Some(shared.join("meshes/ict-face/face.glb")),
        muted: true,
        ..Default::default()
    };
    let mut h = common::viewer::app_harness(options, true);
    h.state_mut().clock_mut().freeze(std::time::Instant::now());
    h.run();
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    assert_eq!(h.state().view().unwrap().marker_units.as_deref(), Some("weight"));
    assert!(h.query_by_label_contains("face view:").is_none(), "the face pane shows an error instead of the face");
    let label = h.query_by_label_contains("channels not shown on this face").expect("no label names the unmapped channels");
    let text = format!("{label:?}");
    assert!(text.contains("23 of 38") && text.contains("tooth_d_d"), "{text}");
    // The window as drawn at the take's widest opening (12.73 s), to look
    // at (not compared: no golden for shared data).
    h.state_mut().seek(12.7333);
    h.run();
    assert!(h.query_by_label_contains("face view:").is_none(), "the face pane shows an error at 12.73 s");
    let image = h.render().unwrap();
    let png = std::env::temp_dir().join("talkface_blend_viewer.png");
    talkface::image::Image { width: image.width(), height: image.height(), rgba: image.into_raw() }.write_png(&png).unwrap();
    eprintln!("viewer window: {}", png.display());
}

/// A model trained on facegood's training takes predicts weights, and
/// `talkface render --model --audio` poses the face by them: the neural and
/// linear panes at the test take's widest measured opening (12.73 s of
/// 1114_3_16) differ from the same panes at 0.5 s (before the speech) in the
/// mouth region and not above the nose.
#[cfg(feature = "viewer")]
#[test]
fn render_poses_the_face_by_predicted_weights() {
    use talkface::corpus::HoldOut;
    let Some((shared, c)) = facegood("render_predicted") else { return };
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut f = talkface::features::FeatureConfig::default();
    f.frame_rate_hz = c.frame_rate_hz;
    let data = talkface::pipeline::SpeakerData::load(&c, "P1", &f, HoldOut::Largest).unwrap();
    let model = talkface::model::TrainParams::default().fit(&data.train_set().unwrap(), &talkface::model::Quiet).unwrap();
    assert_eq!(model.meta.units, "weight");
    let m = dir.path().join("p1.tfmodel");
    model.save(&m).unwrap();
    let wav = shared.join("data/facegood/audio/1114_3_16.wav");
    let mesh = shared.join("meshes/ict-face/face.glb");
    let mut images = Vec::new();
    for t in ["0.5", "12.7333"] {
        let png = dir.path().join(format!("t{t}.png"));
        let (code, out, err) = run(&[
            "render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--mesh".as_ref(), mesh.as_os_str(),
            "--time".as_ref(), t.as_ref(), "--size".as_ref(), "480x240".as_ref(), "--out".as_ref(), png.as_os_str(),
        ]);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains("neural | linear") && out.contains("morph weights of 15 channels"), "{out}");
        images.push(talkface::image::Image::read_png(&png).unwrap());
    }
    // Measured: neural 7.4 levels, linear 1.5 (the linear estimate already
    // parts the lips at 0.5 s, in silence, as the PNGs show), top 0.001.
    for (pane, x, min) in [("neural", (0.2, 0.3), 3.0), ("linear", (0.7, 0.8), 0.5)] {
        let mouth = mean_diff(&images[0], &images[1], x, (0.5, 0.75));
        let top = mean_diff(&images[0], &images[1], (0.0, 1.0), (0.0, 0.3));
        eprintln!("{pane}: mean |difference| 12.73 s vs 0.5 s: mouth box {mouth:.2}, top 30% {top:.3}");
        assert!(mouth > min, "{pane}: the predicted weights barely move the mouth: {mouth}");
        assert!(top < 0.05, "{pane}: the face changed above the nose: {top}");
    }
}
