//! Praat TextGrids (FORMAT.md v1.1: `labels/<id>.TextGrid`): phone and word
//! labels on the audio's clock.
//!
//! Both of Praat's text formats are read, the long one (`xmin = 0`,
//! `intervals [1]:` ...) and the short one (the bare values), the way Praat
//! itself reads them: a stream of numbers, strings (`"..."`, a doubled `""`
//! for a quote, line breaks allowed) and flags (`<exists>`), where anything
//! else is a label that is skipped, `[...]` is skipped and `!` starts a
//! comment to the end of the line. The bytes are UTF-8 (a BOM allowed) or
//! UTF-16 with its BOM, either byte order, as Praat writes them; anything
//! else is an error naming the line of the first bad byte.
//!
//! Checked: the header, counts that match the items, finite times with
//! `xmin < xmax` in every interval, intervals and points in time order and
//! not overlapping, inside the grid (a tier's span widens to its items). [`TextGrid::check_within`] checks the
//! tiers against the audio's duration. [`TextGrid::to_long_text`] writes
//! the long format (UTF-8), which Praat and praatio read.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Seconds two interval boundaries may overlap by before it is an error:
/// writers round times to 6 decimals (vtl-synth's plan) or to 17 digits
/// (Praat), and the next interval's start is written from the same value.
pub const OVERLAP_TOLERANCE_S: f64 = 1e-6;

#[derive(Debug, thiserror::Error)]
pub enum TextGridError {
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}, line {line}: {msg}")]
    Parse { path: PathBuf, line: usize, msg: String },
    #[error("{path}: {msg}")]
    Check { path: PathBuf, msg: String },
}

/// One labelled stretch of an interval tier.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    pub start_s: f64,
    pub end_s: f64,
    pub label: String,
}

