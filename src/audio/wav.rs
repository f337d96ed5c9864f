//! The project's own WAV reader: RIFF, RF64 and BW64 containers, read as a
//! stream (no seeking), with every size checked before it is trusted.
//!
//! Why not hound: it refuses streamed files (data size 0xFFFFFFFF, what
//! `ffmpeg … -f wav pipe:` writes), odd-sized chunks before `data` (valid
//! RIFF: chunks are padded to an even size), A-law, µ-law, 64-bit float and
//! RF64, all of which real recorders and converters write.
//!
//! What is read:
//! - sample encodings: unsigned 8-bit, signed 16/24/32-bit integer PCM (also
//!   with fewer valid bits in the container, which the format stores
//!   left-justified, so the container's scale is right), 32 and 64-bit IEEE
//!   float, G.711 A-law and µ-law (expanded to 16-bit linear as ITU-T G.711
//!   and ffmpeg do), as plain format tags or WAVE_FORMAT_EXTENSIBLE;
//! - data sizes: as declared (a file that ends before it is truncated, an
//!   error), or to the end of the file where the size is a placeholder a
//!   writer that could not seek back left: 0xFFFFFFFF (ffmpeg), 0x7FFFF000
//!   (sox) or 0; in RF64/BW64 the 64-bit size of the `ds64` chunk (0 or
//!   all ones there: to the end as well, what ffmpeg writes to a pipe);
//! - any other chunk (`LIST`, `fact`, `JUNK`, `bext`, …) before `data` is
//!   skipped, with its pad byte when its size is odd.
//!
//! What is refused, in one line naming the format and how to convert it:
//! compressed encodings (ADPCM, GSM, MP3 in WAV, …), big-endian RIFX, AIFF,
//! integer containers other than 8/16/24/32 bits, floats other than 32/64.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::AudioError;

/// How one sample is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Unsigned 8-bit, offset 128.
    U8,
    I16,
    I24,
    I32,
    F32,
    F64,
    ALaw,
    MuLaw,
}

impl Encoding {
    fn bytes(self) -> usize {
        match self {
            Encoding::U8 | Encoding::ALaw | Encoding::MuLaw => 1,
            Encoding::I16 => 2,
            Encoding::I24 => 3,
            Encoding::I32 | Encoding::F32 => 4,
            Encoding::F64 => 8,
        }
    }

    /// A name for messages and `features`' report ("16-bit integer PCM").
    pub fn describe(self) -> &'static str {
        match self {
            Encoding::U8 => "8-bit unsigned PCM",
            Encoding::I16 => "16-bit integer PCM",
            Encoding::I24 => "24-bit integer PCM",
            Encoding::I32 => "32-bit integer PCM",
            Encoding::F32 => "32-bit float",
            Encoding::F64 => "64-bit float",
            Encoding::ALaw => "A-law",
            Encoding::MuLaw => "µ-law",
        }
    }

    /// One sample from its little-endian bytes, in [-1, 1] for the integer
    /// and companded encodings (integer / 2^(bits-1)), as written for floats.
    fn decode(self, b: &[u8]) -> f32 {
        match self {
            Encoding::U8 => (b[0] as f32 - 128.0) / 128.0,
            Encoding::I16 => i16::from_le_bytes([b[0], b[1]]) as f32 / 32768.0,
            Encoding::I24 => (i32::from_le_bytes([0, b[0], b[1], b[2]]) >> 8) as f32 / 8_388_608.0,
            Encoding::I32 => (i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64 / 2_147_483_648.0) as f32,
            Encoding::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            Encoding::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32,
            Encoding::ALaw => alaw_to_linear(b[0]) as f32 / 32768.0,
            Encoding::MuLaw => mulaw_to_linear(b[0]) as f32 / 32768.0,
        }
    }
}

/// G.711 A-law to 16-bit linear (ITU-T G.711; the table of ffmpeg's
/// `pcm_alaw` decoder and sox's).
pub fn alaw_to_linear(code: u8) -> i16 {
    let a = code ^ 0x55;
    let exponent = (a >> 4) & 0x07;
    let mantissa = (a & 0x0f) as i32;
    let magnitude = if exponent == 0 { (mantissa << 4) + 8 } else { ((mantissa << 4) + 0x108) << (exponent - 1) };
    (if a & 0x80 != 0 { magnitude } else { -magnitude }) as i16
}

