//! Marker trajectories from C3D files (Vicon, Qualisys, OptiTrack), read by
//! a bounds-checked parser of the C3D specification (c3d.org): the header
//! block, the parameter section and the 3D point frames (analog samples
//! stored between them are skipped).
//!
//! Each POINT label `M` becomes the columns `M_x, M_y, M_z` (unlabelled
//! points are `M001`, `M002`, ...); a point whose residual word is negative
//! (the C3D flag for "not seen") or whose coordinates are not finite is
//! missing (NaN). Frame i is at time i / rate, the first stored frame being
//! time 0. Intel, DEC and SGI/MIPS byte orders, float and scaled-integer
//! data are read.
//!
//! Everything the file declares is checked against the bytes it holds
//! before anything is allocated: a header or parameter that points past the
//! end of the file, a frame count the data cannot hold, or a POINT parameter
//! that contradicts the header is an error naming the file, never a panic
//! or an allocation the file does not justify.
//!
//! What real writers get wrong (c3d.org's samples, tests/it/c3d_samples.rs):
//! - A repeated POINT label (Motion Analysis, SIMI, Qualisys, BTS): the
//!   first point keeps it, later ones become `LABEL_2`, `LABEL_3`, ... (the
//!   first suffix no point uses), with a warning naming the file and the
//!   first two points that share it ([`C3dInfo::warnings`], also logged).
//! - POINT:FRAMES one more than the header's first..last range (Phoenix):
//!   where the range fills the data section (to within its last 512-byte
//!   block) the range is read, as ezc3d and py-c3d do. POINT:FRAMES 0 with
//!   a non-empty header range (PhaseSpace) is a placeholder: the range is read.
//! - Header word 2 (analog samples per frame) against ANALOG:USED ×
//!   ANALOG:RATE / POINT:RATE (MotionMonitor writes the channel count in the
//!   header; BTS writes ANALOG:USED 0 with samples present): where they
//!   differ, the one whose frames fill the data section is read; where
//!   neither or both do, the file is refused naming both.

use std::collections::HashSet;
use std::path::Path;

use super::CorpusError;
use super::tracks::Track;

/// What a C3D file declares besides the points.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dInfo {
    pub frame_rate_hz: f64,
    /// POINT:UNITS as written (usually "mm"; empty when absent).
    pub units: String,
    /// What was read differently from what the file says (also logged as
    /// warnings by [`read_c3d`]): repeated point labels renamed.
    pub warnings: Vec<String>,
}

/// Reads the 3D points of a C3D file as a [`Track`].
pub fn read_c3d(path: &Path) -> Result<(Track, C3dInfo), CorpusError> {
    let bytes = std::fs::read(path).map_err(|error| CorpusError::Io { path: path.to_owned(), error })?;
    read_c3d_bytes(&bytes, path)
}

/// [`read_c3d`] from bytes in memory (`path` is for messages); the
/// warnings of [`C3dInfo::warnings`] are logged.
pub fn read_c3d_bytes(bytes: &[u8], path: &Path) -> Result<(Track, C3dInfo), CorpusError> {
    let (track, info) = parse(bytes, path).map_err(|msg| CorpusError::C3d { path: path.to_owned(), msg })?;
    for w in &info.warnings {
        log::warn!("{w}");
    }
    Ok((track, info))
}

const BLOCK: usize = 512;

/// Byte order and float format (the processor type of the parameter section).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Processor {
    Intel,
    Dec,
    Mips,
}

impl Processor {
    fn u16(self, b: [u8; 2]) -> u16 {
        match self {
            Processor::Mips => u16::from_be_bytes(b),
            _ => u16::from_le_bytes(b),
        }
    }
    fn i16(self, b: [u8; 2]) -> i16 {
        self.u16(b) as i16
    }
    fn f32(self, b: [u8; 4]) -> f32 {
        match self {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Mips => f32::from_be_bytes(b),
            // VAX F-floating: 16-bit words swapped against IEEE little
            // endian, and an exponent bias 2 higher (a factor of 4).
            Processor::Dec => f32::from_le_bytes([b[2], b[3], b[0], b[1]]) / 4.0,
        }
    }
}

fn at<const N: usize>(b: &[u8], offset: usize) -> Option<[u8; N]> {
    b.get(offset..offset.checked_add(N)?)?.try_into().ok()
}

/// One parameter record: its type (-1 char, 1 byte, 2 int16, 4 float), its
/// dimensions and its data bytes.
struct Param<'a> {
    group: i8,
    name: String,
    kind: i8,
    dims: Vec<usize>,
    data: &'a [u8],
}

struct Parameters<'a> {
    groups: Vec<(i8, String)>,
    params: Vec<Param<'a>>,
    proc: Processor,
}

