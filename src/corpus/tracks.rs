//! Facial-motion tracks: FORMAT.md's CSV (`time_s`, then `M_x,M_y,M_z` for
//! a 3D marker `M` or one column per scalar channel), and resampling to
//! feature frame times.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::CorpusError;

/// The largest magnitude a track value may have. No sensor measures
/// anything near it in any unit, and beyond about 1e150 the sums of
/// squares of the statistics overflow (one `1e300` once made `eval` report
/// every coordinate constant, without naming a file).
pub const MAX_ABS_VALUE: f64 = 1e100;

/// One marker (three columns, or two for midsagittal x/y data) or scalar
/// channel (one column).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Source {
    pub name: String,
    /// Column indices into [`Track::columns`]: 3 for a marker (x, y, z), 2
    /// for a midsagittal marker (x, y: no `_z` column), 1 for a channel.
    pub columns: Vec<usize>,
}

impl Source {
    /// A 3D marker (`_x, _y, _z`).
    pub fn is_marker(&self) -> bool {
        self.columns.len() == 3
    }

    /// A 2D midsagittal marker (`_x, _y` and no `_z`, as in MOCHA-TIMIT's EMA).
    pub fn is_marker_2d(&self) -> bool {
        self.columns.len() == 2
    }
}

/// Frames × coordinate columns of one utterance; NaN = missing.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub path: PathBuf,
    pub times_s: Vec<f64>,
    /// Coordinate column names in file order (`UL_x`, ..., or channel names).
    pub columns: Vec<String>,
    pub sources: Vec<Source>,
    /// frames × columns, row-major.
    pub data: Vec<f64>,
}

impl Track {
    pub fn frames(&self) -> usize {
        self.times_s.len()
    }

    pub fn width(&self) -> usize {
        self.columns.len()
    }

    pub fn row(&self, frame: usize) -> &[f64] {
        &self.data[frame * self.width()..(frame + 1) * self.width()]
    }

    pub fn source(&self, name: &str) -> Option<&Source> {
        self.sources.iter().find(|s| s.name == name)
    }

    /// The first value beyond [`MAX_ABS_VALUE`] is an error naming the file,
    /// the frame (its line, for a CSV) and the column.
    pub fn check_magnitudes(&self) -> Result<(), CorpusError> {
        let w = self.width();
        if let Some(i) = self.data.iter().position(|v| v.abs() > MAX_ABS_VALUE) {
            let (frame, c) = (i / w, i % w);
            let csv = self.path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
            let at = if csv { format!("line {}", frame + 2) } else { format!("frame {}", frame + 1) };
            return Err(CorpusError::Track {
                path: self.path.clone(),
                msg: format!(
                    "{at} (t = {} s), column `{}`: {:e} is no measurement (|value| > {MAX_ABS_VALUE:e}); mark lost samples as empty, nan, or the manifest's missing_value",
                    self.times_s[frame], self.columns[c], self.data[i]
                ),
            });
        }
        Ok(())
    }

    /// Builds a track from its parts, grouping `X_x, X_y, X_z` into markers.
    pub fn from_columns(path: PathBuf, times_s: Vec<f64>, columns: Vec<String>, data: Vec<f64>) -> Self {
        let sources = group_sources(&columns);
        Self { path, times_s, columns, sources, data }
    }

    /// Linear interpolation of every column at `times_s`. A time outside the
    /// track's first..last frame, or next to a missing value, gives NaN.
    pub fn resample_at(&self, times_s: &[f64]) -> Track {
        let w = self.width();
        let mut data = vec![f64::NAN; times_s.len() * w];
        let n = self.frames();
        let mut j = 0usize;
        for (i, &t) in times_s.iter().enumerate() {
            if n == 0 || !(t >= self.times_s[0] - 1e-9 && t <= self.times_s[n - 1] + 1e-9) {
                continue;
            }
            while j + 1 < n && self.times_s[j + 1] <= t {
                j += 1;
            }
            while j > 0 && self.times_s[j] > t {
                j -= 1;
            }
            let out = &mut data[i * w..(i + 1) * w];
            if j + 1 >= n || (t - self.times_s[j]).abs() < 1e-12 {
                out.copy_from_slice(self.row(j.min(n - 1)));
                continue;
            }
            let (t0, t1) = (self.times_s[j], self.times_s[j + 1]);
            let frac = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
            let (r0, r1) = (self.row(j), self.row(j + 1));
            for c in 0..w {
                // NaN on either side propagates: a gap stays a gap.
                out[c] = r0[c] + frac * (r1[c] - r0[c]);
            }
        }
        Track {
            path: self.path.clone(),
            times_s: times_s.to_vec(),
            columns: self.columns.clone(),
            sources: self.sources.clone(),
            data,
        }
    }
}