/// One labelled instant of a point ("text") tier.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Point {
    pub time_s: f64,
    pub label: String,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TierItems {
    Intervals(Vec<Interval>),
    Points(Vec<Point>),
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tier {
    pub name: String,
    pub start_s: f64,
    pub end_s: f64,
    pub items: TierItems,
}

impl Tier {
    /// The tier's intervals (none for a point tier).
    pub fn intervals(&self) -> &[Interval] {
        match &self.items {
            TierItems::Intervals(v) => v,
            TierItems::Points(_) => &[],
        }
    }

    /// The interval holding `t_s` (the later one on a shared boundary).
    pub fn interval_at(&self, t_s: f64) -> Option<&Interval> {
        let v = self.intervals();
        let i = v.partition_point(|iv| iv.start_s <= t_s);
        v.get(i.checked_sub(1)?).filter(|iv| t_s < iv.end_s)
    }

    pub fn kind(&self) -> &'static str {
        match self.items {
            TierItems::Intervals(_) => "IntervalTier",
            TierItems::Points(_) => "TextTier",
        }
    }

    /// Items in the tier (intervals or points).
    pub fn len(&self) -> usize {
        match &self.items {
            TierItems::Intervals(v) => v.len(),
            TierItems::Points(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TextGrid {
    pub start_s: f64,
    pub end_s: f64,
    pub tiers: Vec<Tier>,
}

/// Reads and checks the TextGrid at `path`.
pub fn read(path: &Path) -> Result<TextGrid, TextGridError> {
    let bytes = std::fs::read(path).map_err(|error| TextGridError::Io { path: path.to_owned(), error })?;
    let text = decode(&bytes).map_err(|(line, msg)| TextGridError::Parse { path: path.to_owned(), line, msg })?;
    parse(&text).map_err(|(line, msg)| TextGridError::Parse { path: path.to_owned(), line, msg })
}

/// The text of a TextGrid file: UTF-16 (either byte order) after its BOM,
/// else UTF-8 (a BOM skipped). `Err((line, message))`.
pub fn decode(bytes: &[u8]) -> Result<String, (usize, String)> {
    let utf16 = |be: bool| {
        let body = &bytes[2..];
        if body.len() % 2 != 0 {
            return Err((1 + body.iter().filter(|&&b| b == b'\n').count(), "UTF-16 text with an odd number of bytes".to_string()));
        }
        let units = body.chunks_exact(2).map(|c| if be { u16::from_be_bytes([c[0], c[1]]) } else { u16::from_le_bytes([c[0], c[1]]) });
        let mut out = String::with_capacity(body.len() / 2);
        for (k, ch) in char::decode_utf16(units).enumerate() {
            match ch {
                Ok(c) => out.push(c),
                Err(_) => return Err((line_of(&out), format!("invalid UTF-16 (unpaired surrogate at character {k})"))),
            }
        }
        Ok(out)
    };
    match bytes {
        [0xFE, 0xFF, ..] => utf16(true),
        [0xFF, 0xFE, ..] => utf16(false),
        _ => {
            let body = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
            std::str::from_utf8(body).map(str::to_owned).map_err(|e| {
                let line = 1 + body[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
                let hint = if body.contains(&0) { " (UTF-16 without a byte-order mark?)" } else { " (save it as UTF-8 or UTF-16)" };
                (line, format!("not UTF-8: invalid byte 0x{:02X}{hint}", body[e.valid_up_to()]))
            })
        }
    }
}

fn line_of(text: &str) -> usize {
    1 + text.matches('\n').count()
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Number(f64),
    Text(String),
    Flag(String),
}

/// Praat's token stream (see the module doc): (token, line).
fn tokens(text: &str) -> Result<Vec<(Token, usize)>, (usize, String)> {
    let mut out = Vec::new();
    let mut line = 1;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\n' => line += 1,
            '!' => {
                while chars.next_if(|&c| c != '\n').is_some() {}
            }
            '[' => {
                let start = line;
                loop {
                    match chars.next() {
                        Some(']') => break,
                        Some('\n') => line += 1,
                        Some(_) => {}
                        None => return Err((start, "a `[` without its `]`".into())),
                    }
                }
            }
            '"' => {
                let start = line;
                let mut s = String::new();
                loop {
                    match chars.next() {
                        Some('"') if chars.next_if_eq(&'"').is_some() => s.push('"'),
                        Some('"') => break,
                        Some(ch) => {
                            line += usize::from(ch == '\n');
                            s.push(ch);
                        }
                        None => return Err((start, "a string without its closing quote".into())),
                    }
                }
                out.push((Token::Text(s), start));
            }
            '<' => {
                let mut s = String::new();
                while let Some(ch) = chars.next_if(|&c| c != '>' && c != '\n') {
                    s.push(ch);
                }
                if chars.next_if_eq(&'>').is_none() {
                    return Err((line, format!("a flag `<{s}` without its `>`")));
                }
                out.push((Token::Flag(s), line));
            }
            c if c.is_ascii_digit() || c == '-' || c == '+' || c == '.' => {
                let mut s = String::from(c);
                while let Some(ch) = chars.next_if(|&c| c.is_ascii_alphanumeric() || "+-.".contains(c)) {
                    s.push(ch);
                }
                let v: f64 = s.parse().map_err(|_| (line, format!("`{s}` is not a number")))?;
                out.push((Token::Number(v), line));
            }
            _ => {}
        }
    }
    Ok(out)
}

struct Reader {
    tokens: std::vec::IntoIter<(Token, usize)>,
    line: usize,
}

impl Reader {
    fn next(&mut self, what: &str) -> Result<Token, (usize, String)> {
        match self.tokens.next() {
            Some((t, line)) => {
                self.line = line;
                Ok(t)
            }
            None => Err((self.line, format!("the file ends where {what} should be"))),
        }
    }

    fn number(&mut self, what: &str) -> Result<f64, (usize, String)> {
        match self.next(what)? {
            Token::Number(v) if v.is_finite() => Ok(v),
            Token::Number(v) => Err((self.line, format!("{what} is {v}, not a finite number"))),
            t => Err((self.line, format!("expected {what} (a number), found {}", describe(&t)))),
        }
    }

    fn text(&mut self, what: &str) -> Result<String, (usize, String)> {
        match self.next(what)? {
            Token::Text(s) => Ok(s),
            t => Err((self.line, format!("expected {what} (a quoted string), found {}", describe(&t)))),
        }
    }

    fn count(&mut self, what: &str) -> Result<usize, (usize, String)> {
        let v = self.number(what)?;
        let remaining = self.tokens.len();
        if v < 0.0 || v.fract() != 0.0 || v > remaining as f64 {
            return Err((self.line, format!("{what} {v} is not a count of the items that follow")));
        }
        Ok(v as usize)
    }
}

fn describe(t: &Token) -> String {
    match t {
        Token::Number(v) => format!("the number {v}"),
        Token::Text(s) => format!("the string \"{s}\""),
        Token::Flag(s) => format!("<{s}>"),
    }
}

/// Parses a TextGrid's text, long or short format, and checks it.
/// `Err((line, message))`.
pub fn parse(text: &str) -> Result<TextGrid, (usize, String)> {
    let mut r = Reader { tokens: tokens(text)?.into_iter(), line: 1 };
    if r.text("the file type")? != "ooTextFile" {
        return Err((r.line, "not a Praat text file (File type = \"ooTextFile\" expected)".into()));
    }
    let class = r.text("the object class")?;
    if class != "TextGrid" {
        return Err((r.line, format!("object class \"{class}\", not \"TextGrid\"")));
    }
    let (start_s, end_s) = (r.number("xmin")?, r.number("xmax")?);
    if !(start_s < end_s) {
        return Err((r.line, format!("the TextGrid's xmin {start_s} is not below its xmax {end_s}")));
    }
    let tiers = match r.next("tiers? <exists>")? {
        Token::Flag(f) if f == "exists" => r.count("the tier count")?,
        Token::Flag(f) if f == "absent" => 0,
        t => return Err((r.line, format!("expected <exists> or <absent>, found {}", describe(&t)))),
    };
    let mut grid = TextGrid { start_s, end_s, tiers: Vec::with_capacity(tiers) };
    for k in 0..tiers {
        let tier = read_tier(&mut r, k + 1, start_s, end_s)?;
        if tier.start_s < start_s - OVERLAP_TOLERANCE_S || tier.end_s > end_s + OVERLAP_TOLERANCE_S {
            return Err((r.line, format!("tier \"{}\" ({}–{} s) lies outside the TextGrid ({start_s}–{end_s} s)", tier.name, tier.start_s, tier.end_s)));
        }
        grid.tiers.push(tier);
    }
    if let Some((t, line)) = r.tokens.next() {
        return Err((line, format!("{} after the last of {tiers} tiers", describe(&t))));
    }
    Ok(grid)
}

/// Tier `k` (from 1) of a grid spanning `grid_lo..grid_hi`. Items outside
/// the tier's own span but inside the grid's widen the tier: praatio pads a
/// tier that starts late with an empty interval from the grid's start and
/// keeps the tier's xmin (and reads the tier back as the wider span).
fn read_tier(r: &mut Reader, k: usize, grid_lo: f64, grid_hi: f64) -> Result<Tier, (usize, String)> {
    let class = r.text(&format!("tier {k}'s class"))?;
    let name = r.text(&format!("tier {k}'s name"))?;
    let (start_s, end_s) = (r.number("the tier's xmin")?, r.number("the tier's xmax")?);
    if !(start_s <= end_s) {
        return Err((r.line, format!("tier \"{name}\": xmin {start_s} is above xmax {end_s}")));
    }
    let n = r.count(&format!("tier \"{name}\"'s item count"))?;
    let (lo, hi) = (start_s.min(grid_lo), end_s.max(grid_hi));
    let (items, first, last) = match class.as_str() {
        "IntervalTier" => {
            let v = read_intervals(r, &name, n, lo, hi)?;
            let span = (v.first().map(|i| i.start_s), v.last().map(|i| i.end_s));
            (TierItems::Intervals(v), span.0, span.1)
        }
        "TextTier" | "PointTier" => {
            let v = read_points(r, &name, n, lo, hi)?;
            let span = (v.first().map(|p| p.time_s), v.last().map(|p| p.time_s));
            (TierItems::Points(v), span.0, span.1)
        }
        other => return Err((r.line, format!("tier \"{name}\": class \"{other}\" is neither IntervalTier nor TextTier"))),
    };
    let start_s = first.map_or(start_s, |f| f.min(start_s));
    let end_s = last.map_or(end_s, |l| l.max(end_s));
    Ok(Tier { name, start_s, end_s, items })
}

fn read_intervals(r: &mut Reader, name: &str, n: usize, lo: f64, hi: f64) -> Result<Vec<Interval>, (usize, String)> {
    let mut out: Vec<Interval> = Vec::with_capacity(n);
    for i in 1..=n {
        let start_s = r.number("an interval's xmin")?;
        let at = r.line;
        let end_s = r.number("an interval's xmax")?;
        let label = r.text("an interval's text")?;
        r.line = at;
        if !(start_s < end_s) {
            return Err((r.line, format!("tier \"{name}\", interval {i} (\"{label}\"): xmin {start_s} is not below xmax {end_s}")));
        }
        if start_s < lo - OVERLAP_TOLERANCE_S || end_s > hi + OVERLAP_TOLERANCE_S {
            return Err((r.line, format!("tier \"{name}\", interval {i} (\"{label}\"): {start_s}–{end_s} s lies outside the TextGrid ({lo}–{hi} s)")));
        }
        if let Some(prev) = out.last().filter(|p| start_s < p.end_s - OVERLAP_TOLERANCE_S) {
            return Err((
                r.line,
                format!("tier \"{name}\", interval {i} (\"{label}\", from {start_s} s) overlaps the interval before it (\"{}\", to {} s)", prev.label, prev.end_s),
            ));
        }
        out.push(Interval { start_s, end_s, label });
    }
    Ok(out)
}

fn read_points(r: &mut Reader, name: &str, n: usize, lo: f64, hi: f64) -> Result<Vec<Point>, (usize, String)> {
    let mut out: Vec<Point> = Vec::with_capacity(n);
    for i in 1..=n {
        let time_s = r.number("a point's time")?;
        let at = r.line;
        let label = r.text("a point's mark")?;
        r.line = at;
        if time_s < lo - OVERLAP_TOLERANCE_S || time_s > hi + OVERLAP_TOLERANCE_S {
            return Err((r.line, format!("tier \"{name}\", point {i} (\"{label}\"): {time_s} s lies outside the TextGrid ({lo}–{hi} s)")));
        }
        if out.last().is_some_and(|p| time_s <= p.time_s) {
            return Err((r.line, format!("tier \"{name}\", point {i} (\"{label}\", {time_s} s) is not after the point before it")));
        }
        out.push(Point { time_s, label });
    }
    Ok(out)
}

impl TextGrid {
    pub fn tier(&self, name: &str) -> Option<&Tier> {
        self.tiers.iter().find(|t| t.name == name)
    }

    /// Tiers that end after `duration_s` (+ `tolerance_s`): labels beyond
    /// the audio. `path` names the file in the error.
    pub fn check_within(&self, duration_s: f64, tolerance_s: f64, path: &Path) -> Result<(), TextGridError> {
        let last_item = |t: &Tier| match &t.items {
            TierItems::Intervals(v) => v.iter().rev().find(|iv| !iv.label.trim().is_empty()).map(|iv| iv.end_s),
            TierItems::Points(v) => v.last().map(|p| p.time_s),
        };
        for t in &self.tiers {
            // An empty trailing interval past the end is padding, not a label.
            if let Some(end) = last_item(t).filter(|&e| e > duration_s + tolerance_s) {
                return Err(TextGridError::Check {
                    path: path.to_owned(),
                    msg: format!("tier \"{}\" has labels up to {end:.3} s, beyond the audio's {duration_s:.3} s", t.name),
                });
            }
        }
        Ok(())
    }

    /// Praat's long text format (what Praat's "Save as text file" writes).
    pub fn to_long_text(&self) -> String {
        let q = |s: &str| s.replace('"', "\"\"");
        let mut o = String::new();
        let _ = write!(o, "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\nxmin = {}\nxmax = {}\n", self.start_s, self.end_s);
        let _ = write!(o, "tiers? <exists>\nsize = {}\nitem []:\n", self.tiers.len());
        for (k, t) in self.tiers.iter().enumerate() {
            let _ = write!(o, "    item [{}]:\n        class = \"{}\"\n        name = \"{}\"\n", k + 1, t.kind(), q(&t.name));
            let _ = write!(o, "        xmin = {}\n        xmax = {}\n", t.start_s, t.end_s);
            match &t.items {
                TierItems::Intervals(v) => {
                    let _ = writeln!(o, "        intervals: size = {}", v.len());
                    for (i, iv) in v.iter().enumerate() {
                        let _ = write!(o, "        intervals [{}]:\n            xmin = {}\n            xmax = {}\n", i + 1, iv.start_s, iv.end_s);
                        let _ = writeln!(o, "            text = \"{}\"", q(&iv.label));
                    }
                }
                TierItems::Points(v) => {
                    let _ = writeln!(o, "        points: size = {}", v.len());
                    for (i, p) in v.iter().enumerate() {
                        let _ = write!(o, "        points [{}]:\n            number = {}\n", i + 1, p.time_s);
                        let _ = writeln!(o, "            mark = \"{}\"", q(&p.label));
                    }
                }
            }
        }
        o
    }

    /// Writes the long format, UTF-8, to `path` (a temporary file, then renamed).
    pub fn write(&self, path: &Path) -> Result<(), TextGridError> {
        let io = |error| TextGridError::Io { path: path.to_owned(), error };
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(io)?;
        std::io::Write::write_all(&mut tmp, self.to_long_text().as_bytes()).map_err(io)?;
        tmp.persist(path).map_err(|e| io(e.error))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LONG: &str = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\nxmin = 0\nxmax = 2\ntiers? <exists>\nsize = 2\nitem []:\n    item [1]:\n        class = \"IntervalTier\"\n        name = \"phones\"\n        xmin = 0\n        xmax = 2\n        intervals: size = 3\n        intervals [1]:\n            xmin = 0\n            xmax = 0.5\n            text = \"\"\n        intervals [2]:\n            xmin = 0.5\n            xmax = 1.25\n            text = \"a \"\"b\"\"\nc\"\n        intervals [3]:\n            xmin = 1.25\n            xmax = 2\n            text = \"m\"\n    item [2]:\n        class = \"TextTier\"\n        name = \"tones\"\n        xmin = 0\n        xmax = 2\n        points: size = 1\n        points [1]:\n            number = 1.5\n            mark = \"H*\"\n";

    #[test]
    fn long_format_with_quotes_newlines_and_points() {
        let g = parse(LONG).unwrap();
        assert_eq!((g.start_s, g.end_s, g.tiers.len()), (0.0, 2.0, 2));
        let p = g.tier("phones").unwrap();
        assert_eq!(p.intervals()[1], Interval { start_s: 0.5, end_s: 1.25, label: "a \"b\"\nc".into() });
        assert_eq!(p.interval_at(1.25).unwrap().label, "m");
        assert_eq!(p.interval_at(0.1).unwrap().label, "");
        assert!(p.interval_at(2.0).is_none());
        assert_eq!(g.tier("tones").unwrap().items, TierItems::Points(vec![Point { time_s: 1.5, label: "H*".into() }]));
        // The writer's text reads back to the same grid.
        assert_eq!(parse(&g.to_long_text()).unwrap(), g);
    }

    #[test]
    fn short_format_and_utf16_read_the_same() {
        let g = parse(LONG).unwrap();
        let short = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n2\n<exists>\n2\n\"IntervalTier\"\n\"phones\"\n0\n2\n3\n0\n0.5\n\"\"\n0.5\n1.25\n\"a \"\"b\"\"\nc\"\n1.25\n2\n\"m\"\n\"TextTier\"\n\"tones\"\n0\n2\n1\n1.5\n\"H*\"\n";
        assert_eq!(parse(short).unwrap(), g);
        for be in [true, false] {
            let mut bytes = if be { vec![0xFE, 0xFF] } else { vec![0xFF, 0xFE] };
            for u in LONG.encode_utf16() {
                bytes.extend(if be { u.to_be_bytes() } else { u.to_le_bytes() });
            }
            assert_eq!(parse(&decode(&bytes).unwrap()).unwrap(), g);
        }
        let mut bom = b"\xEF\xBB\xBF".to_vec();
        bom.extend(LONG.as_bytes());
        assert_eq!(parse(&decode(&bom).unwrap()).unwrap(), g);
    }

    #[test]
    fn bad_files_name_the_line() {
        let overlap = LONG.replace("            xmin = 1.25\n            xmax = 2\n", "            xmin = 1.2\n            xmax = 2\n");
        let (line, msg) = parse(&overlap).unwrap_err();
        assert_eq!(line, 25, "the line of the interval's xmin: {msg}");
        assert!(msg.contains("overlaps the interval before it"), "{msg}");
        let outside = LONG.replace("            xmax = 2\n            text = \"m\"", "            xmax = 2.5\n            text = \"m\"");
        assert!(parse(&outside).unwrap_err().1.contains("lies outside the TextGrid"));
        let (line, msg) = decode(b"File type = \"ooTextFile\"\n\"caf\xE9\"").unwrap_err();
        assert_eq!(line, 2);
        assert!(msg.contains("not UTF-8"), "{msg}");
        assert!(parse(&LONG.replace("size = 3", "size = 4")).unwrap_err().1.contains("expected an interval's xmin"));
        assert!(parse(&LONG.replace("size = 3", "size = 2")).is_err());
        assert!(parse(&LONG.replace("\"TextGrid\"", "\"Sound\"")).unwrap_err().1.contains("not \"TextGrid\""));
        assert!(parse(&LONG.replace("xmax = 1.25", "xmax = 1e999")).is_err());
        let truncated = &LONG[..LONG.len() / 2];
        assert!(parse(truncated).unwrap_err().1.contains("the file ends where"));
    }

    #[test]
    fn labels_beyond_the_audio_are_refused() {
        let g = parse(LONG).unwrap();
        assert!(g.check_within(2.0, 0.0, Path::new("x.TextGrid")).is_ok());
        let e = g.check_within(1.5, 0.01, Path::new("x.TextGrid")).unwrap_err().to_string();
        assert!(e.contains("x.TextGrid") && e.contains("\"phones\"") && e.contains("beyond the audio"), "{e}");
    }
}