impl<'a> Parameters<'a> {
    /// Parses the records of a parameter section (`section` starts at its
    /// 4-byte header).
    fn parse(section: &'a [u8], proc: Processor) -> Result<Self, String> {
        let mut out = Parameters { groups: Vec::new(), params: Vec::new(), proc };
        let mut pos = 4usize;
        let past = |pos: usize, what: &str| {
            format!("the parameter record at byte {pos} of the parameter section runs past its end ({what})")
        };
        while pos + 2 <= section.len() {
            let name_len = (section[pos] as i8).unsigned_abs() as usize;
            let id = section[pos + 1] as i8;
            if name_len == 0 || id == 0 {
                break;
            }
            let name_at = pos + 2;
            let name = section.get(name_at..name_at + name_len).ok_or_else(|| past(pos, "name"))?;
            let name = String::from_utf8_lossy(name).trim().to_ascii_uppercase();
            let offset_at = name_at + name_len;
            let next = proc.i16(at(section, offset_at).ok_or_else(|| past(pos, "offset"))?);
            let body = offset_at + 2;
            if id < 0 {
                // Group -128 has no parameter id to match (they are 1..=127):
                // it is ignored (-id would overflow; c3d fuzz finding).
                if let Some(group) = id.checked_neg() {
                    out.groups.push((group, name));
                }
            } else {
                let head = section.get(body..body + 2).ok_or_else(|| past(pos, "type"))?;
                let kind = head[0] as i8;
                let ndims = head[1] as usize;
                let dims: Vec<usize> = section
                    .get(body + 2..body + 2 + ndims)
                    .ok_or_else(|| past(pos, "dimensions"))?
                    .iter()
                    .map(|&d| d as usize)
                    .collect();
                let size: usize = match kind {
                    -1 | 1 => 1,
                    2 => 2,
                    4 => 4,
                    k => return Err(format!("parameter {name}: type {k} is not a C3D type (-1, 1, 2 or 4)")),
                };
                let len = dims
                    .iter()
                    .try_fold(size, |acc, &d| acc.checked_mul(d))
                    .filter(|&n| n <= section.len())
                    .ok_or_else(|| past(pos, "data"))?;
                let data_at = body + 2 + ndims;
                let data = section.get(data_at..data_at + len).ok_or_else(|| past(pos, "data"))?;
                out.params.push(Param { group: id, name, kind, dims, data });
            }
            if next <= 0 {
                break;
            }
            pos = offset_at + next as usize;
        }
        Ok(out)
    }

    fn get(&self, group: &str, name: &str) -> Option<&Param<'a>> {
        let ids: Vec<i8> = self.groups.iter().filter(|(_, g)| g == group).map(|(id, _)| *id).collect();
        self.params.iter().find(|p| p.name == name && ids.contains(&p.group))
    }

    /// The values of a numeric parameter (int16 as signed, byte as unsigned).
    fn numbers(&self, group: &str, name: &str) -> Option<Vec<f64>> {
        let p = self.get(group, name)?;
        Some(match p.kind {
            1 => p.data.iter().map(|&b| b as f64).collect(),
            2 => p.data.chunks_exact(2).map(|c| self.proc.i16([c[0], c[1]]) as f64).collect(),
            4 => p.data.chunks_exact(4).map(|c| self.proc.f32([c[0], c[1], c[2], c[3]]) as f64).collect(),
            _ => return None,
        })
    }

    /// The first value of a numeric parameter; int16 counts read as unsigned
    /// when `unsigned` (C3D writers store counts up to 65535 in them).
    fn number(&self, group: &str, name: &str, unsigned: bool) -> Option<f64> {
        let p = self.get(group, name)?;
        match (p.kind, unsigned) {
            (2, true) => at::<2>(p.data, 0).map(|b| self.proc.u16(b) as f64),
            _ => self.numbers(group, name)?.first().copied(),
        }
    }

    /// A character parameter as strings: dims [len, count] give `count`
    /// strings of `len` characters, trimmed of blanks and NULs.
    fn strings(&self, group: &str, name: &str) -> Option<Vec<String>> {
        let p = self.get(group, name)?;
        if p.kind != -1 {
            return None;
        }
        let len = p.dims.first().copied().unwrap_or(p.data.len());
        if len == 0 {
            return Some(Vec::new());
        }
        Some(
            p.data
                .chunks(len)
                .map(|c| String::from_utf8_lossy(c).trim_matches(|ch: char| ch == ' ' || ch == '\0').to_string())
                .collect(),
        )
    }
}

fn parse(bytes: &[u8], path: &Path) -> Result<(Track, C3dInfo), String> {
    let h = read_header(bytes)?;
    let params = Parameters::parse(&bytes[h.param_start..h.data_start], h.proc)?;
    check_point_params(&h, &params)?;
    let float_data = h.scale <= 0.0;
    let range: u64 = if h.last >= h.first { h.last - h.first + 1 } else { 0 };
    let mut frames = frame_count(&params, range);
    if frames == 0 {
        return Err(format!("{} points × 0 frames: nothing to read", h.points));
    }
    let layout = Layout { points: h.points, float_data, available: (bytes.len() - h.data_start) as u64 };
    let analog_per_frame = analog_layout(&params, &h, frames, &layout)?;
    let frame_bytes = layout.frame_bytes(analog_per_frame);

    // Phoenix writes POINT:FRAMES one more than the header's first..last
    // range, with data for the range only: where the range fills the data
    // section the range is read (as ezc3d and py-c3d do), not a frame more
    // from the zeros that pad the last block.
    if frames == range + 1 && range > 0 && layout.fills(range, analog_per_frame) {
        frames = range;
    }
    let available = layout.available;
    let needed = frames.checked_mul(frame_bytes as u64);
    if needed.is_none_or(|n| n > available) {
        return Err(format!(
            "the file declares {frames} frames of {frame_bytes} bytes, but its data section holds {available} bytes ({} whole frames): truncated, or a wrong frame count",
            available / frame_bytes as u64
        ));
    }
    let frames = frames as usize;
    let (names, warnings) = point_names(&params, h.points, path);
    let units = params.strings("POINT", "UNITS").and_then(|u| u.into_iter().next()).unwrap_or_default();
    let columns = names.iter().flat_map(|name| ["x", "y", "z"].map(|axis| format!("{name}_{axis}"))).collect();
    let data = read_points(&bytes[h.data_start..], &h, &layout, frames, frame_bytes);
    let times = (0..frames).map(|i| i as f64 / h.rate).collect();
    Ok((Track::from_columns(path.to_owned(), times, columns, data), C3dInfo { frame_rate_hz: h.rate, units, warnings }))
}

/// What the 512-byte header block declares, with the byte offsets of the
/// parameter and data sections it points to (both checked to be inside
/// the file, the data after the parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Header {
    proc: Processor,
    param_start: usize,
    data_start: usize,
    points: usize,
    analog_per_frame: usize,
    first: u64,
    last: u64,
    /// Negative (or 0): float data; positive: int16 data times this.
    scale: f32,
    rate: f64,
}

