//! C3D marker files: written here by hand from the C3D specification (not by
//! the crate that reads them), read through the corpus reader.

use std::path::Path;

use talkface::corpus::c3d::read_c3d;
use talkface::corpus::Corpus;

/// One parameter record (Intel byte order). `kind`: -1 char, 2 int16, 4 float.
fn param(group: i8, name: &str, kind: i8, dims: &[u8], data: &[u8], last: bool) -> Vec<u8> {
    let mut body = Vec::new();
    body.push(kind as u8);
    body.push(dims.len() as u8);
    body.extend_from_slice(dims);
    body.extend_from_slice(data);
    body.push(0); // no description
    let mut v = vec![name.len() as u8, group as u8];
    v.extend_from_slice(name.as_bytes());
    let offset: i16 = if last { 0 } else { (2 + body.len()) as i16 };
    v.extend_from_slice(&offset.to_le_bytes());
    v.extend_from_slice(&body);
    v
}

fn group(id: i8, name: &str) -> Vec<u8> {
    let mut v = vec![name.len() as u8, (-id) as u8];
    v.extend_from_slice(name.as_bytes());
    v.extend_from_slice(&3i16.to_le_bytes());
    v.push(0);
    v
}

/// A float-format C3D with `labels` points over `frames` frames at `rate`;
/// `point(f, m)` gives the position or None for an unseen point.
pub fn write_c3d(path: &Path, labels: &[&str], frames: usize, rate: f32, point: impl Fn(usize, usize) -> Option<[f32; 3]>) {
    let n = labels.len();
    let label_len = labels.iter().map(|l| l.len()).max().unwrap().max(4);
    let mut params = vec![0x01, 0x50, 0, 84]; // block count patched below; 84 = Intel
    params.extend(group(1, "POINT"));
    params.extend(param(1, "USED", 2, &[], &(n as i16).to_le_bytes(), false));
    params.extend(param(1, "FRAMES", 2, &[], &(frames as i16).to_le_bytes(), false));
    params.extend(param(1, "SCALE", 4, &[], &(-1.0f32).to_le_bytes(), false));
    params.extend(param(1, "RATE", 4, &[], &rate.to_le_bytes(), false));
    let mut chars = Vec::new();
    for l in labels {
        let mut b = l.as_bytes().to_vec();
        b.resize(label_len, b' ');
        chars.extend(b);
    }
    params.extend(param(1, "LABELS", -1, &[label_len as u8, n as u8], &chars, false));
    params.extend(param(1, "UNITS", -1, &[2], b"mm", false));
    params.extend(group(2, "ANALOG"));
    params.extend(param(2, "USED", 2, &[], &0i16.to_le_bytes(), false));
    params.extend(param(2, "RATE", 4, &[], &rate.to_le_bytes(), true));
    let blocks = params.len().div_ceil(512);
    params[2] = blocks as u8;
    let data_start = 2 + blocks;
    params.resize(blocks * 512, 0);

    let mut header = vec![0u8; 512];
    header[0] = 2;
    header[1] = 0x50;
    header[2..4].copy_from_slice(&(n as u16).to_le_bytes());
    header[4..6].copy_from_slice(&0u16.to_le_bytes());
    header[6..8].copy_from_slice(&1u16.to_le_bytes());
    header[8..10].copy_from_slice(&(frames as u16).to_le_bytes());
    header[10..12].copy_from_slice(&10u16.to_le_bytes());
    header[12..16].copy_from_slice(&(-1.0f32).to_le_bytes());
    header[16..18].copy_from_slice(&(data_start as u16).to_le_bytes());
    header[18..20].copy_from_slice(&0u16.to_le_bytes());
    header[20..24].copy_from_slice(&rate.to_le_bytes());

    let mut data = Vec::new();
    for f in 0..frames {
        for m in 0..n {
            let (p, resid) = match point(f, m) {
                Some(p) => (p, 0.0f32),
                None => ([0.0; 3], -1.0f32),
            };
            for v in p {
                data.extend_from_slice(&v.to_le_bytes());
            }
            data.extend_from_slice(&resid.to_le_bytes());
        }
    }
    data.resize(data.len().div_ceil(512) * 512, 0);
    let mut bytes = header;
    bytes.extend(params);
    bytes.extend(data);
    std::fs::write(path, bytes).unwrap();
}

fn position(f: usize, m: usize) -> Option<[f32; 3]> {
    if m == 1 && (10..13).contains(&f) {
        return None;
    }
    let t = f as f32 / 100.0;
    Some([m as f32 * 10.0 + t, -(m as f32) + 2.0 * t, 0.5 * m as f32 - t])
}

#[test]
fn reads_points_rate_and_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("take.c3d");
    write_c3d(&p, &["UL", "LL", "JAW"], 50, 100.0, position);
    let (track, info) = read_c3d(&p).unwrap();
    assert_eq!(info.frame_rate_hz, 100.0);
    assert_eq!(info.units, "mm");
    assert_eq!(track.frames(), 50);
    assert_eq!(track.columns[..6], ["UL_x", "UL_y", "UL_z", "LL_x", "LL_y", "LL_z"]);
    assert_eq!(track.sources.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), ["UL", "LL", "JAW"]);
    assert!((track.times_s[49] - 0.49).abs() < 1e-12);
    for f in 0..50 {
        for m in 0..3 {
            let row = track.row(f);
            match position(f, m) {
                Some(want) => {
                    for a in 0..3 {
                        assert!((row[m * 3 + a] - want[a] as f64).abs() < 1e-6, "frame {f} marker {m}");
                    }
                }
                None => assert!(row[m * 3..m * 3 + 3].iter().all(|v| v.is_nan())),
            }
        }
    }
}

#[test]
fn corpus_with_c3d_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("audio")).unwrap();
    std::fs::create_dir_all(d.join("tracks")).unwrap();
    for id in ["u1", "u2"] {
        let s = talkface::audio::speechlike(0.6, 16_000);
        talkface::audio::write_wav_i16(&d.join("audio").join(format!("{id}.wav")), &s).unwrap();
        write_c3d(&d.join("tracks").join(format!("{id}.c3d")), &["UL", "LL", "JAW"], 60, 100.0, position);
    }
    std::fs::write(
        d.join("corpus.toml"),
        "name = \"c3d\"\nframe_rate_hz = 100.0\nunits = \"mm\"\n[regions]\nlips = [\"UL\", \"LL\"]\nchin = [\"JAW\"]\n\
         [[utterance]]\nid = \"u1\"\nspeaker = \"A\"\nsentence = \"s\"\ntake = 1\n\
         [[utterance]]\nid = \"u2\"\nspeaker = \"A\"\nsentence = \"s\"\ntake = 2\n",
    )
    .unwrap();
    let corpus = Corpus::open(d).unwrap();
    let track = corpus.load_track(&corpus.utterances[1]).unwrap();
    assert_eq!(track.frames(), 60);
    assert!(track.row(11)[3].is_nan());

    // A corrupt C3D is an error naming the file, not a panic.
    let bad = d.join("tracks").join("u2.c3d");
    let mut bytes = std::fs::read(&bad).unwrap();
    bytes.truncate(700);
    std::fs::write(&bad, &bytes).unwrap();
    let e = corpus.load_track(&corpus.utterances[1]).unwrap_err().to_string();
    assert!(e.contains("u2.c3d"), "{e}");
}
