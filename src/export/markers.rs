//! Marker trajectories out, for motion-capture and Python tools: C3D
//! (float point data, Intel byte order, as Vicon and Qualisys write it),
//! OpenSim's TRC, and NPY (frames × 3N float32) with a JSON sidecar.
//! Every format holds the markers in the corpus's units and axes, as the
//! tracks CSV does; a missing coordinate (NaN) is a missing point (C3D:
//! residual −1; TRC: empty cells; NPY: NaN).

use std::io::Write;
use std::path::Path;

use super::{ExportError, Motion};

/// The most frames a C3D header counts (a 16-bit word): 18 min at 60/s.
pub const C3D_MAX_FRAMES: usize = 65_535;

/// The marker names of `columns` (`UL_x, UL_y, UL_z, …` → `UL, …`); an
/// error unless they come in x, y, z triples.
pub fn marker_names(columns: &[String]) -> Result<Vec<String>, String> {
    if columns.is_empty() || columns.len() % 3 != 0 {
        return Err(format!("{} columns are not x, y, z triples of markers", columns.len()));
    }
    columns
        .chunks(3)
        .map(|c| {
            let stem = c[0].strip_suffix("_x").ok_or_else(|| format!("column `{}` is not a marker's `_x`", c[0]))?;
            if c[1] != format!("{stem}_y") || c[2] != format!("{stem}_z") {
                return Err(format!("columns `{}`, `{}`, `{}` are not one marker's x, y, z", c[0], c[1], c[2]));
            }
            Ok(stem.to_string())
        })
        .collect()
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> ExportError + '_ {
    move |error| ExportError::Io { path: path.to_path_buf(), error }
}

/// OpenSim's TRC (`PathFileType 4`): tab-separated, frame numbers from 1,
/// times from the motion's first frame time.
pub fn write_trc(motion: &Motion, path: &Path) -> Result<(), ExportError> {
    let names = marker_names(&motion.columns).map_err(|msg| ExportError::Usage(msg))?;
    let file_name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (frames, rate) = (motion.frames(), motion.frame_rate_hz);
    crate::io::write_atomic(path, |w| {
        writeln!(w, "PathFileType\t4\t(X/Y/Z)\t{file_name}")?;
        writeln!(w, "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames")?;
        writeln!(w, "{rate}\t{rate}\t{frames}\t{}\t{}\t{rate}\t1\t{frames}", names.len(), motion.units)?;
        let header: Vec<String> = names.iter().map(|n| format!("{n}\t\t")).collect();
        writeln!(w, "Frame#\tTime\t{}", header.join("\t").trim_end_matches('\t'))?;
        let axes: Vec<String> = (1..=names.len()).map(|k| format!("X{k}\tY{k}\tZ{k}")).collect();
        writeln!(w, "\t\t{}", axes.join("\t"))?;
        writeln!(w)?;
        for f in 0..frames {
            write!(w, "{}\t{}", f + 1, motion.times_s[f])?;
            for v in motion.row(f) {
                if v.is_finite() { write!(w, "\t{v}")? } else { write!(w, "\t")? }
            }
            writeln!(w)?;
        }
        Ok(())
    })
    .map_err(io_err(path))
}

/// NPY version 1.0 of the frames × columns matrix as little-endian float32,
/// and `<stem>.json` beside it: the column names, units, frame rate, frame
/// times and where the motion came from.
pub fn write_npy(motion: &Motion, path: &Path) -> Result<(), ExportError> {
    let (frames, cols) = (motion.frames(), motion.columns.len());
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({frames}, {cols}), }}");
    // Magic (6) + version (2) + header length (2) + dict + padding + '\n', a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    let header = format!("{dict}{}\n", " ".repeat(unpadded.div_ceil(64) * 64 - unpadded));
    let mut bytes = Vec::with_capacity(10 + header.len() + 4 * frames * cols);
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in &motion.data {
        bytes.extend_from_slice(&(*v as f32).to_le_bytes());
    }
    let sidecar = path.with_extension("json");
    let meta = serde_json::json!({
        "format": "talkface markers",
        "npy": path.file_name().map(|n| n.to_string_lossy().into_owned()),
        "shape": [frames, cols],
        "columns": motion.columns,
        "units": motion.units,
        "frame_rate_hz": motion.frame_rate_hz,
        "times_s": motion.times_s,
        "source": motion.source,
    });
    let text = serde_json::to_string_pretty(&meta).map_err(|e| ExportError::Usage(e.to_string()))? + "\n";
    crate::io::write_bytes_atomic(&sidecar, text.as_bytes()).map_err(io_err(&sidecar))?;
    crate::io::write_bytes_atomic(path, &bytes).map_err(io_err(path))
}