/// A frame-to-frame change of one column too large to be motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Jump {
    pub column: String,
    /// Time of the frame the value jumps to.
    pub time_s: f64,
    /// The change (track units).
    pub delta: f64,
    /// The change in robust standard deviations of the column's changes.
    pub z: f64,
}

/// Default thresholds of [`Track::jumps`].
pub const JUMP_Z: f64 = 25.0;
pub const JUMP_RANGE_FRACTION: f64 = 0.25;

/// The median of `v` (sorted in place; empty: 0).
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The `q` quantile of `v` (nearest rank; sorted in place; empty: 0).
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

impl Track {
    /// Physically implausible jumps: changes between consecutive measured
    /// frames that are both outliers among the column's changes (more than
    /// `z_min` robust standard deviations from their median, both taken
    /// over the changes that are not candidates: 1.4826 · MAD, or the 99th
    /// percentile of the deviations / 2.576 if that is larger, so that
    /// channels that mostly stand still and then move fast, like blendshape
    /// weights, are judged by their fast moments; and at least 1/1000 of
    /// the range below) and large against the column's
    /// motion (the candidates: more than `range_fraction` of its range,
    /// max − min, or of the median range of the track's columns if that is
    /// larger, in one
    /// frame: a column that barely moves is judged by how its neighbours
    /// move, so that its tiny steps are not glitches). Smooth articulation, however
    /// fast, moves a small part of its range between frames at tracking
    /// rates; a lost marker tracked onto another, a sentinel value, or a
    /// spike does not. A heuristic for `corpus --full`, not a filter: the
    /// data are left as they are.
    pub fn jumps(&self, z_min: f64, range_fraction: f64) -> Vec<Jump> {
        let w = self.width();
        let columns: Vec<Vec<(f64, f64)>> = (0..w)
            .map(|c| (0..self.frames()).map(|f| (self.times_s[f], self.data[f * w + c])).filter(|(_, v)| v.is_finite()).collect())
            .collect();
        let mut ranges: Vec<f64> = columns.iter().filter(|c| !c.is_empty()).map(|c| value_range(c)).collect();
        let typical = median(&mut ranges);
        let mut out = Vec::new();
        for (c, col) in columns.iter().enumerate() {
            if col.len() < 8 {
                continue;
            }
            let deltas: Vec<(f64, f64)> = col.windows(2).map(|p| (p[1].0, p[1].1 - p[0].1)).collect();
            let yardstick = value_range(col).max(typical);
            let big = range_fraction * yardstick;
            // The scale of motion from the changes that are not candidates,
            // so that the glitches do not widen their own yardstick.
            let mut calm: Vec<f64> = deltas.iter().map(|x| x.1).filter(|d| d.abs() <= big).collect();
            let med = median(&mut calm);
            let mut dev: Vec<f64> = calm.iter().map(|d| (d - med).abs()).collect();
            let fast = quantile(&mut dev, 0.99) / 2.576;
            let sigma = (1.4826 * median(&mut dev)).max(fast).max(1e-3 * yardstick);
            for &(t, delta) in &deltas {
                let z = if sigma > 0.0 { (delta - med).abs() / sigma } else { f64::INFINITY };
                if delta.abs() > big && z > z_min {
                    out.push(Jump { column: self.columns[c].clone(), time_s: t, delta, z });
                }
            }
        }
        out.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        out
    }
}

/// max − min of a column's values.
fn value_range(col: &[(f64, f64)]) -> f64 {
    let (lo, hi) = col.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x.1), hi.max(x.1)));
    hi - lo
}

