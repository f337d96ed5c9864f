//! ARKit blendshape curves: Live Link Face's CSV (what Unreal, Blender and
//! Unity read from an iPhone take) and Audio2Face's JSON export.
//!
//! # Names
//!
//! A mesh target counts as an ARKit shape when
//! [`crate::animate::blendshapes::arkit_name`] spells it as one: any case,
//! the side written `_L`/`_R`, `_l`/`_r`, `Left`/`Right` or
//! `_Left`/`_Right` (`mouthSmile_L`, `mouthsmile_l` and `MouthSmileLeft`
//! are one shape). The files use Apple's spelling as Live Link Face writes
//! it: the first letter upper case, the side spelt out (`mouthSmile_L` →
//! `MouthSmileLeft`), in the order of [`LIVE_LINK_SHAPES`]. Shapes the mesh
//! lacks are 0, as are the head and eye rotations.
//!
//! # Weights
//!
//! One row per face frame at the corpus frame rate, the timecode from 0.
//! Each weight is clamped to [0, 1], the range ARKit defines (NNLS weights
//! are ≥ 0 but may pass 1 where markers move further than a shape).

use std::io::Write;
use std::path::Path;

use super::ExportError;

/// The 52 ARKit shapes in the order Live Link Face writes them.
pub const LIVE_LINK_SHAPES: [&str; 52] = [
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft", "EyeSquintLeft", "EyeWideLeft",
    "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight", "EyeLookOutRight", "EyeLookUpRight", "EyeSquintRight",
    "EyeWideRight", "JawForward", "JawRight", "JawLeft", "JawOpen", "MouthClose", "MouthFunnel", "MouthPucker", "MouthRight",
    "MouthLeft", "MouthSmileLeft", "MouthSmileRight", "MouthFrownLeft", "MouthFrownRight", "MouthDimpleLeft",
    "MouthDimpleRight", "MouthStretchLeft", "MouthStretchRight", "MouthRollLower", "MouthRollUpper", "MouthShrugLower",
    "MouthShrugUpper", "MouthPressLeft", "MouthPressRight", "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft",
    "MouthUpperUpRight", "BrowDownLeft", "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft", "BrowOuterUpRight", "CheekPuff",
    "CheekSquintLeft", "CheekSquintRight", "NoseSneerLeft", "NoseSneerRight", "TongueOut",
];

/// The head and eye rotations after the shapes in Live Link Face's CSV.
pub const LIVE_LINK_ROTATIONS: [&str; 9] =
    ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw", "RightEyePitch", "RightEyeRoll"];

/// Apple's spelling of an ARKit name in talkface's (`mouthSmile_L` →
/// `MouthSmileLeft`, `jawOpen` → `JawOpen`).
pub fn live_link_name(arkit: &str) -> String {
    let (stem, side) = match arkit.rsplit_once('_') {
        Some((s, "L")) => (s, "Left"),
        Some((s, "R")) => (s, "Right"),
        _ => (arkit, ""),
    };
    let mut c = stem.chars();
    let first = c.next().map(|f| f.to_ascii_uppercase().to_string()).unwrap_or_default();
    format!("{first}{}{side}", c.as_str())
}

/// Per-frame weights of the 52 shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct ArkitCurves {
    pub frame_rate_hz: f64,
    /// frames × 52, in [`LIVE_LINK_SHAPES`] order, each in [0, 1].
    pub weights: Vec<[f32; 52]>,
    /// Which of the 52 the mesh has (the others are 0 throughout).
    pub present: [bool; 52],
}

impl ArkitCurves {
    /// Curves from per-frame weights of a mesh's targets (`target_names`,
    /// one weight each per frame). An error naming `mesh` when no target is
    /// an ARKit shape.
    pub fn from_targets(mesh: &str, target_names: &[String], frames: &[Vec<f32>], frame_rate_hz: f64) -> Result<ArkitCurves, ExportError> {
        let slot: Vec<Option<usize>> = target_names
            .iter()
            .map(|t| {
                let apple = live_link_name(&crate::animate::blendshapes::arkit_name(t)?);
                LIVE_LINK_SHAPES.iter().position(|s| *s == apple)
            })
            .collect();
        let mut present = [false; 52];
        for s in slot.iter().flatten() {
            present[*s] = true;
        }
        if !present.iter().any(|&p| p) {
            let shown: Vec<&str> = target_names.iter().take(6).map(String::as_str).collect();
            return Err(ExportError::Usage(format!(
                "{mesh}: no morph target carries an ARKit name ({} targets{}{}); ARKit curves need targets named like `jawOpen` or `mouthSmile_L`",
                target_names.len(),
                if shown.is_empty() { "" } else { ": " },
                shown.join(", ")
            )));
        }
        let weights = frames
            .iter()
            .map(|w| {
                let mut row = [0.0f32; 52];
                for (t, s) in slot.iter().enumerate() {
                    if let (Some(s), Some(&v)) = (s, w.get(t)) {
                        row[*s] = (row[*s] + if v.is_finite() { v } else { 0.0 }).clamp(0.0, 1.0);
                    }
                }
                row
            })
            .collect();
        Ok(ArkitCurves { frame_rate_hz, weights, present })
    }

