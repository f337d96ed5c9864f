//! Marker trajectories from C3D files (Vicon, Qualisys, OptiTrack) through
//! the c3dio crate.
//!
//! Each POINT label `M` becomes the columns `M_x, M_y, M_z`; a point whose
//! residual is negative (the C3D flag for "not seen") is missing (NaN).
//! Frame i is at time i / POINT:RATE, the first stored frame being time 0.

use std::path::Path;

use super::tracks::Track;
use super::CorpusError;

/// What a C3D file declares besides the points.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dInfo {
    pub frame_rate_hz: f64,
    /// POINT:UNITS as written (usually "mm").
    pub units: String,
}

/// Reads the 3D points of a C3D file as a [`Track`].
pub fn read_c3d(path: &Path) -> Result<(Track, C3dInfo), CorpusError> {
    let bytes = std::fs::read(path).map_err(|source| CorpusError::Io { path: path.to_owned(), source })?;
    read_c3d_bytes(&bytes, path)
}

/// [`read_c3d`] from bytes in memory (`path` is for messages).
pub fn read_c3d_bytes(bytes: &[u8], path: &Path) -> Result<(Track, C3dInfo), CorpusError> {
    let bad = |msg: String| CorpusError::C3d { path: path.to_owned(), msg };
    // c3dio indexes by what the file declares and can panic on a corrupt
    // file; a panic here is turned into an error naming the file.
    let parsed = std::panic::catch_unwind(|| c3dio::C3d::from_bytes(bytes));
    let c3d = match parsed {
        Ok(Ok(c)) => c,
        Ok(Err(e)) => return Err(bad(format!("{e:?}"))),
        Err(_) => return Err(bad("corrupt file (the C3D parser gave up)".into())),
    };
    let points = &c3d.points;
    let rate = points.frame_rate as f64;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(bad(format!("POINT:RATE is {rate}")));
    }
    let markers = points.cols();
    let frames = points.rows();
    if markers == 0 || frames == 0 {
        return Err(bad(format!("{markers} points × {frames} frames: nothing to read")));
    }
    let mut columns = Vec::with_capacity(markers * 3);
    for m in 0..markers {
        let label = points.labels.get(m).map(|s| s.trim().to_string()).filter(|s| !s.is_empty());
        let label = label.unwrap_or_else(|| format!("M{:03}", m + 1));
        for axis in ["x", "y", "z"] {
            columns.push(format!("{label}_{axis}"));
        }
    }
    let mut data = Vec::with_capacity(frames * markers * 3);
    for f in 0..frames {
        for m in 0..markers {
            let p = points[f][m];
            let seen = p.residual >= 0.0 && p.point.iter().all(|v| v.is_finite());
            for v in p.point {
                data.push(if seen { v as f64 } else { f64::NAN });
            }
        }
    }
    let times = (0..frames).map(|i| i as f64 / rate).collect();
    let units: String = points.units.iter().collect::<String>().trim().to_string();
    Ok((Track::from_columns(path.to_owned(), times, columns, data), C3dInfo { frame_rate_hz: rate, units }))
}