fn read_header(bytes: &[u8]) -> Result<Header, String> {
    if bytes.len() < BLOCK {
        return Err(format!("not a C3D file: {} bytes, shorter than the 512-byte header", bytes.len()));
    }
    if bytes[1] != 0x50 {
        return Err(format!("not a C3D file: byte 2 is 0x{:02x}, not the C3D key 0x50", bytes[1]));
    }
    let param_block = bytes[0] as usize;
    if param_block < 2 {
        return Err(format!("the header puts the parameter section at block {param_block} (blocks count from 1, after the header)"));
    }
    let param_start = (param_block - 1) * BLOCK;
    let section_head: [u8; 4] = at(bytes, param_start)
        .ok_or_else(|| format!("the parameter section (block {param_block}) is past the end of the file ({} bytes)", bytes.len()))?;
    let proc = match section_head[3] {
        84 => Processor::Intel,
        85 => Processor::Dec,
        86 => Processor::Mips,
        p => return Err(format!("processor type {p} is not 84 (Intel), 85 (DEC) or 86 (SGI/MIPS)")),
    };
    let h = &bytes[..BLOCK];
    let word = |i: usize| proc.u16([h[2 * i], h[2 * i + 1]]);
    let float = |i: usize| proc.f32([h[2 * i], h[2 * i + 1], h[2 * i + 2], h[2 * i + 3]]);
    let data_block = word(8) as usize;
    if data_block <= param_block {
        return Err(format!(
            "the header puts the data at block {data_block}, not after the parameter section at block {param_block}"
        ));
    }
    let data_start = (data_block - 1) * BLOCK;
    if data_start > bytes.len() {
        return Err(format!("the header puts the data at block {data_block}, past the end of the file ({} bytes)", bytes.len()));
    }
    Ok(Header {
        proc,
        param_start,
        data_start,
        points: word(1) as usize,
        analog_per_frame: word(2) as usize,
        first: word(3) as u64,
        last: word(4) as u64,
        scale: float(6),
        rate: float(10) as f64,
    })
}

/// The header's rate, scale and point count against POINT:RATE, SCALE and
/// USED (a scale's sign is not compared: writers disagree on it).
fn check_point_params(h: &Header, params: &Parameters) -> Result<(), String> {
    let (rate, scale, points) = (h.rate, h.scale, h.points);
    if !(rate.is_finite() && rate > 0.0) {
        return Err(format!("the frame rate is {rate} Hz"));
    }
    if let Some(r) = params.number("POINT", "RATE", false) {
        if (r - rate).abs() > 1e-6 * rate {
            return Err(format!("POINT:RATE is {r} Hz but the header says {rate} Hz"));
        }
    }
    if !scale.is_finite() {
        return Err(format!("the scale factor is {scale}"));
    }
    if let Some(s) = params.number("POINT", "SCALE", false) {
        if (s.abs() - scale.abs() as f64).abs() > 1e-6 * (scale.abs() as f64).max(1e-30) {
            return Err(format!("POINT:SCALE is {s} but the header says {scale}"));
        }
    }
    if let Some(used) = params.number("POINT", "USED", true) {
        if used != points as f64 {
            return Err(format!("POINT:USED is {used} but the header says {points} points"));
        }
    }
    if points == 0 {
        return Err("the file holds no 3D points".into());
    }
    Ok(())
}

/// The frame count: the header's first..last `range`, else what the
/// parameters say (they hold counts the 16-bit header cannot): POINT:FRAMES,
/// then TRIAL:ACTUAL_START/END_FIELD, then a larger POINT:LONG_FRAMES.
fn frame_count(params: &Parameters, range: u64) -> u64 {
    let mut frames = range;
    if let Some(f) = params.number("POINT", "FRAMES", true) {
        // POINT:FRAMES 0 with frames in the header range is a placeholder
        // (PhaseSpace writes one), not a count: the header's range is read.
        if f.is_finite() && f >= 0.0 && f as u64 != frames && !(f == 0.0 && range > 0) {
            frames = f as u64;
        }
    }
    let field = |name: &str| {
        let v = params.numbers("TRIAL", name)?;
        (v.len() == 2).then(|| (v[0] as i64 as u16) as u64 + ((v[1] as i64 as u16) as u64) * 65_536)
    };
    if let (Some(start), Some(end)) = (field("ACTUAL_START_FIELD"), field("ACTUAL_END_FIELD")) {
        if end >= start {
            frames = end - start + 1;
        }
    }
    if let Some(f) = params.number("POINT", "LONG_FRAMES", true) {
        if f.is_finite() && f > frames as f64 {
            frames = f.min(u64::MAX as f64) as u64;
        }
    }
    frames
}

/// The shape of one frame in the data section: `points` points (4 floats or
/// 4 int16 each) followed by the analog samples.
struct Layout {
    points: usize,
    float_data: bool,
    /// Bytes from the start of the data section to the end of the file.
    available: u64,
}

impl Layout {
    fn point_bytes(&self) -> usize {
        if self.float_data { 16 } else { 8 }
    }

    fn frame_bytes(&self, analog: usize) -> usize {
        self.points * self.point_bytes() + analog * if self.float_data { 4 } else { 2 }
    }

    /// Whether `frames` frames of `analog` samples each fill the data section
    /// to within its last 512-byte block (C3D pads the data to whole blocks).
    fn fills(&self, frames: u64, analog: usize) -> bool {
        let available = self.available;
        frames.checked_mul(self.frame_bytes(analog) as u64).is_some_and(|n| n <= available && available - n < BLOCK as u64)
    }
}

