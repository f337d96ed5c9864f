//! The synthetic talking-face corpus: a **synthetic stand-in for real
//! recordings** of speech with facial motion, generated deterministically from
//! a seed, so that the whole pipeline (features → estimators → scores →
//! viewer) runs on built-in data. Nobody was recorded: the audio is the
//! output of a formant synthesizer and the markers the output of a face
//! model, both driven by the same articulators. Numbers measured on it say
//! how the pipeline behaves on such data, not how it does on people.
//!
//! # Pipeline of one utterance
//!
//! sentence (phoneme string) → timed segments with articulatory and source
//! targets → articulator trajectories (1 kHz) → (a) audio by a source-filter
//! synthesizer, (b) 12 markers by a face model at 60 Hz; then
//! [`write_corpus`] writes FORMAT.md's layout.
//!
//! # Articulatory model
//!
//! Nine articulators, normalised (about 0 = rest, 1 = extreme; see
//! [`ARTICULATORS`]): jaw opening, lip rounding, lip protrusion, lip
//! spreading, lip closure, tongue front/back, tongue height, tongue tip and
//! velum. Each phoneme gives a target for some of them; an articulator it
//! leaves free moves in a straight line between the targets of the
//! neighbouring phonemes that do specify it (so /t/ between /u/ and /i/
//! unrounds during the /t/, and a schwa takes its neighbours' lip shape).
//! Every articulator is a critically damped second-order system
//! x'' = ω²(T − x) − 2ω x' tracking its target curve, integrated exactly per
//! 1 ms step, with its own time constant 1/ω (lip closure 10 ms, tongue tip
//! 9 ms, jaw 20 ms, rounding 24 ms, protrusion 26 ms...) scaled by the
//! speaker, and anticipating its targets by 1.68/ω (where its step response
//! is half way). Closures aim past contact (targets > 1) so they close
//! firmly; fast takes undershoot vowel targets, as people do.
//!
//! # Phoneme inventory
//!
//! ARPAbet-like: vowels `iy ih eh ae aa ah ao uh uw ax er`, diphthongs
//! `ay ey ow aw` (two targets each), stops `p b t d k g` (closure, then a
//! release that frees the closing articulator; voiceless ones aspirate),
//! affricates `ch jh`, fricatives `f v th dh s z sh zh`, `hh`, nasals
//! `m n ng` (oral closure with the velum open), approximants `l r w y`. Each
//! has articulatory targets and source targets (voicing, aspiration,
//! frication level and its centre frequency, laterality, rhotic F3
//! lowering); a sentence is a phoneme string such as
//! `"b aa1 b | b ao1 t | ax | b l uw1 | b ow1 t"` (`|` between words, `1` =
//! stressed vowel, a candidate for a pitch accent). [`SENTENCES`] holds 14.
//!
//! # Acoustics
//!
//! 16 kHz, 16-bit PCM. Formants follow the articulators: F1 rises with jaw
//! opening and tongue lowering and falls with rounding and with any
//! constriction (lips closing, tongue tip or dorsum contact); F2 follows
//! tongue front/back (more so for high vowels) and falls with rounding and a
//! small lip opening; F3 falls with rounding and for /r/ and /er/; the
//! tongue tip pulls F2 to the alveolar locus; all scale with the speaker's
//! vocal tract length plus lip protrusion. The source is a Rosenberg
//! glottal pulse (differentiated for lip radiation) with the speaker's open
//! quotient, jitter and shimmer, and an F0 contour of declination, pitch
//! accents on stressed vowels, final lowering and slow wander; aspiration
//! noise (breathiness, /h/, voiceless stop release) runs through the same
//! cascade of five formant resonators, whose coefficients are computed per
//! 1 ms and interpolated per sample. Frication is bandpass noise at a
//! phoneme-specific centre frequency (lowered by rounding); oral pressure
//! builds behind a closure and is released as a burst; nasals and
//! nasalised vowels add a nasal murmur branch; voiced closures a voice bar.
//! Each take is set to its loudness and background noise (half white, half
//! low-passed) is added at `snr_db` (35 dB) below the speech.
//!
//! # Marker model
//!
//! Twelve markers ([`MARKERS`], regions [`REGIONS`]) in mm, axes [`AXES`],
//! neutral positions those of a real scanned face ([`NEUTRAL_MM`]) scaled
//! by the speaker's face size. The jaw rotates about a hinge near the ear
//! (plus a forward condylar glide growing with the square of the opening),
//! so the chin and lower lip move down *and back* along an arc; each marker
//! follows a fraction of that rigid motion (chin 1, lower lip 0.85-0.9,
//! corners 0.45, cheeks 0.24). The inner lip aperture opens with the jaw and
//! closes with the closure gesture through a soft contact nonlinearity (lips
//! press when the target passes contact); the upper lip takes 30% of the
//! closing and the lower lip 70%. Spreading pulls the corners out and back
//! along the curved face surface, rounding pulls them in and forward (the two
//! saturate against each other), protrusion moves the lips forward and
//! everts them, cheeks follow jaw and lips with small amplitude. Measurement
//! noise (`marker_noise_mm`, 0.15 mm) and a slow residual head motion
//! (`head_motion_deg`, 0.2°) are added. The lip geometry (aperture, width,
//! protrusion) is shared with the acoustics.
//!
//! # Speakers and takes
//!
//! Speakers ([`Speaker`]) differ in F0, accent range, vocal tract length,
//! voice quality, face scale, jaw hinge, jaw rotation range, lip size,
//! jaw-versus-lip habits, rate and articulator speed; four are designed by
//! hand, more are drawn from the seed. Takes of a sentence differ in rate
//! (0.8-1.25x), loudness (±4 dB), F0 (with loudness), articulation amplitude
//! (with loudness, smaller when fast), declination, accent placement and
//! segment durations ([`TakeStyle`]). Every random draw comes from a stream
//! named by (seed, speaker, sentence, take, purpose), so an utterance does
//! not change when more speakers, sentences or takes are asked for.