/// G.711 µ-law to 16-bit linear (ITU-T G.711, bias 0x84).
pub fn mulaw_to_linear(code: u8) -> i16 {
    let u = !code;
    let exponent = (u >> 4) & 0x07;
    let mantissa = (u & 0x0f) as i32;
    let magnitude = (((mantissa << 3) + 0x84) << exponent) - 0x84;
    (if u & 0x80 != 0 { -magnitude } else { magnitude }) as i16
}

/// What the header says.
#[derive(Debug, Clone, PartialEq)]
pub struct WavHeader {
    pub channels: u16,
    pub sample_rate_hz: u32,
    pub encoding: Encoding,
    /// Bytes of the data chunk; `None`: to the end of the file.
    pub data_bytes: Option<u64>,
    /// RF64 or BW64 rather than RIFF.
    pub rf64: bool,
}

impl WavHeader {
    pub fn frame_bytes(&self) -> usize {
        self.channels as usize * self.encoding.bytes()
    }
}

/// Placeholder data sizes of writers that could not seek back to fix them:
/// read to the end of the file instead.
const STREAMED_SIZES: [u32; 3] = [0xFFFF_FFFF, 0x7FFF_F000, 0];
/// The largest `fmt ` (and `ds64`) chunk read into memory; real ones are
/// 16 to 40 bytes (a few writers append some bytes of their own).
const MAX_HEADER_CHUNK: u32 = 1 << 16;
const SUBFORMAT_SUFFIX: [u8; 14] = [0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71];
const CONVERT: &str = "convert it to a PCM WAV, e.g. `ffmpeg -i IN -c:a pcm_s16le OUT.wav`";

struct Parser<'a, R: Read> {
    reader: &'a mut R,
    path: &'a Path,
    /// Bytes consumed so far (for messages).
    offset: u64,
}

impl<R: Read> Parser<'_, R> {
    fn format(&self, reason: String) -> AudioError {
        AudioError::Format { path: self.path.to_owned(), reason }
    }

    /// Exactly `buf.len()` bytes, or an error saying what was being read.
    fn fill(&mut self, buf: &mut [u8], what: &str) -> Result<(), AudioError> {
        match read_full(self.reader, buf) {
            Ok(n) if n == buf.len() => {
                self.offset += n as u64;
                Ok(())
            }
            Ok(n) => Err(self.format(format!("the file ends at byte {} inside {what}", self.offset + n as u64))),
            Err(e) => Err(AudioError::Open { path: self.path.to_owned(), error: e }),
        }
    }

    fn skip(&mut self, bytes: u64, what: &str) -> Result<(), AudioError> {
        let skipped = std::io::copy(&mut self.reader.take(bytes), &mut std::io::sink())
            .map_err(|error| AudioError::Open { path: self.path.to_owned(), error })?;
        self.offset += skipped;
        if skipped < bytes {
            return Err(self.format(format!("{what} declares {bytes} bytes, the file ends after {skipped}")));
        }
        Ok(())
    }

    fn chunk_header(&mut self) -> Result<Option<([u8; 4], u32)>, AudioError> {
        let mut h = [0u8; 8];
        match read_full(self.reader, &mut h) {
            Ok(0) => Ok(None),
            Ok(8) => {
                self.offset += 8;
                Ok(Some(([h[0], h[1], h[2], h[3]], u32::from_le_bytes([h[4], h[5], h[6], h[7]]))))
            }
            Ok(n) => Err(self.format(format!("the file ends at byte {} inside a chunk header", self.offset + n as u64))),
            Err(e) => Err(AudioError::Open { path: self.path.to_owned(), error: e }),
        }
    }

    fn small_chunk(&mut self, id: &[u8; 4], size: u32) -> Result<Vec<u8>, AudioError> {
        let name = String::from_utf8_lossy(id).into_owned();
        if size > MAX_HEADER_CHUNK {
            return Err(self.format(format!("the `{name}` chunk declares {size} bytes (at most {MAX_HEADER_CHUNK} expected)")));
        }
        let mut body = vec![0u8; size as usize];
        self.fill(&mut body, &format!("the `{name}` chunk"))?;
        if size % 2 == 1 {
            self.skip(1, &format!("the pad byte of the `{name}` chunk"))?;
        }
        Ok(body)
    }
}