/// The analog samples stored after each frame's points: the header's
/// count, cross-checked against ANALOG:USED × ANALOG:RATE / POINT:RATE.
/// Where they disagree the one whose frames fill the data section is read;
/// where neither or both do, the file is refused.
fn analog_layout(params: &Parameters, h: &Header, frames: u64, layout: &Layout) -> Result<usize, String> {
    let (header_count, rate) = (h.analog_per_frame, h.rate);
    let analog_used = params.number("ANALOG", "USED", true);
    let analog_rate = params.number("ANALOG", "RATE", false).filter(|r| r.is_finite() && *r >= 0.0);
    let from_params = match (analog_used, analog_rate) {
        (Some(0.0), _) => Some((0usize, 0.0)),
        (Some(used), Some(r)) if r > 0.0 && used.is_finite() && used > 0.0 => {
            let per_channel = (r / rate).round();
            (1.0..=65_535.0).contains(&per_channel).then_some(((used * per_channel) as usize, per_channel))
        }
        _ => None,
    };
    let Some((p, per_channel)) = from_params.filter(|&(p, _)| p != header_count) else {
        return Ok(header_count);
    };
    let what = format!(
        "the header says {header_count} analog samples per frame, ANALOG:USED {} × ANALOG:RATE {} Hz / POINT:RATE {rate} Hz says {p}{}",
        analog_used.unwrap_or(0.0),
        analog_rate.unwrap_or(0.0),
        if p == 0 { String::new() } else { format!(" ({per_channel} per channel)") },
    );
    match (layout.fills(frames, header_count), layout.fills(frames, p)) {
        (true, false) => Ok(header_count),
        (false, true) => Ok(p),
        (h, _) if frames == 1 && h => Ok(header_count), // one frame: the points are read the same
        (both, _) => Err(format!(
            "{what}, and {} the {}-byte data section for {frames} frames: the frame layout is ambiguous",
            if both { "both fill" } else { "neither fills" },
            layout.available
        )),
    }
}

/// The points' names (POINT:LABELS, then LABELS2, LABELS3, ... for points
/// past 255; `M001`... where unlabelled), made unique, with the warning
/// that names the repeated label if any was renamed.
fn point_names(params: &Parameters, points: usize, path: &Path) -> (Vec<String>, Vec<String>) {
    let mut labels: Vec<String> = params.strings("POINT", "LABELS").unwrap_or_default();
    for k in 2.. {
        match params.strings("POINT", &format!("LABELS{k}")) {
            Some(more) if labels.len() < points => labels.extend(more),
            _ => break,
        }
    }
    let raw: Vec<String> = (0..points)
        .map(|m| labels.get(m).filter(|s| !s.is_empty()).cloned().unwrap_or_else(|| format!("M{:03}", m + 1)))
        .collect();
    let (names, renamed) = disambiguate(&raw);
    let mut warnings = Vec::new();
    if let Some(&(later, _)) = renamed.first() {
        let earlier = raw.iter().position(|n| *n == raw[later]).unwrap_or(later);
        warnings.push(format!(
            "{}: point label `{}` is used by points {} and {} (counting from 1); {} later duplicate{} renamed with a suffix _2, _3, ... ({})",
            path.display(),
            raw[later],
            earlier + 1,
            later + 1,
            renamed.len(),
            if renamed.len() == 1 { " is" } else { "s are" },
            renamed.iter().map(|&(m, ref n)| format!("point {}: `{n}`", m + 1)).collect::<Vec<_>>().join(", "),
        ));
    }
    (names, warnings)
}

/// The frames × 3·points table of coordinates (scaled when integer); a
/// point not seen (negative residual) or not finite is NaN. `data_bytes`
/// holds at least `frames` × `frame_bytes` bytes.
fn read_points(data_bytes: &[u8], h: &Header, layout: &Layout, frames: usize, frame_bytes: usize) -> Vec<f64> {
    let (proc, points, point_bytes) = (h.proc, layout.points, layout.point_bytes());
    let mut data = Vec::with_capacity(frames * points * 3);
    for f in 0..frames {
        let frame = &data_bytes[f * frame_bytes..f * frame_bytes + points * point_bytes];
        for p in frame.chunks_exact(point_bytes) {
            let (xyz, seen) = if layout.float_data {
                let v = |i: usize| proc.f32([p[4 * i], p[4 * i + 1], p[4 * i + 2], p[4 * i + 3]]);
                // The fourth word holds the residual as a float; negative = not seen.
                ([v(0) as f64, v(1) as f64, v(2) as f64], v(3) >= 0.0)
            } else {
                let v = |i: usize| proc.i16([p[2 * i], p[2 * i + 1]]);
                let s = h.scale as f64;
                ([v(0) as f64 * s, v(1) as f64 * s, v(2) as f64 * s], v(3) >= 0)
            };
            let seen = seen && xyz.iter().all(|v| v.is_finite());
            data.extend(xyz.map(|v| if seen { v } else { f64::NAN }));
        }
    }
    data
}