    /// Live Link Face's timecode of frame `k`: `HH:MM:SS:FF.mmm` from 0,
    /// FF the frame within its second at the frame rate.
    pub fn timecode(&self, k: usize) -> String {
        let t = k as f64 / self.frame_rate_hz;
        let whole = t.floor() as u64;
        let within = ((t - whole as f64) * self.frame_rate_hz + 1e-9).floor() as u64;
        format!("{:02}:{:02}:{:02}:{within:02}.000", whole / 3600, whole / 60 % 60, whole % 60)
    }
}

/// Live Link Face's CSV: `Timecode,BlendShapeCount,` the 52 shapes, then
/// the 9 rotations (0).
pub fn write_live_link_csv(curves: &ArkitCurves, path: &Path) -> Result<(), ExportError> {
    crate::io::write_atomic(path, |w| {
        let names: Vec<&str> = LIVE_LINK_SHAPES.iter().chain(&LIVE_LINK_ROTATIONS).copied().collect();
        writeln!(w, "Timecode,BlendShapeCount,{}", names.join(","))?;
        for (k, row) in curves.weights.iter().enumerate() {
            write!(w, "{},{}", curves.timecode(k), names.len())?;
            for v in row {
                write!(w, ",{v}")?;
            }
            for _ in LIVE_LINK_ROTATIONS {
                write!(w, ",0")?;
            }
            writeln!(w)?;
        }
        Ok(())
    })
    .map_err(|error| ExportError::Io { path: path.to_path_buf(), error })
}

/// Audio2Face's blendshape JSON: `exportFps`, `trackPath`, `numPoses`,
/// `numFrames`, `facsNames` and `weightMat` (one array of 52 per frame).
pub fn write_a2f_json(curves: &ArkitCurves, source: &str, path: &Path) -> Result<(), ExportError> {
    let doc = serde_json::json!({
        "exportFps": curves.frame_rate_hz,
        "trackPath": source,
        "numPoses": LIVE_LINK_SHAPES.len(),
        "numFrames": curves.weights.len(),
        "facsNames": LIVE_LINK_SHAPES.iter().map(|s| lower_first(s)).collect::<Vec<_>>(),
        "weightMat": curves.weights.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string(&doc).map_err(|e| ExportError::Usage(e.to_string()))? + "\n";
    crate::io::write_bytes_atomic(path, text.as_bytes()).map_err(|error| ExportError::Io { path: path.to_path_buf(), error })
}

/// Audio2Face's spelling (`MouthSmileLeft` → `mouthSmileLeft`).
fn lower_first(s: &str) -> String {
    let mut c = s.chars();
    c.next().map(|f| f.to_ascii_lowercase().to_string() + c.as_str()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_map_to_apples_spelling_and_order() {
        assert_eq!(live_link_name("mouthSmile_L"), "MouthSmileLeft");
        assert_eq!(live_link_name("jawOpen"), "JawOpen");
        // Every ARKit name talkface knows has its slot among the 52.
        for n in crate::animate::blendshapes::arkit_names() {
            assert!(LIVE_LINK_SHAPES.contains(&live_link_name(&n).as_str()), "{n}");
        }
        let names: std::collections::HashSet<_> = LIVE_LINK_SHAPES.iter().collect();
        assert_eq!(names.len(), 52);
    }

    #[test]
    fn weights_are_clamped_and_unknown_meshes_refused() {
        let targets = vec!["jawOpen".to_string(), "mouthSmileLeft".to_string(), "custom".to_string()];
        let c = ArkitCurves::from_targets("m.glb", &targets, &[vec![1.4, -0.2, 0.5], vec![0.25, 0.5, 9.0]], 60.0).unwrap();
        let jaw = LIVE_LINK_SHAPES.iter().position(|s| *s == "JawOpen").unwrap();
        let smile = LIVE_LINK_SHAPES.iter().position(|s| *s == "MouthSmileLeft").unwrap();
        assert_eq!((c.weights[0][jaw], c.weights[0][smile]), (1.0, 0.0));
        assert_eq!((c.weights[1][jaw], c.weights[1][smile]), (0.25, 0.5));
        assert_eq!(c.present.iter().filter(|&&p| p).count(), 2);
        let e = ArkitCurves::from_targets("m.glb", &["a".into()], &[vec![0.0]], 60.0).unwrap_err().to_string();
        assert!(e.starts_with("m.glb: no morph target carries an ARKit name"), "{e}");
    }

    #[test]
    fn timecode_counts_frames_within_the_second() {
        let c = ArkitCurves { frame_rate_hz: 60.0, weights: vec![], present: [false; 52] };
        assert_eq!(c.timecode(0), "00:00:00:00.000");
        assert_eq!(c.timecode(59), "00:00:00:59.000");
        assert_eq!(c.timecode(61), "00:00:01:01.000");
        assert_eq!(c.timecode(60 * 3661), "01:01:01:00.000");
    }
}