/// Reads until `buf` is full or the reader ends; returns the bytes read.
fn read_full<R: Read>(r: &mut R, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

fn printable(id: &[u8]) -> String {
    id.iter().map(|&b| if b.is_ascii_graphic() || b == b' ' { b as char } else { '?' }).collect()
}

/// Reads the header up to the first byte of the samples.
pub fn read_header<R: Read>(reader: &mut R, path: &Path) -> Result<WavHeader, AudioError> {
    let mut p = Parser { reader, path, offset: 0 };
    let mut riff = [0u8; 12];
    let n = read_full(p.reader, &mut riff).map_err(|error| AudioError::Open { path: path.to_owned(), error })?;
    if n < 12 {
        return Err(p.format(format!("{n} bytes, too short for a WAV header (12)")));
    }
    p.offset = 12;
    let rf64 = match (&riff[0..4], &riff[8..12]) {
        (b"RIFF", b"WAVE") => false,
        (b"RF64" | b"BW64", b"WAVE") => true,
        (b"RIFX", _) => return Err(unsupported(path, "big-endian WAV (RIFX)")),
        (b"FORM", b"AIFF" | b"AIFC") => return Err(unsupported(path, "an AIFF file, not WAV")),
        _ => return Err(p.format(format!("starts with `{}`, not a RIFF/RF64 WAVE header", printable(&riff[..4])))),
    };
    let mut ds64_data: Option<u64> = None;
    let mut fmt: Option<(u16, Encoding)> = None;
    let mut sample_rate_hz = 0;
    let mut first = true;
    loop {
        let Some((id, size)) = p.chunk_header()? else {
            return Err(p.format("no `data` chunk".into()));
        };
        if rf64 && first && &id != b"ds64" {
            return Err(p.format(format!("an RF64 file whose first chunk is `{}`, not `ds64`", printable(&id))));
        }
        first = false;
        match &id {
            b"ds64" => {
                let body = p.small_chunk(&id, size)?;
                if body.len() < 16 {
                    return Err(p.format(format!("a `ds64` chunk of {} bytes (at least 16)", body.len())));
                }
                ds64_data = Some(u64::from_le_bytes(body[8..16].try_into().expect("8 bytes")));
            }
            b"fmt " => {
                let body = p.small_chunk(&id, size)?;
                let (channels, rate, enc) = parse_fmt(&body, path)?;
                sample_rate_hz = rate;
                fmt = Some((channels, enc));
            }
            b"data" => {
                let Some((channels, encoding)) = fmt else {
                    return Err(p.format("the `data` chunk comes before the `fmt ` chunk".into()));
                };
                let data_bytes = match (rf64, size) {
                    (true, 0xFFFF_FFFF) => match ds64_data {
                        Some(b) if b != u64::MAX && b != 0 => Some(b),
                        _ => None,
                    },
                    (_, s) if STREAMED_SIZES.contains(&s) => None,
                    (_, s) => Some(s as u64),
                };
                return Ok(WavHeader { channels, sample_rate_hz, encoding, data_bytes, rf64 });
            }
            _ => {
                let name = format!("the `{}` chunk", printable(&id));
                p.skip(size as u64 + (size % 2) as u64, &name)?;
            }
        }
    }
}

fn unsupported(path: &Path, what: &str) -> AudioError {
    AudioError::Codec { path: path.to_owned(), what: what.to_owned(), advice: CONVERT }
}

/// Channels, rate and encoding from a `fmt ` chunk.
fn parse_fmt(b: &[u8], path: &Path) -> Result<(u16, u32, Encoding), AudioError> {
    let bad = |reason: String| AudioError::Format { path: path.to_owned(), reason };
    if b.len() < 16 {
        return Err(bad(format!("a `fmt ` chunk of {} bytes (at least 16)", b.len())));
    }
    let u16_at = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
    let mut tag = u16_at(0);
    let channels = u16_at(2);
    let rate = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
    let block_align = u16_at(12);
    let bits = u16_at(14);
    if tag == 0xFFFE {
        if b.len() < 40 {
            return Err(bad(format!("a WAVE_FORMAT_EXTENSIBLE `fmt ` chunk of {} bytes (40 expected)", b.len())));
        }
        if b[26..40] != SUBFORMAT_SUFFIX {
            return Err(unsupported(path, "WAVE_FORMAT_EXTENSIBLE with a non-PCM subformat GUID"));
        }
        tag = u16_at(24);
    }
    if channels == 0 {
        return Err(bad("0 channels".into()));
    }
    if rate == 0 {
        return Err(AudioError::ZeroRate { path: path.to_owned() });
    }
    let container = bits.div_ceil(8);
    let encoding = match (tag, container) {
        (1, 1) => Encoding::U8,
        (1, 2) => Encoding::I16,
        (1, 3) => Encoding::I24,
        (1, 4) => Encoding::I32,
        (1, _) => return Err(AudioError::Unsupported { path: path.to_owned(), bits, kind: "integer" }),
        (3, 4) if bits == 32 => Encoding::F32,
        (3, 8) if bits == 64 => Encoding::F64,
        (3, _) => return Err(AudioError::Unsupported { path: path.to_owned(), bits, kind: "float" }),
        (6, 1) => Encoding::ALaw,
        (7, 1) => Encoding::MuLaw,
        (6 | 7, _) => return Err(bad(format!("{bits}-bit {} (G.711 is 8-bit)", if tag == 6 { "A-law" } else { "µ-law" }))),
        _ => return Err(unsupported(path, &codec_name(tag))),
    };
    let frame = channels as usize * encoding.bytes();
    if block_align as usize != frame {
        return Err(bad(format!(
            "block align {block_align} bytes, but {channels} channel(s) of {} take {frame}",
            encoding.describe()
        )));
    }
    Ok((channels, rate, encoding))
}

/// Names of the compressed encodings seen in WAV files.
fn codec_name(tag: u16) -> String {
    let name = match tag {
        0x0002 => "Microsoft ADPCM",
        0x0011 => "IMA ADPCM",
        0x0031 | 0x0032 => "GSM 6.10",
        0x0040 => "G.721 ADPCM",
        0x0050 => "MPEG audio",
        0x0055 => "MP3",
        0x0064 | 0x0065 => "G.726 ADPCM",
        0x0160..=0x0163 => "Windows Media Audio",
        0x2000 => "AC-3",
        0x00FF | 0x1610 => "AAC",
        _ => return format!("audio with format tag 0x{tag:04X}, a compressed or unknown encoding"),
    };
    format!("{name} (format tag 0x{tag:04X}), a compressed encoding")
}

/// One channel of a WAV file, read block by block (for inputs too long to
/// hold in memory), with [`super::read_wav`]'s checks.
pub struct WavBlocks<R: Read> {
    reader: R,
    path: PathBuf,
    header: WavHeader,
    channel: usize,
    /// Bytes of the data chunk not yet read (`None`: to the end of the file).
    remaining: Option<u64>,
    /// Whole sample frames the data holds (declared or, when streamed, what
    /// the file's length allows; `None` when neither is known).
    declared_frames: Option<u64>,
    /// Sample frames read so far.
    frames_read: u64,
    buf: Vec<u8>,
    finished: bool,
}

impl WavBlocks<std::io::BufReader<std::fs::File>> {
    pub fn open(path: &Path, channel: usize) -> Result<Self, AudioError> {
        let file = std::fs::File::open(path).map_err(|error| AudioError::Open { path: path.to_owned(), error })?;
        let file_len = file.metadata().ok().filter(|m| m.is_file()).map(|m| m.len());
        let mut reader = std::io::BufReader::with_capacity(1 << 16, file);
        let mut counting = Counting { inner: &mut reader, count: 0 };
        let header = read_header(&mut counting, path)?;
        let data_offset = counting.count;
        Self::with_header(reader, path, channel, header, file_len.map(|l| l.saturating_sub(data_offset)))
    }
}

/// A reader that counts the bytes it hands out.
struct Counting<'a, R: Read> {
    inner: &'a mut R,
    count: u64,
}