/// Unique point names: the first point with a label keeps it; each later
/// one is renamed `LABEL_2`, `LABEL_3`, ... (the first suffix that no point
/// of the file uses). Returns the names and the renamed (index, new name).
fn disambiguate(raw: &[String]) -> (Vec<String>, Vec<(usize, String)>) {
    let all: HashSet<&str> = raw.iter().map(String::as_str).collect();
    let mut used: HashSet<String> = HashSet::with_capacity(raw.len());
    let mut names = Vec::with_capacity(raw.len());
    let mut renamed = Vec::new();
    for (m, name) in raw.iter().enumerate() {
        let name = if used.contains(name) {
            let new = (2..)
                .map(|k| format!("{name}_{k}"))
                .find(|n| !used.contains(n) && !all.contains(n.as_str()))
                .unwrap_or_default();
            renamed.push((m, new.clone()));
            new
        } else {
            name.clone()
        };
        used.insert(name.clone());
        names.push(name);
    }
    (names, renamed)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A C3D file by the specification: `big` = SGI/MIPS byte order (else
    /// Intel), `scale` > 0 = integer data, `analog` samples per frame from
    /// `channels` channels (ANALOG:USED; ANALOG:RATE is `rate` × `analog` /
    /// `channels`, written when `channels` > 0).
    pub(crate) struct Spec<'a> {
        pub labels: &'a [&'a str],
        pub frames: usize,
        pub rate: f32,
        pub scale: f32,
        pub analog: usize,
        pub channels: usize,
        pub big: bool,
    }

    pub(crate) fn write(s: &Spec, point: impl Fn(usize, usize) -> Option<[f32; 3]>) -> Vec<u8> {
        let params = parameter_section(s);
        let mut out = header_block(s, params.len() / BLOCK);
        out.extend(params);
        out.extend(data_section(s, point));
        out
    }

    impl Spec<'_> {
        fn e16(&self, v: i16) -> [u8; 2] {
            if self.big { v.to_be_bytes() } else { v.to_le_bytes() }
        }
        fn ef(&self, v: f32) -> [u8; 4] {
            if self.big { v.to_be_bytes() } else { v.to_le_bytes() }
        }
    }

    /// One parameter record of group `gid`; the `last` one has offset 0.
    fn param_record(s: &Spec, gid: u8, name: &str, kind: i8, dims: &[u8], data: &[u8], last: bool) -> Vec<u8> {
        let mut body = vec![kind as u8, dims.len() as u8];
        body.extend_from_slice(dims);
        body.extend_from_slice(data);
        body.push(0);
        let mut v = vec![name.len() as u8, gid];
        v.extend_from_slice(name.as_bytes());
        v.extend_from_slice(&s.e16(if last { 0 } else { 2 + body.len() as i16 }));
        v.extend(body);
        v
    }

    fn group_record(s: &Spec, gid: i8, name: &str) -> Vec<u8> {
        let mut v = vec![name.len() as u8, (-gid) as u8];
        v.extend_from_slice(name.as_bytes());
        v.extend_from_slice(&s.e16(3));
        v.push(0);
        v
    }

    /// The parameter section (POINT and ANALOG groups), padded to whole blocks.
    fn parameter_section(s: &Spec) -> Vec<u8> {
        let n = s.labels.len();
        let label_len = s.labels.iter().map(|l| l.len()).max().unwrap_or(0).max(4);
        let mut params = vec![1, 0x50, 0, if s.big { 86 } else { 84 }];
        params.extend(group_record(s, 1, "POINT"));
        params.extend(param_record(s, 1, "USED", 2, &[], &s.e16(n as i16), false));
        params.extend(param_record(s, 1, "FRAMES", 2, &[], &s.e16(s.frames as i16), false));
        params.extend(param_record(s, 1, "SCALE", 4, &[], &s.ef(s.scale), false));
        params.extend(param_record(s, 1, "RATE", 4, &[], &s.ef(s.rate), false));
        let chars: Vec<u8> = s.labels.iter().flat_map(|l| format!("{l:<label_len$}").into_bytes()).collect();
        params.extend(param_record(s, 1, "LABELS", -1, &[label_len as u8, n as u8], &chars, false));
        params.extend(param_record(s, 1, "UNITS", -1, &[2], b"mm", false));
        params.extend(group_record(s, 2, "ANALOG"));
        if s.channels > 0 {
            let analog_rate = s.rate * s.analog as f32 / s.channels as f32;
            params.extend(param_record(s, 2, "RATE", 4, &[], &s.ef(analog_rate), false));
        }
        params.extend(param_record(s, 2, "USED", 2, &[], &s.e16(s.channels as i16), true));
        let blocks = params.len().div_ceil(BLOCK);
        params[2] = blocks as u8;
        params.resize(blocks * BLOCK, 0);
        params
    }

    /// The header block, for a parameter section of `blocks` blocks at block 2.
    fn header_block(s: &Spec, blocks: usize) -> Vec<u8> {
        let mut h = vec![0u8; BLOCK];
        h[0] = 2;
        h[1] = 0x50;
        let words: [(usize, i16); 6] =
            [(1, s.labels.len() as i16), (2, s.analog as i16), (3, 1), (4, s.frames as i16), (5, 10), (8, 2 + blocks as i16)];
        for (w, v) in words {
            h[2 * w..2 * w + 2].copy_from_slice(&s.e16(v));
        }
        h[12..16].copy_from_slice(&s.ef(s.scale));
        h[20..24].copy_from_slice(&s.ef(s.rate));
        h
    }

    /// The frames (points, residual 2 or -1 when `point` gives None, then
    /// the analog samples a − f), padded to whole blocks.
    fn data_section(s: &Spec, point: impl Fn(usize, usize) -> Option<[f32; 3]>) -> Vec<u8> {
        let integer = s.scale > 0.0;
        let word = |v: f32, data: &mut Vec<u8>| {
            if integer {
                data.extend_from_slice(&s.e16(v as i16));
            } else {
                data.extend_from_slice(&s.ef(v));
            }
        };
        let mut data = Vec::new();
        for f in 0..s.frames {
            for m in 0..s.labels.len() {
                let (p, resid) = match point(f, m) {
                    Some(p) => (p, 2.0),
                    None => ([0.0; 3], -1.0),
                };
                for v in p {
                    word(if integer { (v / s.scale).round() } else { v }, &mut data);
                }
                word(resid, &mut data);
            }
            for a in 0..s.analog {
                if integer {
                    data.extend_from_slice(&s.e16(a as i16 - f as i16));
                } else {
                    data.extend_from_slice(&s.ef(a as f32 - f as f32));
                }
            }
        }
        data.resize(data.len().div_ceil(BLOCK) * BLOCK, 0);
        data
    }

    fn position(f: usize, m: usize) -> Option<[f32; 3]> {
        if m == 1 && (2..4).contains(&f) {
            return None;
        }
        let t = f as f32;
        Some([m as f32 * 10.0 + t, -(m as f32) + 2.0 * t, 0.5 * m as f32 - t])
    }

    fn read(bytes: &[u8]) -> Result<(Track, C3dInfo), CorpusError> {
        read_c3d_bytes(bytes, Path::new("t.c3d"))
    }

    #[test]
    fn float_integer_and_byte_orders_agree() {
        for (big, scale, analog) in [(false, -1.0, 0), (true, -1.0, 3), (false, 0.5, 2), (true, 0.5, 0)] {
            let spec = Spec { labels: &["UL", "LL", "JAW"], frames: 7, rate: 120.0, scale, analog, channels: analog, big };
            let (t, info) = read(&write(&spec, position)).unwrap();
            assert_eq!(info, C3dInfo { frame_rate_hz: 120.0, units: "mm".into(), warnings: vec![] });
            assert_eq!(t.frames(), 7);
            assert_eq!(t.columns[3..6], ["LL_x", "LL_y", "LL_z"]);
            for f in 0..7 {
                for m in 0..3 {
                    let got = &t.row(f)[3 * m..3 * m + 3];
                    match position(f, m) {
                        Some(p) => assert_eq!(got, p.map(|v| v as f64), "{big} {scale} frame {f} point {m}"),
                        None => assert!(got.iter().all(|v| v.is_nan())),
                    }
                }
            }
        }
    }

    #[test]
    fn agrees_with_the_c3dio_crate() {
        // (c3dio wants the whole ANALOG group once there are analog samples: none here.)
        for (big, scale, analog) in [(false, -1.0, 0), (true, -1.0, 0), (false, 0.5, 0), (true, 0.25, 0)] {
            let spec = Spec { labels: &["UL", "LL", "JAW"], frames: 9, rate: 100.0, scale, analog, channels: analog, big };
            let bytes = write(&spec, position);
            let (t, _) = read(&bytes).unwrap();
            let c = c3dio::C3d::from_bytes(&bytes).unwrap();
            assert_eq!(c.points.rows(), t.frames());
            assert_eq!(c.points.frame_rate as f64, 100.0);
            for f in 0..t.frames() {
                for m in 0..3 {
                    let p = c.points[f][m];
                    let got = &t.row(f)[3 * m..3 * m + 3];
                    if p.residual < 0.0 {
                        assert!(got.iter().all(|v| v.is_nan()));
                    } else {
                        assert_eq!(got, p.point.map(|v| v as f64));
                    }
                }
            }
        }
    }

    /// Found by the `c3d` fuzz target: a header whose data start block is 0
    /// made the c3dio crate index out of range (a panic, whose message the
    /// CLI printed before it was caught).
    /// c3d fuzz finding: a group record with id −128 negated an i8 (a
    /// panic with overflow checks, a bogus group −128 without). It has no
    /// parameter to name, so it is left out.
    #[test]
    fn c3d_group_id_minus_128() {
        // 4-byte section header, then the group record: name length 1,
        // id −128, "X", offset to the next record 3, description length 0;
        // then a group record "G" id −1 with a last-record offset of 0.
        let mut section = vec![0u8, 0, 1, 0x54];
        section.extend([1, (-128i8) as u8, b'X', 3, 0, 0]);
        section.extend([1, (-1i8) as u8, b'G', 0, 0, 0]);
        let p = Parameters::parse(&section, Processor::Intel).unwrap();
        assert_eq!(p.groups, vec![(1, "G".to_string())]);
        // And the whole file the fuzzer found is an error naming it, not a panic.
        let bytes = include_bytes!("../../tests/data/c3d_group_id_minus_128.c3d");
        if let Err(e) = read_c3d_bytes(bytes, Path::new("crash.c3d")) {
            assert!(e.to_string().contains("crash.c3d"), "{e}");
        }
    }

    #[test]
    fn c3d_data_start_block_zero() {
        let spec = Spec { labels: &["UL"], frames: 2, rate: 100.0, scale: -1.0, analog: 0, channels: 0, big: false };
        let mut b = write(&spec, position);
        b[16] = 0;
        b[17] = 0;
        let e = read(&b).unwrap_err();
        assert!(matches!(e, CorpusError::C3d { .. }), "{e}");
        assert!(e.to_string().starts_with("t.c3d: the header puts the data at block 0"), "{e}");
    }

    /// The offset of the data of parameter `name` (of group 1) in `b`.
    fn param_data(b: &[u8], name: &str) -> usize {
        param_data_in(b, 1, name)
    }

    /// The offset of the data of parameter `name` of group `gid` in `b`.
    fn param_data_in(b: &[u8], gid: u8, name: &str) -> usize {
        let mut needle = vec![name.len() as u8, gid];
        needle.extend_from_slice(name.as_bytes());
        let i = b.windows(needle.len()).position(|w| w == needle).unwrap();
        let ndims = b[i + needle.len() + 3] as usize;
        i + needle.len() + 4 + ndims
    }

    #[test]
    fn c3d_absurd_frame_count() {
        // A 2-frame file whose header and POINT:FRAMES say 65535 frames
        // (POINT:FRAMES, an int16, counts as unsigned).
        let spec = Spec { labels: &["UL", "LL"], frames: 2, rate: 100.0, scale: -1.0, analog: 0, channels: 0, big: false };
        let mut b = write(&spec, position);
        b[8..10].copy_from_slice(&65535u16.to_le_bytes());
        let i = param_data(&b, "FRAMES");
        b[i..i + 2].copy_from_slice(&(-1i16).to_le_bytes());
        let e = read(&b).unwrap_err();
        assert!(matches!(e, CorpusError::C3d { .. }));
        let e = e.to_string();
        assert!(e.contains("declares 65535 frames of 32 bytes") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn errors_for_broken_headers_and_parameters() {
        let spec = Spec { labels: &["UL", "LL"], frames: 3, rate: 100.0, scale: -1.0, analog: 0, channels: 0, big: false };
        let good = write(&spec, position);
        let case = |f: &dyn Fn(&mut Vec<u8>), want: &str| {
            let mut b = good.clone();
            f(&mut b);
            let e = read(&b).unwrap_err();
            assert!(matches!(e, CorpusError::C3d { .. }));
            let e = e.to_string();
            assert!(e.starts_with("t.c3d: ") && e.contains(want), "{want}: {e}");
        };
        case(&|b| b.truncate(100), "shorter than the 512-byte header");
        case(&|b| b[1] = 0x89, "not the C3D key");
        case(&|b| b[0] = 1, "parameter section at block 1");
        case(&|b| b[0] = 200, "past the end of the file");
        case(&|b| b[512 + 3] = 7, "processor type 7");
        case(&|b| b[20..24].copy_from_slice(&0f32.to_le_bytes()), "frame rate is 0");
        case(&|b| b[20..24].copy_from_slice(&f32::NAN.to_le_bytes()), "frame rate is NaN");
        case(&|b| b[2..4].copy_from_slice(&5u16.to_le_bytes()), "POINT:USED is 2 but the header says 5");
        case(&|b| b.truncate(b.len() - 512), "truncated");
        case(&|b| b[12..16].copy_from_slice(&f32::INFINITY.to_le_bytes()), "scale factor is inf");
        // A parameter whose dimensions claim more data than the section holds.
        case(
            &|b| {
                let i = param_data(b, "LABELS");
                b[i - 2] = 255; // 255 × 255 characters
                b[i - 1] = 255;
            },
            "runs past its end",
        );
    }

    /// The warnings logged while `f` runs that name `file` (a logger for
    /// this test binary, installed once).
    fn logged(file: &str, f: impl FnOnce()) -> Vec<String> {
        use std::sync::Mutex;
        static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());
        struct Capture;
        impl log::Log for Capture {
            fn enabled(&self, m: &log::Metadata) -> bool {
                m.level() <= log::Level::Warn
            }
            fn log(&self, r: &log::Record) {
                if self.enabled(r.metadata()) {
                    LOG.lock().unwrap().push(r.args().to_string());
                }
            }
            fn flush(&self) {}
        }
        static CAPTURE: Capture = Capture;
        if log::set_logger(&CAPTURE).is_ok() {
            log::set_max_level(log::LevelFilter::Warn);
        }
        f();
        LOG.lock().unwrap().iter().filter(|m| m.contains(file)).cloned().collect()
    }

    #[test]
    fn c3d_duplicate_labels_are_kept_renamed_and_warned() {
        // As in Motion Analysis, SIMI, Qualisys and BTS files (c3d.org
        // samples 00, 06, 16, 21, 26, 28): a label repeated, here three
        // times, and one of the suffixed names already taken by a point.
        let labels = ["UL", "LL", "UL", "UL_2", "UL"];
        let spec = Spec { labels: &labels, frames: 5, rate: 100.0, scale: -1.0, analog: 0, channels: 0, big: false };
        let bytes = write(&spec, position);
        let mut got = None;
        let logs = logged("dup.c3d", || got = Some(read_c3d_bytes(&bytes, Path::new("dup.c3d")).unwrap()));
        let (t, info) = got.unwrap();
        let names: Vec<&str> = t.columns.iter().step_by(3).map(|c| c.strip_suffix("_x").unwrap()).collect();
        assert_eq!(names, ["UL", "LL", "UL_3", "UL_2", "UL_4"]);
        assert_eq!(t.columns.len(), 15); // one x, y, z triplet per point
        for f in 0..5 {
            for m in 0..5 {
                let got = &t.row(f)[3 * m..3 * m + 3];
                match position(f, m) {
                    Some(p) => assert_eq!(got, p.map(|v| v as f64)),
                    None => assert!(got.iter().all(|v| v.is_nan())),
                }
            }
        }
        let want = "dup.c3d: point label `UL` is used by points 1 and 3 (counting from 1); 2 later duplicates are renamed with a suffix _2, _3, ... (point 3: `UL_3`, point 5: `UL_4`)";
        assert_eq!(info.warnings, [want]);
        assert_eq!(logs, [want]);
        assert_eq!(disambiguate(&["A".into(), "A".into()]).0, ["A", "A_2"]);
    }

    #[test]
    fn c3d_point_frames_one_past_the_header_range() {
        // Phoenix (c3d.org sample 13, Dance1.c3d and golfswing1.c3d): the
        // header says frames 1..4, POINT:FRAMES 5, and the data holds 4
        // (8 points × 16 bytes × 4 frames: one block, no padding).
        let labels = ["A", "B", "C", "D", "E", "F", "G", "H"];
        let spec = Spec { labels: &labels, frames: 4, rate: 100.0, scale: -1.0, analog: 0, channels: 0, big: false };
        let mut b = write(&spec, position);
        let i = param_data(&b, "FRAMES");
        b[i..i + 2].copy_from_slice(&5i16.to_le_bytes());
        let (t, _) = read(&b).unwrap();
        assert_eq!(t.frames(), 4);
        assert_eq!(&t.row(3)[..3], position(3, 0).unwrap().map(|v| v as f64));
        // The same with padding after the 4 frames that would hold a fifth
        // (3 points, 192 bytes): still the range, not a frame of padding.
        let spec = Spec { labels: &labels[..3], ..spec };
        let mut b = write(&spec, position);
        b[i..i + 2].copy_from_slice(&5i16.to_le_bytes());
        assert_eq!(read(&b).unwrap().0.frames(), 4);
        // Two past the range is no such off-by-one: refused.
        let mut b = write(&Spec { labels: &labels, ..spec }, position);
        b[i..i + 2].copy_from_slice(&6i16.to_le_bytes());
        let e = read(&b).unwrap_err().to_string();
        assert!(e.starts_with("t.c3d: the file declares 6 frames") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn c3d_analog_stride_resolved_from_the_parameters() {
        // As in MotionMonitorC3D.c3d (c3d.org sample 24): 2 channels × 7
        // samples per frame are stored, but header word 2 says 2 (the
        // channel count), not 14. The data section fills only with 14.
        let spec = Spec { labels: &["UL", "LL", "JAW"], frames: 6, rate: 100.0, scale: -1.0, analog: 14, channels: 2, big: false };
        let mut b = write(&spec, position);
        b[4..6].copy_from_slice(&2u16.to_le_bytes());
        let (t, info) = read(&b).unwrap();
        assert!(info.warnings.is_empty());
        assert_eq!(t.frames(), 6);
        for f in 0..6 {
            for m in 0..3 {
                let got = &t.row(f)[3 * m..3 * m + 3];
                match position(f, m) {
                    Some(p) => assert_eq!(got, p.map(|v| v as f64), "frame {f} point {m}"),
                    None => assert!(got.iter().all(|v| v.is_nan())),
                }
            }
        }
        // The other way round (BTS, c3d.org sample 28): ANALOG:USED 0 but
        // the header's 3 samples per frame are there; the header is read.
        let spec = Spec { labels: &["UL", "LL"], frames: 100, rate: 100.0, scale: 0.5, analog: 3, channels: 3, big: true };
        let mut b = write(&spec, position);
        let i = param_data_in(&b, 2, "USED");
        assert_eq!(b[i..i + 2], 3i16.to_be_bytes());
        b[i..i + 2].copy_from_slice(&0i16.to_be_bytes());
        let (t, _) = read(&b).unwrap();
        assert_eq!(t.frames(), 100);
        assert_eq!(&t.row(99)[..3], position(99, 0).unwrap().map(|v| v as f64));
    }

    #[test]
    fn c3d_analog_stride_unresolvable_is_refused() {
        // The stride of the test above, with 8 blocks more data: neither
        // reading fills the data section.
        let spec = Spec { labels: &["UL", "LL", "JAW"], frames: 6, rate: 100.0, scale: -1.0, analog: 14, channels: 2, big: false };
        let mut b = write(&spec, position);
        b[4..6].copy_from_slice(&2u16.to_le_bytes());
        b.resize(b.len() + 8 * BLOCK, 0);
        let e = read_c3d_bytes(&b, Path::new("stride.c3d")).unwrap_err().to_string();
        assert_eq!(
            e,
            "stride.c3d: the header says 2 analog samples per frame, ANALOG:USED 2 × ANALOG:RATE 700 Hz / POINT:RATE 100 Hz says 14 (7 per channel), and neither fills the 5120-byte data section for 6 frames: the frame layout is ambiguous"
        );
        assert!(!e.contains('\n'));
    }

    #[test]
    fn header_words_and_section_offsets() {
        let spec = Spec { labels: &["UL", "LL"], frames: 9, rate: 60.0, scale: 0.25, analog: 4, channels: 2, big: true };
        let b = write(&spec, position);
        let h = read_header(&b).unwrap();
        // One parameter block at block 2, the data right after it.
        assert_eq!((h.proc, h.param_start, h.data_start), (Processor::Mips, BLOCK, 2 * BLOCK));
        assert_eq!((h.points, h.analog_per_frame, h.first, h.last), (2, 4, 1, 9));
        assert_eq!((h.scale, h.rate), (0.25, 60.0));
        let mut late = b.clone();
        late[16..18].copy_from_slice(&1u16.to_be_bytes()); // data block 1
        assert!(read_header(&late).unwrap_err().contains("not after the parameter section"));
    }

    fn numeric(name: &str, value: u16) -> Param<'static> {
        let data: &'static [u8] = Box::leak(Box::new(value.to_le_bytes()));
        Param { group: 1, name: name.into(), kind: 2, dims: vec![], data }
    }

    #[test]
    fn frame_count_rules() {
        let with = |ps: Vec<Param<'static>>| Parameters { groups: vec![(1, "POINT".into())], params: ps, proc: Processor::Intel };
        assert_eq!(frame_count(&with(vec![]), 5), 5);
        assert_eq!(frame_count(&with(vec![numeric("FRAMES", 7)]), 5), 7);
        // FRAMES 0 beside a non-empty range is a placeholder; with an empty one it is the count.
        assert_eq!(frame_count(&with(vec![numeric("FRAMES", 0)]), 5), 5);
        assert_eq!(frame_count(&with(vec![numeric("FRAMES", 40_000)]), 0), 40_000);
        // A larger LONG_FRAMES wins, a smaller one does not.
        assert_eq!(frame_count(&with(vec![numeric("FRAMES", 7), numeric("LONG_FRAMES", 9)]), 5), 9);
        assert_eq!(frame_count(&with(vec![numeric("FRAMES", 7), numeric("LONG_FRAMES", 3)]), 5), 7);
    }

    #[test]
    fn layout_fills_to_within_the_last_block() {
        // 2 float points = 32 bytes a frame, + 2 floats of analog = 40.
        let l = Layout { points: 2, float_data: true, available: 2 * BLOCK as u64 };
        assert_eq!((l.frame_bytes(0), l.frame_bytes(2)), (32, 40));
        assert!(l.fills(32, 0) && l.fills(17, 0)); // 1024 and 544 bytes of 1024
        assert!(!l.fills(16, 0) && !l.fills(33, 0)); // a whole block short, and past the end
        assert!(!l.fills(u64::MAX, 0));
        let i = Layout { points: 2, float_data: false, available: BLOCK as u64 };
        assert_eq!(i.frame_bytes(3), 22);
    }

    #[test]
    fn read_points_scales_integers_and_masks_the_unseen() {
        let l = Layout { points: 2, float_data: false, available: 16 };
        let h = Header { proc: Processor::Intel, param_start: 0, data_start: 0, points: 2, analog_per_frame: 0, first: 1, last: 1, scale: 0.5, rate: 1.0 };
        let words: [i16; 8] = [2, -4, 6, 0, 1, 1, 1, -1];
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        let got = read_points(&bytes, &h, &l, 1, 16);
        assert_eq!(got[..3], [1.0, -2.0, 3.0]);
        assert!(got[3..].iter().all(|v| v.is_nan()));
    }
}