mod acoustics;
pub mod default_face;
pub mod procedural;
mod articulation;
mod face;
mod generate;
mod phonemes;
mod labels;
mod plan;
mod speaker;
mod write;

use std::path::PathBuf;

use crate::audio::Signal;

pub use face::{MARKERS, N_MARKERS, NEUTRAL_MM, REGIONS};
pub use phonemes::{ARTICULATORS, NA as N_ARTICULATORS, SENTENCES, Sentence, inventory_symbols};
pub use plan::TakeStyle;
pub use speaker::Speaker;
pub use write::{WriteSummary, write_corpus};

/// The axes text of the manifest.
pub const AXES: &str = "x: towards the subject's left (the subject's right is -x), y: inferior->superior (up), \
z: posterior->anterior (forward); head-fixed frame, origin inside the head at about eye height; mm";

/// Most speakers, takes.
pub const MAX_SPEAKERS: usize = 16;
pub const MAX_TAKES: usize = 20;

/// Errors of the synth module.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("invalid synth setting: {0}")]
    Params(String),
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}: the folder is not empty; refusing to write the corpus into it (use --force to overwrite)")]
    NotEmpty { path: PathBuf },
    #[error("{path}: exists and is not a folder")]
    NotADir { path: PathBuf },
    #[error("{path}: cannot encode the WAV file: {msg}")]
    Wav { path: PathBuf, msg: String },
}

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthParams {
    /// Number of speakers (1..=16).
    pub speakers: usize,
    /// Number of sentences (1..=SENTENCES.len()), the first ones of [`SENTENCES`].
    pub sentences: usize,
    /// Takes per sentence and speaker (1..=20).
    pub takes: usize,
    pub seed: u64,
    /// Audio sample rate (16000..=48000 Hz; default 16000).
    pub sample_rate_hz: u32,
    /// Marker frame rate (10..=1000 Hz; default 60).
    pub frame_rate_hz: f64,
    /// Speech-to-background-noise ratio (dB, 10..=100; default 35).
    pub snr_db: f64,
    /// S.d. of the marker measurement noise (mm, 0..=5; default 0.15).
    pub marker_noise_mm: f64,
    /// Amplitude of the residual head rotation (degrees, 0..=10; default 0.2).
    pub head_motion_deg: f64,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            speakers: 3,
            sentences: 8,
            takes: 5,
            seed: 1,
            sample_rate_hz: 16_000,
            frame_rate_hz: 60.0,
            snr_db: 35.0,
            marker_noise_mm: 0.15,
            head_motion_deg: 0.2,
        }
    }
}

impl SynthParams {
    /// Checks every field; [`generate`] calls it first.
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |m: String| Err(SynthError::Params(m));
        if !(1..=MAX_SPEAKERS).contains(&self.speakers) {
            return bad(format!("speakers = {}: must be 1..={MAX_SPEAKERS}", self.speakers));
        }
        if !(1..=SENTENCES.len()).contains(&self.sentences) {
            return bad(format!("sentences = {}: must be 1..={} (the sentences written in the synthesizer)", self.sentences, SENTENCES.len()));
        }
        if !(1..=MAX_TAKES).contains(&self.takes) {
            return bad(format!("takes = {}: must be 1..={MAX_TAKES}", self.takes));
        }
        if !(16_000..=48_000).contains(&self.sample_rate_hz) {
            return bad(format!("sample rate {} Hz: must be 16000..=48000 Hz", self.sample_rate_hz));
        }
        let range = |name: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(SynthError::Params(format!("{name} = {v} {unit}: must be {lo}..={hi} {unit}")))
            }
        };
        range("frame rate", self.frame_rate_hz, 10.0, 1000.0, "Hz")?;
        range("SNR", self.snr_db, 10.0, 100.0, "dB")?;
        range("marker noise", self.marker_noise_mm, 0.0, 5.0, "mm")?;
        range("head motion", self.head_motion_deg, 0.0, 10.0, "degrees")?;
        Ok(())
    }

    /// Number of utterances.
    pub fn utterances(&self) -> usize {
        self.speakers * self.sentences * self.takes
    }
}