/// C3D with float point data (scale −1), Intel byte order, no analog
/// channels: POINT:USED, FRAMES, SCALE, RATE, DATA_START, UNITS, LABELS
/// and DESCRIPTIONS, and ANALOG:USED 0. A missing point is written as
/// 0, 0, 0 with residual −1, as the standard says.
pub fn write_c3d(motion: &Motion, path: &Path) -> Result<(), ExportError> {
    let names = marker_names(&motion.columns).map_err(ExportError::Usage)?;
    if motion.frames() > C3D_MAX_FRAMES {
        return Err(ExportError::Usage(format!(
            "{} frames: a C3D header counts at most {C3D_MAX_FRAMES} (18 min at 60/s); export a shorter stretch",
            motion.frames()
        )));
    }
    // POINT:LABELS's dimensions are bytes: at most 255 labels of 255 characters.
    if names.len() > 255 || names.iter().any(|n| n.len() > 255) {
        return Err(ExportError::Usage(format!("{} markers (or a name over 255 characters): C3D labels hold at most 255", names.len())));
    }
    let bytes = c3d_bytes(motion, &names);
    crate::io::write_bytes_atomic(path, &bytes).map_err(io_err(path))
}

const C3D_BLOCK: usize = 512;

fn c3d_bytes(motion: &Motion, names: &[String]) -> Vec<u8> {
    let (frames, points) = (motion.frames(), names.len());
    let params = c3d_parameters(motion, names, 0);
    let param_blocks = (params.len() + 4).div_ceil(C3D_BLOCK);
    let data_start = 2 + param_blocks;
    // The parameter section again, now that DATA_START is known (same length).
    let params = c3d_parameters(motion, names, data_start);
    let mut out = c3d_header(points, frames, motion.frame_rate_hz as f32, data_start);
    out.extend_from_slice(&[0x01, 0x50, param_blocks as u8, 84]);
    out.extend_from_slice(&params);
    out.resize((data_start - 1) * C3D_BLOCK, 0);
    for f in 0..frames {
        for xyz in motion.row(f).chunks(3) {
            let present = xyz.iter().all(|v| v.is_finite());
            for v in xyz {
                let v = if present { *v as f32 } else { 0.0 };
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&(if present { 0.0f32 } else { -1.0 }).to_le_bytes());
        }
    }
    out.resize(out.len().div_ceil(C3D_BLOCK) * C3D_BLOCK, 0);
    out
}

fn c3d_header(points: usize, frames: usize, rate_hz: f32, data_start: usize) -> Vec<u8> {
    let mut h = vec![0u8; C3D_BLOCK];
    let mut word = |at: usize, v: u16| h[2 * at..2 * at + 2].copy_from_slice(&v.to_le_bytes());
    word(0, 0x5002); // parameters at block 2, key 0x50
    word(1, points as u16);
    word(2, 0); // analog measurements per frame
    word(3, 1); // first frame
    word(4, frames.max(1) as u16); // last frame
    word(5, 10); // maximum interpolation gap
    word(8, data_start as u16);
    word(9, 0); // analog samples per frame
    h[12..16].copy_from_slice(&(-1.0f32).to_le_bytes()); // scale: negative = float data
    h[20..24].copy_from_slice(&rate_hz.to_le_bytes());
    h
}

/// The groups and parameters (without the 4-byte section header).
fn c3d_parameters(motion: &Motion, names: &[String], data_start: usize) -> Vec<u8> {
    let mut p = Vec::new();
    let label_len = names.iter().map(|n| n.len()).max().unwrap_or(1).clamp(1, 255);
    let descriptions: Vec<String> = names.iter().map(|_| "talkface export".to_string()).collect();
    group(&mut p, 1, "POINT", "3-D point parameters");
    param_i16(&mut p, 1, "USED", names.len() as i16);
    param_i16(&mut p, 1, "FRAMES", motion.frames().min(u16::MAX as usize) as u16 as i16);
    param_f32(&mut p, 1, "SCALE", -1.0);
    param_f32(&mut p, 1, "RATE", motion.frame_rate_hz as f32);
    param_i16(&mut p, 1, "DATA_START", data_start as i16);
    param_chars(&mut p, 1, "UNITS", &[motion.units.clone()], motion.units.len().max(1));
    param_chars(&mut p, 1, "LABELS", names, label_len);
    param_chars(&mut p, 1, "DESCRIPTIONS", &descriptions, "talkface export".len());
    group(&mut p, 2, "ANALOG", "Analog data parameters");
    param_i16(&mut p, 2, "USED", 0);
    // ANALOG:RATE 0: no analog samples per frame (py-c3d checks RATE / POINT:RATE against the header).
    let last = param_f32(&mut p, 2, "RATE", 0.0);
    // The last item's "offset to the next" of 0 ends the section.
    p[last..last + 2].copy_from_slice(&[0, 0]);
    p
}

