//! WAV files as other tools write them (issue 14): ffmpeg and sox write the
//! variants (A-law, µ-law, 64-bit float, 8 to 32-bit PCM, RF64, streamed to
//! a pipe), ffmpeg decodes each one as the reference, and talkface must read
//! the same samples; the compressed encodings must be refused in one line
//! that names them. Hand-made files cover what the tools do not write on
//! demand (an odd-sized chunk before `data`, the placeholder sizes with a
//! partial last frame, fewer valid bits than the container).

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use talkface::audio::{read_wav, AudioError};

/// Two channels at 16 kHz, 0.5 s: a chirp and a tone, with full-scale peaks
/// so that the companded and 8-bit encodings use their whole range.
fn source_pcm16() -> Vec<u8> {
    (0..8000)
        .flat_map(|i| {
            let t = i as f64 / 16000.0;
            let a = (2.0 * std::f64::consts::PI * (200.0 + 3000.0 * t) * t).sin() * 32000.0;
            let b = (2.0 * std::f64::consts::PI * 440.0 * t).cos() * 0.3 * 32767.0;
            [(a as i16).to_le_bytes(), (b as i16).to_le_bytes()].concat()
        })
        .collect()
}

fn write(path: &Path, bytes: &[u8]) -> PathBuf {
    std::fs::write(path, bytes).unwrap();
    path.to_owned()
}

fn run(cmd: &mut Command) -> Vec<u8> {
    let out = cmd.stdin(Stdio::null()).output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(out.status.success(), "{cmd:?}: {}", String::from_utf8_lossy(&out.stderr));
    out.stdout
}

/// ffmpeg's decoding of every channel of `path` to f32, interleaved.
fn ffmpeg_f32(path: &Path) -> Vec<f32> {
    let raw = run(Command::new("ffmpeg").args(["-v", "error", "-i"]).arg(path).args(["-f", "f32le", "-c:a", "pcm_f32le", "-"]));
    raw.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
}

/// ffmpeg writing `args` from `src` into a file, or into a pipe (stdout,
/// not seekable: the header keeps its placeholder sizes).
fn ffmpeg_to(src: &Path, args: &[&str], out: &Path, pipe: bool) -> PathBuf {
    let mut cmd = Command::new("ffmpeg");
    cmd.args(["-v", "error", "-y", "-i"]).arg(src).args(args);
    if pipe {
        let bytes = run(cmd.args(["-f", "wav", "-"]));
        write(out, &bytes)
    } else {
        run(cmd.arg(out));
        out.to_owned()
    }
}

/// talkface reads both channels of `path` as ffmpeg decodes them.
/// Tolerance 1e-7: the decodings are the same arithmetic (integer / 2^(bits-1),
/// G.711 expansion to 16 bits / 2^15, f64 rounded to f32), except that
/// ffmpeg scales 32-bit integers in single precision, which may differ by
/// one f32 rounding step (6e-8 near full scale).
fn assert_reads_like_ffmpeg(path: &Path, what: &str) {
    assert_reads_as(path, &ffmpeg_f32(path), what);
}

fn assert_reads_as(path: &Path, reference: &[f32], what: &str) {
    assert!(reference.len() >= 2 * 7000, "{what}: ffmpeg decoded only {} samples", reference.len());
    for ch in 0..2 {
        let s = read_wav(path, ch).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(s.sample_rate_hz, 16000, "{what}");
        assert_eq!(s.samples.len() * 2, reference.len(), "{what}: channel {ch}: sample count");
        for (i, (got, want)) in s.samples.iter().zip(reference.iter().skip(ch).step_by(2)).enumerate() {
            assert!((got - want).abs() <= 1e-7, "{what}: channel {ch} sample {i}: {got} vs ffmpeg {want}");
        }
    }
}