/// Per-frame values of the model behind one utterance (at the track's
/// frame times), for diagnostics and tests: what the markers and the audio
/// were made from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameControls {
    /// Articulators, order of [`ARTICULATORS`].
    pub articulators: Vec<[f64; phonemes::NA]>,
    /// Intended F0 (Hz), also in unvoiced frames.
    pub f0_hz: Vec<f64>,
    /// Voicing amplitude (0..1).
    pub voicing: Vec<f64>,
    /// Frication (and burst) amplitude.
    pub frication: Vec<f64>,
    /// Aspiration amplitude.
    pub aspiration: Vec<f64>,
    /// Gain of the mouth path (0 = closed).
    pub oral_gain: Vec<f64>,
    /// Nasal coupling (0..1).
    pub nasal: Vec<f64>,
    /// F1..F5 (Hz).
    pub formants_hz: Vec<[f64; 5]>,
    /// The phoneme (symbol) being produced (`sil` in the pauses).
    pub phoneme: Vec<&'static str>,
}

/// One generated utterance, in memory.
#[derive(Debug, Clone)]
pub struct SynthUtterance {
    /// `spk1_s03_t2`: the file stem of audio/ and tracks/.
    pub id: String,
    pub speaker: String,
    /// `s01`, ...
    pub sentence: String,
    /// From 1.
    pub take: u32,
    pub text: String,
    pub phonemes: String,
    pub style: TakeStyle,
    /// The take's F0 level (Hz) before declination and accents.
    pub f0_base_hz: f64,
    /// Mono 16-bit samples (exactly as the WAV file holds them, as f32 / 32768).
    pub audio: Signal,
    /// Frame times k / frame_rate_hz, covering the audio.
    pub times_s: Vec<f64>,
    /// frames × (3 · [`N_MARKERS`]), row-major: x, y, z of each marker in [`MARKERS`] order (mm).
    pub markers_mm: Vec<f64>,
    pub controls: FrameControls,
    /// The plan's `words` and `phones` tiers (ARPAbet), on the audio's clock.
    pub labels: crate::corpus::textgrid::TextGrid,
}

impl SynthUtterance {
    pub fn frames(&self) -> usize {
        self.times_s.len()
    }

    /// Coordinate `axis` (0 = x, 1 = y, 2 = z) of marker `name` over the frames.
    pub fn marker_coordinate(&self, name: &str, axis: usize) -> Option<Vec<f64>> {
        let m = MARKERS.iter().position(|n| *n == name)?;
        if axis > 2 {
            return None;
        }
        let w = 3 * N_MARKERS;
        Some((0..self.frames()).map(|f| self.markers_mm[f * w + 3 * m + axis]).collect())
    }
}

/// A generated corpus, in memory.
#[derive(Debug, Clone)]
pub struct SynthCorpus {
    pub params: SynthParams,
    pub name: String,
    pub description: String,
    pub speakers: Vec<Speaker>,
    /// Speaker by speaker, sentence by sentence, take by take.
    pub utterances: Vec<SynthUtterance>,
}

impl SynthCorpus {
    /// Total audio duration (s).
    pub fn duration_secs(&self) -> f64 {
        self.utterances.iter().map(|u| u.audio.duration_secs()).sum()
    }
}

/// Generates the corpus in memory (single-threaded, deterministic in the params).
pub fn generate(params: &SynthParams) -> Result<SynthCorpus, SynthError> {
    params.validate()?;
    let speakers: Vec<Speaker> = (0..params.speakers).map(|i| Speaker::new(i, params.seed)).collect();
    let mut utterances = Vec::with_capacity(params.utterances());
    for (si, spk) in speakers.iter().enumerate() {
        for sentence in 0..params.sentences {
            for take in 1..=params.takes as u32 {
                utterances.push(generate::utterance(params, si, spk, sentence, take)?);
            }
        }
    }
    Ok(SynthCorpus {
        params: params.clone(),
        name: "talkface-synth".into(),
        description: format!(
            "SYNTHETIC stand-in for real recordings, not recorded speech: {} speakers x {} sentences x {} takes \
             generated by `talkface synth` (seed {}). A formant synthesizer and a 12-marker face model driven by \
             the same articulators (jaw, lips, tongue, velum); audio {} Hz 16-bit, markers in mm at {} Hz. \
             For testing the pipeline; scores on it say nothing about real faces. See SOURCE.md.",
            params.speakers, params.sentences, params.takes, params.seed, params.sample_rate_hz, params.frame_rate_hz
        ),
        speakers,
        utterances,
    })
}