impl<R: Read> Read for Counting<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count += n as u64;
        Ok(n)
    }
}

impl<R: Read> WavBlocks<R> {
    pub fn new(mut reader: R, path: &Path, channel: usize) -> Result<Self, AudioError> {
        let header = read_header(&mut reader, path)?;
        Self::with_header(reader, path, channel, header, None)
    }

    fn with_header(reader: R, path: &Path, channel: usize, header: WavHeader, bytes_left: Option<u64>) -> Result<Self, AudioError> {
        if channel >= header.channels as usize {
            return Err(AudioError::Channel { path: path.to_owned(), channel, channels: header.channels });
        }
        let frame = header.frame_bytes() as u64;
        let declared_frames = header.data_bytes.or(bytes_left).map(|b| b / frame);
        Ok(Self {
            reader,
            path: path.to_owned(),
            remaining: header.data_bytes,
            header,
            channel,
            declared_frames,
            frames_read: 0,
            buf: Vec::new(),
            finished: false,
        })
    }

    pub fn header(&self) -> &WavHeader {
        &self.header
    }

    pub fn sample_rate_hz(&self) -> u32 {
        self.header.sample_rate_hz
    }

    /// Sample frames the header declares (for a streamed file, what the
    /// file's length holds; `None` for a stream of unknown length).
    pub fn declared_frames(&self) -> Option<u64> {
        self.declared_frames
    }