fn header_word(path: &Path, at: usize) -> u32 {
    let b = std::fs::read(path).unwrap();
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// Offset of the size word of chunk `id` (its first occurrence).
fn chunk_size_at(path: &Path, id: &[u8; 4]) -> usize {
    let b = std::fs::read(path).unwrap();
    b.windows(4).position(|w| w == id).unwrap_or_else(|| panic!("{}: no {id:?}", path.display())) + 4
}

#[test]
fn what_ffmpeg_and_sox_write_reads_as_ffmpeg_decodes_it() {
    if !common::reference_tools("wav_variants", &["ffmpeg", "sox"]) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = write(&d.join("src.wav"), &common::wav_bytes(1, 2, 16000, 16, &source_pcm16(), None));
    assert_reads_like_ffmpeg(&src, "16-bit PCM");
    for (codec, tag) in [
        ("pcm_alaw", 6u16),
        ("pcm_mulaw", 7),
        ("pcm_f64le", 3),
        ("pcm_f32le", 3),
        ("pcm_u8", 1),
        ("pcm_s24le", 1),
        ("pcm_s32le", 1),
    ] {
        let p = ffmpeg_to(&src, &["-c:a", codec], &d.join(format!("{codec}.wav")), false);
        // ffmpeg writes the multichannel and >16-bit ones as
        // WAVE_FORMAT_EXTENSIBLE, the others with a plain tag.
        let b = std::fs::read(&p).unwrap();
        let fmt = chunk_size_at(&p, b"fmt ") + 4;
        let written_tag = u16::from_le_bytes([b[fmt], b[fmt + 1]]);
        let sub = if written_tag == 0xFFFE { u16::from_le_bytes([b[fmt + 24], b[fmt + 25]]) } else { written_tag };
        assert_eq!(sub, tag, "{codec}: format tag");
        assert_reads_like_ffmpeg(&p, codec);
    }
    // Streamed: ffmpeg to a pipe leaves RIFF and data sizes at 0xFFFFFFFF.
    let p = ffmpeg_to(&src, &["-c:a", "pcm_s16le"], &d.join("pipe.wav"), true);
    assert_eq!(header_word(&p, chunk_size_at(&p, b"data")), 0xFFFF_FFFF);
    assert_reads_like_ffmpeg(&p, "streamed WAV (ffmpeg pipe)");
    // RF64, to a file (ds64 sizes) and to a pipe (ds64 sizes left at 0).
    let p = ffmpeg_to(&src, &["-c:a", "pcm_s16le", "-rf64", "always"], &d.join("rf64.wav"), false);
    assert_eq!(&std::fs::read(&p).unwrap()[..4], b"RF64");
    assert_reads_like_ffmpeg(&p, "RF64");
    // ffmpeg itself reads no samples back from this one (it takes the 0 in
    // ds64 at its word): the reference is the source it was written from.
    let p = ffmpeg_to(&src, &["-c:a", "pcm_s16le", "-rf64", "always"], &d.join("rf64_pipe.wav"), true);
    assert_reads_as(&p, &ffmpeg_f32(&src), "RF64 to a pipe");
    // sox: A-law, µ-law, 64-bit float, and a pipe from raw input, whose
    // length sox cannot know (sizes left at 0x7FFFF000).
    for (args, name) in [(&["-e", "a-law"][..], "sox_alaw"), (&["-e", "u-law"], "sox_ulaw"), (&["-e", "floating-point", "-b", "64"], "sox_f64")] {
        let p = d.join(format!("{name}.wav"));
        run(Command::new("sox").arg(&src).args(args).arg(&p));
        assert_reads_like_ffmpeg(&p, name);
    }
    let mut child = Command::new("sox")
        .args(["-t", "raw", "-r", "16000", "-e", "signed", "-b", "16", "-c", "2", "-", "-t", "wav", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || std::io::Write::write_all(&mut stdin, &source_pcm16()));
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap().unwrap();
    assert!(out.status.success(), "sox: {}", String::from_utf8_lossy(&out.stderr));
    let bytes = out.stdout;
    let p = write(&d.join("sox_pipe.wav"), &bytes);
    assert_eq!(header_word(&p, chunk_size_at(&p, b"data")), 0x7FFF_F000);
    assert_reads_like_ffmpeg(&p, "streamed WAV (sox pipe)");
    // The streamed file through `features` (the streaming front end, whose
    // frame times come from the duration) gives what the plain file gives.
    let plain = d.join("plain.csv");
    let streamed = d.join("streamed.csv");
    for (wav, out) in [(&src, &plain), (&d.join("pipe.wav"), &streamed)] {
        let (code, _, err) = common::run_talkface(&["features".as_ref(), wav.as_os_str(), "--out".as_ref(), out.as_os_str()]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(std::fs::read_to_string(&plain).unwrap(), std::fs::read_to_string(&streamed).unwrap());
}

#[test]
fn compressed_and_foreign_formats_are_refused_in_one_line() {
    if !common::reference_tools("wav_variants", &["ffmpeg", "sox"]) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = write(&d.join("src.wav"), &common::wav_bytes(1, 2, 16000, 16, &source_pcm16(), None));
    let mut cases: Vec<(PathBuf, &str)> = Vec::new();
    for (codec, name) in [("adpcm_ms", "Microsoft ADPCM"), ("adpcm_ima_wav", "IMA ADPCM")] {
        cases.push((ffmpeg_to(&src, &["-c:a", codec], &d.join(format!("{codec}.wav")), false), name));
    }
    let gsm = d.join("gsm.wav");
    run(Command::new("sox").arg(&src).args(["-c", "1", "-r", "8000", "-e", "gsm-full-rate"]).arg(&gsm));
    cases.push((gsm, "GSM 6.10"));
    let rifx = d.join("rifx.wav");
    run(Command::new("sox").arg(&src).arg("-B").arg(&rifx));
    cases.push((rifx, "big-endian WAV (RIFX)"));
    let aiff = d.join("aiff.aiff");
    run(Command::new("sox").arg(&src).arg(&aiff));
    let aiff_wav = write(&d.join("aiff.wav"), &std::fs::read(&aiff).unwrap());
    cases.push((aiff_wav, "AIFF"));
    for (path, name) in cases {
        let e = read_wav(&path, 0).unwrap_err();
        assert!(matches!(e, AudioError::Codec { .. }), "{}: {e:?}", path.display());
        let out = d.join("out.csv");
        let (code, _, err) = common::run_talkface(&["features".as_ref(), path.as_os_str(), "--out".as_ref(), out.as_os_str()]);
        assert_eq!(code, 2, "{err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{err}");
        assert!(lines[0].contains(path.file_name().unwrap().to_str().unwrap()) && lines[0].contains(name), "{err}");
        assert!(lines[0].contains("ffmpeg -i"), "{err}");
        assert!(!out.exists());
    }
}

// ------------------------------------------------------------ hand-made

fn chunk(id: &[u8; 4], body: &[u8]) -> Vec<u8> {
    let mut v = id.to_vec();
    v.extend_from_slice(&(body.len() as u32).to_le_bytes());
    v.extend_from_slice(body);
    if body.len() % 2 == 1 {
        v.push(0);
    }
    v
}

fn fmt_pcm(channels: u16, rate: u32, bits: u16) -> Vec<u8> {
    let block = channels * bits.div_ceil(8);
    [1u16.to_le_bytes(), channels.to_le_bytes()].concat().into_iter()
        .chain(rate.to_le_bytes())
        .chain((rate * block as u32).to_le_bytes())
        .chain(block.to_le_bytes())
        .chain(bits.to_le_bytes())
        .collect()
}

fn riff(form: &[u8; 4], size: u32, chunks: &[Vec<u8>]) -> Vec<u8> {
    let mut v = form.to_vec();
    v.extend_from_slice(&size.to_le_bytes());
    v.extend_from_slice(b"WAVE");
    for c in chunks {
        v.extend_from_slice(c);
    }
    v
}

fn data_with_size(size: u32, body: &[u8]) -> Vec<u8> {
    let mut v = b"data".to_vec();
    v.extend_from_slice(&size.to_le_bytes());
    v.extend_from_slice(body);
    v
}

/// The source's left channel, as read from the plain file.
fn plain_samples(d: &Path) -> Vec<f32> {
    let p = write(&d.join("plain.wav"), &common::wav_bytes(1, 2, 16000, 16, &source_pcm16(), None));
    read_wav(&p, 0).unwrap().samples
}

#[test]
fn odd_chunks_and_placeholder_sizes_read_to_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let want = plain_samples(d);
    let pcm = source_pcm16();
    let fmt = chunk(b"fmt ", &fmt_pcm(2, 16000, 16));
    // An odd-sized chunk (5 bytes + pad) and an odd-sized LIST before data.
    let odd = riff(b"RIFF", 0, &[fmt.clone(), chunk(b"odd ", b"abcde"), chunk(b"LIST", b"INFOx"), data_with_size(pcm.len() as u32, &pcm)]);
    let p = write(&d.join("odd.wav"), &odd);
    assert_eq!(read_wav(&p, 0).unwrap().samples, want);
    // Placeholder data sizes, with half a sample frame left at the end (a
    // writer stopped mid-frame): whole frames are read, the rest dropped.
    for size in [0xFFFF_FFFFu32, 0x7FFF_F000, 0] {
        let mut body = pcm.clone();
        body.extend_from_slice(&[1, 2]);
        let p = write(&d.join(format!("streamed_{size:x}.wav")), &riff(b"RIFF", 0xFFFF_FFFF, &[fmt.clone(), data_with_size(size, &body)]));
        assert_eq!(read_wav(&p, 0).unwrap().samples, want, "data size 0x{size:x}");
        assert_eq!(read_wav(&p, 1).unwrap().samples.len(), want.len());
    }
    // RF64 with the sizes in ds64 (data size word 0xFFFFFFFF).
    let mut ds64 = Vec::new();
    for v in [36 + pcm.len() as u64, pcm.len() as u64, 8000u64] {
        ds64.extend_from_slice(&v.to_le_bytes());
    }
    ds64.extend_from_slice(&0u32.to_le_bytes());
    let mut trailing = data_with_size(0xFFFF_FFFF, &pcm);
    trailing.extend_from_slice(&chunk(b"LIST", b"INFO")); // after the data: not audio
    let p = write(&d.join("rf64.wav"), &riff(b"RF64", 0xFFFF_FFFF, &[chunk(b"ds64", &ds64), fmt.clone(), trailing]));
    assert_eq!(read_wav(&p, 0).unwrap().samples, want);
    // An RF64 whose first chunk is not ds64 names what it found.
    let p = write(&d.join("rf64_no_ds64.wav"), &riff(b"RF64", 0xFFFF_FFFF, &[fmt.clone(), data_with_size(0xFFFF_FFFF, &pcm)]));
    let e = read_wav(&p, 0).unwrap_err().to_string();
    assert!(e.contains("rf64_no_ds64.wav") && e.contains("ds64"), "{e}");
    // A declared size the data does not reach is still a truncation.
    let p = write(&d.join("short.wav"), &riff(b"RIFF", 0, &[fmt, data_with_size(pcm.len() as u32 + 400, &pcm)]));
    assert!(matches!(read_wav(&p, 0), Err(AudioError::Truncated { declared: 8100, read: 8000, .. })));
}

#[test]
fn chunks_that_lie_about_their_size_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pcm = source_pcm16();
    let fmt = chunk(b"fmt ", &fmt_pcm(2, 16000, 16));
    let mut huge = b"LIST".to_vec();
    huge.extend_from_slice(&0xFFFF_FF00u32.to_le_bytes());
    huge.extend_from_slice(b"INFO");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("skip_past_end.wav", riff(b"RIFF", 0, &[fmt.clone(), huge]), "`LIST` chunk declares"),
        ("no_fmt.wav", riff(b"RIFF", 0, &[data_with_size(pcm.len() as u32, &pcm)]), "before the `fmt ` chunk"),
        ("no_data.wav", riff(b"RIFF", 0, std::slice::from_ref(&fmt)), "no `data` chunk"),
        ("bad_align.wav", riff(b"RIFF", 0, &[chunk(b"fmt ", &{
            let mut f = fmt_pcm(2, 16000, 16);
            f[12] = 3;
            f
        }), data_with_size(4, &[0; 4])]), "block align 3"),
        ("huge_fmt.wav", {
            let mut v = riff(b"RIFF", 0, &[]);
            v.extend_from_slice(b"fmt ");
            v.extend_from_slice(&0x7FFF_FFFFu32.to_le_bytes());
            v
        }, "`fmt ` chunk declares"),
        ("alaw16.wav", common::wav_bytes(6, 1, 8000, 16, &[0; 8], None), "G.711 is 8-bit"),
        ("f16.wav", common::wav_bytes(3, 1, 8000, 16, &[0; 8], None), "16-bit float"),
    ];
    for (name, bytes, expect) in cases {
        let p = write(&d.join(name), &bytes);
        let e = read_wav(&p, 0).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(expect), "{name}: {e}");
    }
}