/// Groups `X_x, X_y, X_z` (adjacent or not, in any order) into marker `X`,
/// and `X_x, X_y` with no `X_z` into the midsagittal 2D marker `X`; any
/// other column is a scalar channel. Every column belongs to exactly
/// one source; sources keep the order of their first column.
pub fn group_sources(columns: &[String]) -> Vec<Source> {
    // The first column of each name: lookups stay linear in the column count.
    let mut first: HashMap<&str, usize> = HashMap::with_capacity(columns.len());
    for (i, c) in columns.iter().enumerate() {
        first.entry(c.as_str()).or_insert(i);
    }
    // Pass 1: the markers, each claiming its three columns, or two when it
    // has no `_z` (a column claimed already, by a repeated name, leaves the
    // later `_x` a channel).
    let mut marker_of: Vec<Option<usize>> = vec![None; columns.len()];
    let mut markers: Vec<(String, Vec<usize>)> = Vec::new();
    let mut name = String::new();
    for (i, c) in columns.iter().enumerate() {
        let Some(base) = c.strip_suffix("_x") else { continue };
        let mut find = |suffix: &str| {
            name.clear();
            name.push_str(base);
            name.push_str(suffix);
            first.get(name.as_str()).copied()
        };
        let cols: Vec<usize> = match (find("_y"), find("_z")) {
            (Some(y), Some(z)) => vec![i, y, z],
            (Some(y), None) => vec![i, y],
            _ => continue,
        };
        if cols.iter().all(|&k| marker_of[k].is_none()) {
            for &k in &cols {
                marker_of[k] = Some(markers.len());
            }
            markers.push((base.to_string(), cols));
        }
    }
    // Pass 2: sources in the order of their first column.
    let mut emitted = vec![false; markers.len()];
    let mut sources: Vec<Source> = Vec::with_capacity(columns.len());
    for (i, c) in columns.iter().enumerate() {
        match marker_of[i] {
            Some(m) if !emitted[m] => {
                emitted[m] = true;
                sources.push(Source { name: markers[m].0.clone(), columns: markers[m].1.clone() });
            }
            Some(_) => {}
            None => sources.push(Source { name: c.clone(), columns: vec![i] }),
        }
    }
    sources
}

fn parse_value(field: &str) -> Option<f64> {
    let f = field.trim();
    if f.is_empty() || f.eq_ignore_ascii_case("nan") {
        return Some(f64::NAN);
    }
    f.parse::<f64>().ok()
}

/// Reads a FORMAT.md tracks CSV. Errors name the file and the line.
pub fn read_csv(path: &Path) -> Result<Track, CorpusError> {
    let file = std::fs::File::open(path).map_err(|error| CorpusError::Io { path: path.to_owned(), error })?;
    read_csv_from(std::io::BufReader::new(file), path)
}

/// [`read_csv`] from any reader (`path` is for messages).
pub fn read_csv_from<R: std::io::Read>(reader: R, path: &Path) -> Result<Track, CorpusError> {
    let bad = |line: u64, msg: String| CorpusError::Csv { path: path.to_owned(), line, msg };
    let mut rdr = csv::ReaderBuilder::new().has_headers(true).flexible(true).from_reader(reader);
    let headers = rdr.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    if headers.is_empty() || headers.get(0).map(str::trim) != Some("time_s") {
        return Err(bad(1, "the first column must be `time_s`".into()));
    }
    let columns: Vec<String> = headers.iter().skip(1).map(|h| h.trim().to_string()).collect();
    if columns.is_empty() {
        return Err(bad(1, "no track columns after `time_s`".into()));
    }
    let mut seen = HashSet::with_capacity(columns.len());
    for (i, c) in columns.iter().enumerate() {
        if c.is_empty() {
            return Err(bad(1, format!("column {} has an empty name", i + 2)));
        }
        if c == "time_s" || !seen.insert(c.as_str()) {
            return Err(bad(1, format!("column `{c}` appears twice")));
        }
    }
    let width = columns.len();
    let mut times = Vec::new();
    let mut data = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        let more = rdr.read_record(&mut record).map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            bad(line, e.to_string())
        })?;
        if !more {
            break;
        }
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        if record.len() != width + 1 {
            return Err(bad(line, format!("{} fields, the header has {}", record.len(), width + 1)));
        }
        let t = record[0].trim().parse::<f64>().map_err(|_| bad(line, format!("time_s `{}` is not a number", &record[0])))?;
        if !t.is_finite() {
            return Err(bad(line, format!("time_s is {t}")));
        }
        if let Some(&prev) = times.last() {
            if !(t > prev) {
                return Err(bad(line, format!("time_s {t} does not increase (previous {prev})")));
            }
        }
        times.push(t);
        for (c, field) in record.iter().skip(1).enumerate() {
            let v = parse_value(field)
                .ok_or_else(|| bad(line, format!("`{field}` in column `{}` is not a number", columns[c])))?;
            if v.is_infinite() {
                return Err(bad(line, format!("column `{}` is {v}", columns[c])));
            }
            if v.abs() > MAX_ABS_VALUE {
                return Err(bad(
                    line,
                    format!("column `{}`: {v:e} is no measurement (|value| > {MAX_ABS_VALUE:e}); mark lost samples as empty, nan, or the manifest's missing_value", columns[c]),
                ));
            }
            data.push(v);
        }
    }
    if times.is_empty() {
        return Err(bad(1, "no frames".into()));
    }
    Ok(Track::from_columns(path.to_owned(), times, columns, data))
}