    /// Duration the header declares (s), when known.
    pub fn declared_secs(&self) -> Option<f64> {
        self.declared_frames.map(|f| f as f64 / self.sample_rate_hz() as f64)
    }

    /// Appends up to `frames` samples of the channel to `out`; returns how
    /// many (0 at the end). A data chunk shorter than declared is an error;
    /// a trailing partial sample frame is dropped.
    pub fn next_block(&mut self, out: &mut Vec<f32>, frames: usize) -> Result<usize, AudioError> {
        if self.finished {
            return Ok(0);
        }
        let frame = self.header.frame_bytes();
        // At most about 1 MiB a call, whatever the channel count (65,535
        // channels of f64 make 0.5 MB frames): callers read until 0.
        let frames = frames.clamp(1, ((1usize << 20) / frame).max(1));
        let mut want = frames as u64 * frame as u64;
        if let Some(r) = self.remaining {
            want = want.min(r - r % frame as u64);
        }
        self.buf.resize(want as usize, 0);
        let got = read_full(&mut self.reader, &mut self.buf).map_err(|error| AudioError::Open { path: self.path.clone(), error })?;
        let whole = got / frame;
        if let Some(r) = &mut self.remaining {
            *r -= got as u64;
        }
        if got < want as usize || whole == 0 {
            self.finished = true;
        }
        let enc = self.header.encoding;
        let offset = self.channel * enc.bytes();
        let start = out.len();
        for (k, f) in self.buf[..whole * frame].chunks_exact(frame).enumerate() {
            let v = enc.decode(&f[offset..offset + enc.bytes()]);
            if !v.is_finite() {
                return Err(AudioError::NonFinite {
                    path: self.path.clone(),
                    index: self.frames_read + k as u64,
                    channel: self.channel as u16,
                    value: v,
                });
            }
            out.push(v);
        }
        self.frames_read += whole as u64;
        if self.finished {
            if let (Some(_), Some(declared)) = (self.header.data_bytes, self.declared_frames) {
                if self.frames_read < declared {
                    return Err(AudioError::Truncated { path: self.path.clone(), declared, read: self.frames_read });
                }
            }
        }
        Ok(out.len() - start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// G.711's defining points: the codes of the largest and smallest
    /// magnitudes of each law, and the sign bit.
    #[test]
    fn g711_tables_match_the_standard() {
        // A-law: 0xD5 (0x80 ^ 0x55) is +8, 0x55 is -8; 0xAA is +32256.
        assert_eq!(alaw_to_linear(0xD5), 8);
        assert_eq!(alaw_to_linear(0x55), -8);
        assert_eq!(alaw_to_linear(0xAA), 32256);
        assert_eq!(alaw_to_linear(0x2A), -32256);
        // µ-law: 0xFF is 0, 0x7F is 0, 0x80 is +32124, 0x00 is -32124.
        assert_eq!(mulaw_to_linear(0xFF), 0);
        assert_eq!(mulaw_to_linear(0x7F), 0);
        assert_eq!(mulaw_to_linear(0x80), 32124);
        assert_eq!(mulaw_to_linear(0x00), -32124);
        // Both laws are odd and strictly monotone over their 128 magnitudes.
        let mut prev = -1;
        for m in 0..128u8 {
            let v = alaw_to_linear((m | 0x80) ^ 0x55) as i32;
            assert!(v > prev, "A-law not monotone at {m}");
            assert_eq!(alaw_to_linear(m ^ 0x55), -(v as i16));
            prev = v;
        }
        let mut prev = -1;
        for m in (0..128u8).rev() {
            let v = mulaw_to_linear(m | 0x80) as i32;
            assert!(v > prev, "µ-law not monotone at {m}");
            assert_eq!(mulaw_to_linear(m), -(v as i16));
            prev = v;
        }
    }
}