/// WAVE_FORMAT_EXTENSIBLE with 12 or 20 valid bits in 16 or 24-bit
/// containers: the samples are stored left-justified, so the container's
/// scale reads them right (what ffmpeg and sox do).
#[test]
fn fewer_valid_bits_read_at_the_containers_scale() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let samples: Vec<i16> = (0..400).map(|i| (((i as f64 * 0.07).sin() * 2000.0) as i16) << 4).collect();
    let data: Vec<u8> = samples.iter().flat_map(|s| s.to_le_bytes()).collect();
    let mut fmt = Vec::new();
    for w in [0xFFFEu16, 1] {
        fmt.extend_from_slice(&w.to_le_bytes());
    }
    fmt.extend_from_slice(&16000u32.to_le_bytes());
    fmt.extend_from_slice(&32000u32.to_le_bytes());
    for w in [2u16, 16, 22, 12] {
        fmt.extend_from_slice(&w.to_le_bytes());
    }
    fmt.extend_from_slice(&4u32.to_le_bytes());
    fmt.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0x10, 0, 0x80, 0, 0, 0xaa, 0, 0x38, 0x9b, 0x71]);
    let p = write(&d.join("pcm12_in_16.wav"), &riff(b"RIFF", 0, &[chunk(b"fmt ", &fmt), data_with_size(data.len() as u32, &data)]));
    let got = read_wav(&p, 0).unwrap().samples;
    let want: Vec<f32> = samples.iter().map(|&s| s as f32 / 32768.0).collect();
    assert_eq!(got, want);
}