/// Writes a track as FORMAT.md CSV (NaN written as `nan`), atomically.
pub fn write_csv(path: &Path, track: &Track) -> std::io::Result<()> {
    let w = track.width();
    write_table(path, &track.times_s, &track.columns, |f, c| track.data[f * w + c])
}

/// Writes frames × columns values (a trajectory matrix) as a tracks CSV in
/// the layout of [`write_csv`], atomically.
pub fn write_matrix_csv(path: &Path, times_s: &[f64], columns: &[String], x: &nalgebra::DMatrix<f64>) -> std::io::Result<()> {
    write_table(path, times_s, columns, |f, c| x[(f, c)])
}

/// `time_s` then the columns, one row a frame; NaN written as `nan`.
fn write_table(path: &Path, times_s: &[f64], columns: &[String], value: impl Fn(usize, usize) -> f64) -> std::io::Result<()> {
    crate::io::write_atomic(path, |w| {
        use std::io::Write;
        write!(w, "time_s")?;
        for c in columns {
            write!(w, ",{c}")?;
        }
        writeln!(w)?;
        for (f, t) in times_s.iter().enumerate() {
            write!(w, "{t}")?;
            for c in 0..columns.len() {
                let v = value(f, c);
                if v.is_nan() {
                    write!(w, ",nan")?;
                } else {
                    write!(w, ",{v}")?;
                }
            }
            writeln!(w)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Track, CorpusError> {
        read_csv_from(s.as_bytes(), Path::new("t.csv"))
    }

    #[test]
    fn groups_markers_and_channels() {
        let t = parse("time_s,A_x,A_y,A_z,jaw,B_x\n0,1,2,3,0.5,9\n0.1,,nan,3,0.6,8\n").unwrap();
        assert_eq!(t.sources.len(), 3);
        assert_eq!(t.sources[0], Source { name: "A".into(), columns: vec![0, 1, 2] });
        assert_eq!(t.sources[1].name, "jaw");
        assert_eq!(t.sources[2].name, "B_x");
        assert!(t.row(1)[0].is_nan() && t.row(1)[1].is_nan());
    }

    #[test]
    fn errors_name_file_and_line() {
        let e = parse("time_s,a\n0,1\n0.1,2,3\n").unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("line 3"), "{e}");
        let e = parse("time_s,a\n0,1\n0,2\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("does not increase"), "{e}");
        let e = parse("time_s,a\n0,x\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("not a number"), "{e}");
        let e = parse("t,a\n0,1\n").unwrap_err().to_string();
        assert!(e.contains("time_s"), "{e}");
    }

    /// Found by review, confirmed by timing: a header of 20,000 `*_x`
    /// columns (200 KB) took 34 s, each column searching all the others
    /// through a freshly formatted name (the duplicate check was quadratic too).
    #[test]
    fn wide_csv_header_is_linear() {
        let n = 60_000;
        let header: Vec<String> = (0..n).map(|i| format!("m{}_{}", i / 3, ["x", "y", "z"][i % 3])).collect();
        let text = format!("time_s,{}\n0,{}\n", header.join(","), vec!["1"; n].join(","));
        let t0 = std::time::Instant::now();
        let t = parse(&text).unwrap();
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{:?}", t0.elapsed());
        assert_eq!(t.width(), n);
        assert_eq!(t.sources.len(), n / 3);
        assert_eq!(t.sources[n / 3 - 1], Source { name: format!("m{}", n / 3 - 1), columns: vec![n - 3, n - 2, n - 1] });
        let m = parse("time_s,a_x,b,a_z,a_y,a_x2\n0,1,2,3,4,5\n").unwrap();
        assert_eq!(m.sources[0], Source { name: "a".into(), columns: vec![0, 3, 2] });
        assert_eq!(m.sources.len(), 3);
        let e = parse("time_s,a,b,a\n0,1,2,3\n").unwrap_err().to_string();
        assert!(e.contains("`a` appears twice"), "{e}");
    }

    /// Found by the `tracks_csv` fuzz target: a `_y` (or `_z`) column before
    /// its `_x` became a channel of its own and then also a coordinate of the
    /// marker, so the sources held that column twice.
    #[test]
    fn csv_y_before_x_is_one_marker() {
        let t = parse("time_s,A_y,jaw,A_x,B_z,B_y,A_z,B_x\n0,1,2,3,4,5,6,7\n").unwrap();
        assert_eq!(
            t.sources,
            vec![
                Source { name: "A".into(), columns: vec![2, 0, 5] },
                Source { name: "jaw".into(), columns: vec![1] },
                Source { name: "B".into(), columns: vec![6, 4, 3] },
            ]
        );
        // Repeated names (possible through Track::from_columns): each column once.
        let cols: Vec<String> = ["A_x", "A_y", "A_z", "A_x"].iter().map(|s| s.to_string()).collect();
        let s = group_sources(&cols);
        assert_eq!(s.iter().map(|s| s.columns.len()).sum::<usize>(), 4);
        assert_eq!(s[1], Source { name: "A_x".into(), columns: vec![3] });
    }

    /// Midsagittal data (MOCHA-TIMIT's EMA: `_x, _y` only) groups into 2D
    /// markers; a lone `_x` stays a channel, and a `_z` makes a 3D marker.
    #[test]
    fn xy_pairs_are_2d_markers() {
        let t = parse("time_s,TT_x,TT_y,F0_x,UL_y,UL_x,LL_x,LL_y,LL_z\n0,1,2,3,4,5,6,7,8\n").unwrap();
        assert_eq!(
            t.sources,
            vec![
                Source { name: "TT".into(), columns: vec![0, 1] },
                Source { name: "F0_x".into(), columns: vec![2] },
                Source { name: "UL".into(), columns: vec![4, 3] },
                Source { name: "LL".into(), columns: vec![5, 6, 7] },
            ]
        );
        assert!(t.sources[0].is_marker_2d() && !t.sources[0].is_marker());
        assert!(t.sources[3].is_marker());
    }

    /// A smooth trajectory with a spike, a step and a dropout to 0: the
    /// spike's two edges and the step are flagged with their times, the
    /// smooth motion (fast as it is) is not, and a constant column is quiet.
    #[test]
    fn jumps_flag_spikes_and_steps_not_motion() {
        let n = 400;
        let mut text = String::from("time_s,a,b,still\n");
        for f in 0..n {
            let t = f as f64 / 100.0;
            let mut a = 10.0 * (2.0 * std::f64::consts::PI * 4.0 * t).sin();
            if f == 150 {
                a += 80.0;
            }
            let b = if f < 300 { 1.0 + 0.1 * (t * 7.0).cos() } else { 40.0 + 0.1 * (t * 7.0).cos() };
            text.push_str(&format!("{t},{a},{b},5\n"));
        }
        let track = parse(&text).unwrap();
        let jumps = track.jumps(JUMP_Z, JUMP_RANGE_FRACTION);
        let of = |c: &str| jumps.iter().filter(|j| j.column == c).map(|j| (j.time_s * 100.0).round() as usize).collect::<Vec<_>>();
        assert_eq!(of("a"), vec![150, 151], "{jumps:?}");
        assert_eq!(of("b"), vec![300], "{jumps:?}");
        assert!(of("still").is_empty());
        // No glitch: nothing flagged.
        let smooth: String = std::iter::once("time_s,a\n".to_string()).chain((0..n).map(|f| format!("{},{}\n", f as f64 / 100.0, 10.0 * (f as f64 * 0.25).sin()))).collect();
        assert!(parse(&smooth).unwrap().jumps(JUMP_Z, JUMP_RANGE_FRACTION).is_empty());
    }

    #[test]
    fn absurd_values_name_file_and_line() {
        let e = parse("time_s,a,b\n0,1,2\n0.1,1e300,2\n").unwrap_err().to_string();
        assert!(e.contains("t.csv, line 3") && e.contains("`a`") && e.contains("1e300"), "{e}");
        // Through a C3D-like path (no CSV line numbers): frame and time.
        let t = Track::from_columns(PathBuf::from("x.c3d"), vec![0.0, 0.01], vec!["m_x".into()], vec![1.0, -3e200]);
        let e = t.check_magnitudes().unwrap_err().to_string();
        assert!(e.contains("x.c3d") && e.contains("frame 2") && e.contains("m_x"), "{e}");
    }

    #[test]
    fn resampling_interpolates_and_keeps_gaps() {
        let t = parse("time_s,a,b\n0,0,0\n0.1,1,nan\n0.2,3,2\n").unwrap();
        let r = t.resample_at(&[-0.05, 0.0, 0.05, 0.15, 0.2, 0.25]);
        let col = |c: usize| (0..6).map(|i| r.row(i)[c]).collect::<Vec<_>>();
        let a = col(0);
        assert!(a[0].is_nan() && a[5].is_nan());
        assert!((a[1] - 0.0).abs() < 1e-12 && (a[2] - 0.5).abs() < 1e-12);
        assert!((a[3] - 2.0).abs() < 1e-12 && (a[4] - 3.0).abs() < 1e-12);
        let b = col(1);
        assert!(b[2].is_nan() && b[3].is_nan() && b[4] == 2.0);
    }
}