/// One group or parameter: name length, id (negative for a group), name,
/// the offset from this word to the next item, then `body`. Returns where
/// the offset word is.
fn item(p: &mut Vec<u8>, id: i8, name: &str, body: &[u8]) -> usize {
    p.push(name.len() as u8);
    p.push(id as u8);
    p.extend_from_slice(name.as_bytes());
    let at = p.len();
    p.extend_from_slice(&((2 + body.len()) as u16).to_le_bytes());
    p.extend_from_slice(body);
    at
}

fn with_description(mut body: Vec<u8>, description: &str) -> Vec<u8> {
    body.push(description.len() as u8);
    body.extend_from_slice(description.as_bytes());
    body
}

fn group(p: &mut Vec<u8>, id: i8, name: &str, description: &str) -> usize {
    item(p, -id, name, &with_description(Vec::new(), description))
}

fn param_i16(p: &mut Vec<u8>, group: i8, name: &str, v: i16) -> usize {
    let mut body = vec![2u8, 0];
    body.extend_from_slice(&v.to_le_bytes());
    item(p, group, name, &with_description(body, ""))
}

fn param_f32(p: &mut Vec<u8>, group: i8, name: &str, v: f32) -> usize {
    let mut body = vec![4u8, 0];
    body.extend_from_slice(&v.to_le_bytes());
    item(p, group, name, &with_description(body, ""))
}

/// A character parameter: one string (`values.len() == 1`, dimensions
/// [len]) or a column of strings (dimensions [len, count]), space-padded.
fn param_chars(p: &mut Vec<u8>, group: i8, name: &str, values: &[String], len: usize) -> usize {
    let mut body = vec![0xFF]; // −1: characters
    if values.len() == 1 && name == "UNITS" {
        body.extend_from_slice(&[1, len as u8]);
    } else {
        body.extend_from_slice(&[2, len as u8, values.len() as u8]);
    }
    for v in values {
        let mut s: Vec<u8> = v.bytes().take(len).collect();
        s.resize(len, b' ');
        body.extend_from_slice(&s);
    }
    item(p, group, name, &with_description(body, ""))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion() -> Motion {
        Motion {
            columns: ["UL_x", "UL_y", "UL_z", "JAW_x", "JAW_y", "JAW_z"].map(String::from).to_vec(),
            units: "mm".into(),
            frame_rate_hz: 60.0,
            times_s: vec![0.0, 1.0 / 60.0, 2.0 / 60.0],
            data: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 1.5, f64::NAN, 3.5, 4.5, 5.5, 6.5, -1.0, -2.0, -3.0, 40.0, 50.0, 60.0],
            source: "test".into(),
        }
    }

    #[test]
    fn c3d_reads_back_through_the_project_reader() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.c3d");
        write_c3d(&motion(), &path).unwrap();
        let (t, info) = crate::corpus::c3d::read_c3d(&path).unwrap();
        assert_eq!(t.columns, motion().columns);
        assert_eq!(info.frame_rate_hz, 60.0);
        assert_eq!(info.units, "mm");
        let m = motion();
        for (a, b) in t.data.iter().zip(&m.data) {
            // A point with any coordinate missing is missing whole.
            assert!((a - b).abs() < 1e-6 || (a.is_nan() && (b.is_nan() || (m.data[6..9].contains(b)))), "{a} vs {b}");
        }
        assert!(t.row(1)[0].is_nan() && t.row(1)[3] == 4.5);
    }

    #[test]
    fn npy_header_is_aligned_and_holds_the_shape() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.npy");
        write_npy(&motion(), &path).unwrap();
        let b = std::fs::read(&path).unwrap();
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(header.contains("'shape': (3, 6)") && header.ends_with('\n'), "{header}");
        assert_eq!(b.len(), 10 + hlen + 4 * 18);
        let side: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("m.json")).unwrap()).unwrap();
        assert_eq!(side["columns"][3], "JAW_x");
    }

    #[test]
    fn marker_names_need_triples() {
        assert_eq!(marker_names(&motion().columns).unwrap(), ["UL", "JAW"]);
        assert!(marker_names(&["a_x".into(), "a_y".into()]).is_err());
        assert!(marker_names(&["a_x".into(), "b_y".into(), "a_z".into()]).is_err());
    }
}