/// Seeded mutations of valid files of every layout the reader takes (byte
/// flips, truncations, size words set to extremes): never a panic, and
/// every error names the file. (The cargo-fuzz target `wav` does the same
/// at length; this runs in every test pass.)
#[test]
fn mutated_files_never_panic_and_errors_name_the_file() {
    let pcm = source_pcm16();
    let fmt = chunk(b"fmt ", &fmt_pcm(2, 16000, 16));
    let mut ds64 = Vec::new();
    for v in [36 + pcm.len() as u64, pcm.len() as u64, 8000u64] {
        ds64.extend_from_slice(&v.to_le_bytes());
    }
    ds64.extend_from_slice(&0u32.to_le_bytes());
    let seeds = [
        common::wav_bytes(1, 2, 16000, 16, &pcm[..4000], None),
        common::wav_bytes(6, 1, 8000, 8, &pcm[..2000], None),
        common::wav_bytes(3, 1, 8000, 64, &pcm[..4000], None),
        riff(b"RIFF", 0, &[fmt.clone(), chunk(b"odd ", b"abc"), data_with_size(0xFFFF_FFFF, &pcm[..3000])]),
        riff(b"RF64", 0xFFFF_FFFF, &[chunk(b"ds64", &ds64), fmt, data_with_size(0xFFFF_FFFF, &pcm[..3000])]),
    ];
    // 8,191 channels of 64-bit float (64 KB frames, the widest a u16
    // block alignment allows), 3 frames: read in bounded blocks.
    let wide = common::wav_bytes(3, 8191, 8000, 64, &vec![0; 3 * 8191 * 8], None);
    let path = Path::new("mutant.wav");
    assert_eq!(talkface::audio::read_wav_from(std::io::Cursor::new(&wide), path, 8190).unwrap().samples, vec![0.0; 3]);
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let (mut ok, mut refused) = (0, 0);
    for round in 0..4000 {
        let mut b = seeds[round % seeds.len()].clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() as usize) % b.len();
            match next() % 4 {
                0 => b[i] ^= 1 << (next() % 8),
                1 => b.truncate(i.max(1)),
                2 => {
                    let at = i - i % 4;
                    if at + 4 <= b.len() {
                        let v = [0u32, 1, 0xFFFF_FFFF, 0x7FFF_FFFF][(next() % 4) as usize];
                        b[at..at + 4].copy_from_slice(&v.to_le_bytes());
                    }
                }
                _ => b[i] = next() as u8,
            }
        }
        match talkface::audio::read_wav_from(std::io::Cursor::new(&b), path, (next() % 3) as usize) {
            Ok(s) => {
                assert!(s.sample_rate_hz > 0 && !s.samples.is_empty() && s.samples.iter().all(|v| v.is_finite()));
                ok += 1;
            }
            Err(e) => {
                assert!(e.to_string().starts_with("mutant.wav: "), "{e}");
                refused += 1;
            }
        }
    }
    eprintln!("mutants: {ok} read, {refused} refused");
    assert!(ok > 100 && refused > 100, "{ok} read, {refused} refused: the mutations do not exercise both paths");
}
