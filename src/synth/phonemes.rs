//! The phoneme inventory (articulatory and source targets) and the sentences,
//! written out as phoneme strings.

/// Number of articulators.
pub const NA: usize = 9;

/// The articulators, in the order of every `[f64; NA]` in this module.
///
/// Units are normalised (about 0 = rest .. 1 = extreme); values above 1 on
/// `lip_closure`, `tongue_height` and `tongue_tip` are "virtual targets"
/// beyond contact, so that a closure is reached firmly.
pub const ARTICULATORS: [&str; NA] = [
    "jaw_opening",
    "lip_rounding",
    "lip_protrusion",
    "lip_spreading",
    "lip_closure",
    "tongue_front",
    "tongue_height",
    "tongue_tip",
    "velum",
];

pub(crate) const JAW: usize = 0;
pub(crate) const ROUND: usize = 1;
pub(crate) const PROTRUDE: usize = 2;
pub(crate) const SPREAD: usize = 3;
pub(crate) const CLOSE: usize = 4;
pub(crate) const FRONT: usize = 5;
pub(crate) const HEIGHT: usize = 6;
pub(crate) const TIP: usize = 7;
pub(crate) const VELUM: usize = 8;

/// "Free": the phoneme does not specify this articulator, which then moves
/// between the targets of its neighbours (coarticulation).
pub(crate) const F: f64 = f64::NAN;

/// Articulation time constants (s) of the critically damped tracking
/// dynamics, per articulator (before the speaker's speed factor).
pub(crate) const TAU_S: [f64; NA] = [0.020, 0.024, 0.026, 0.020, 0.010, 0.018, 0.018, 0.009, 0.016];

/// Rest posture (silence): jaw nearly closed, lips lightly together, tongue
/// central, velum lowered (breathing through the nose).
pub(crate) const REST: [f64; NA] = [0.05, 0.10, 0.10, 0.10, 0.45, 0.50, 0.50, 0.20, 0.60];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Class {
    Silence,
    Vowel,
    /// Two targets, 45% / 55% of the duration.
    Diphthong,
    /// Closure then release (burst, aspiration when voiceless).
    Stop,
    /// Closure then fricative release.
    Affricate,
    Fricative,
    Nasal,
    Approximant,
    Aspirate,
}

/// The constriction a consonant makes (the articulator a stop releases).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Place {
    None,
    Labial,
    Coronal,
    Dorsal,
}

impl Place {
    /// The articulator that makes the closure.
    pub(crate) fn articulator(self) -> Option<usize> {
        match self {
            Place::None => None,
            Place::Labial => Some(CLOSE),
            Place::Coronal => Some(TIP),
            Place::Dorsal => Some(HEIGHT),
        }
    }
}

/// Source (excitation) targets of a phoneme (or of one part of it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Source {
    /// Voicing amplitude (0..1).
    pub av: f64,
    /// Aspiration (glottal noise) amplitude.
    pub ah: f64,
    /// Frication (supraglottal noise) amplitude.
    pub af: f64,
    /// Centre frequency of the frication noise (Hz, before speaker scaling);
    /// also shapes the release burst of stops.
    pub ff_hz: f64,
    /// Its bandwidth (Hz).
    pub bf_hz: f64,
    /// Lateral airflow (/l/): keeps the oral path open around the tongue tip.
    pub lateral: f64,
    /// Rhotic F3 lowering (Hz).
    pub rhotic_hz: f64,
}

const fn src(av: f64, ah: f64, af: f64, ff_hz: f64, bf_hz: f64) -> Source {
    Source { av, ah, af, ff_hz, bf_hz, lateral: 0.0, rhotic_hz: 0.0 }
}

const VOWEL: Source = src(1.0, 0.0, 0.0, 2500.0, 1500.0);
const SILENT: Source = src(0.0, 0.0, 0.0, 2500.0, 1500.0);

/// One phoneme of the inventory.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Phoneme {
    pub symbol: &'static str,
    pub class: Class,
    pub place: Place,
    pub voiced: bool,
    /// Duration at speaking rate 1 (s), unstressed.
    pub dur_s: f64,
    /// Articulatory targets (order of [`ARTICULATORS`]; [`F`] = free).
    pub targets: [f64; NA],
    /// Second target of a diphthong; release-part targets of an affricate.
    pub targets2: Option<[f64; NA]>,
    pub source: Source,
}

const fn ph(symbol: &'static str, class: Class, place: Place, voiced: bool, dur_s: f64, targets: [f64; NA], source: Source) -> Phoneme {
    Phoneme { symbol, class, place, voiced, dur_s, targets, targets2: None, source }
}

const fn diph(symbol: &'static str, dur_s: f64, a: [f64; NA], b: [f64; NA]) -> Phoneme {
    Phoneme { symbol, class: Class::Diphthong, place: Place::None, voiced: true, dur_s, targets: a, targets2: Some(b), source: VOWEL }
}

use Class::*;
use Place as P;

/// The inventory (ARPAbet-like symbols). Columns of the targets:
/// jaw, round, protrude, spread, close, tongue front, tongue height, tip, velum.
pub(crate) const INVENTORY: &[Phoneme] = &[
    //                                        jaw   rnd   pro   spr   clo   tfr   tht   tip   vel
    ph("sil", Silence, P::None, false, 0.0, REST, SILENT),
    // Vowels: lips and tongue specified, velum free (nasal coarticulation).
    ph("iy", Vowel, P::None, true, 0.115, [0.12, 0.00, 0.00, 0.75, 0.00, 0.95, 0.95, 0.00, F], VOWEL),
    ph("ih", Vowel, P::None, true, 0.080, [0.25, 0.00, 0.00, 0.45, 0.00, 0.85, 0.75, 0.00, F], VOWEL),
    ph("eh", Vowel, P::None, true, 0.090, [0.45, 0.00, 0.00, 0.35, 0.00, 0.80, 0.55, 0.00, F], VOWEL),
    ph("ae", Vowel, P::None, true, 0.120, [0.72, 0.00, 0.00, 0.40, 0.00, 0.75, 0.25, 0.00, F], VOWEL),
    ph("aa", Vowel, P::None, true, 0.120, [0.85, 0.05, 0.00, 0.10, 0.00, 0.20, 0.10, 0.00, F], VOWEL),
    ph("ah", Vowel, P::None, true, 0.085, [0.55, 0.00, 0.00, 0.15, 0.00, 0.45, 0.35, 0.00, F], VOWEL),
    ph("ao", Vowel, P::None, true, 0.120, [0.62, 0.55, 0.40, 0.00, 0.00, 0.10, 0.30, 0.00, F], VOWEL),
    ph("uh", Vowel, P::None, true, 0.080, [0.25, 0.55, 0.40, 0.00, 0.00, 0.30, 0.75, 0.00, F], VOWEL),
    ph("uw", Vowel, P::None, true, 0.115, [0.12, 0.95, 0.85, 0.00, 0.00, 0.15, 0.95, 0.00, F], VOWEL),
    // Schwa leaves the lips free: it takes the rounding of its neighbours.
    ph("ax", Vowel, P::None, true, 0.055, [0.35, F, F, F, 0.00, 0.50, 0.50, 0.00, F], VOWEL),
    ph("er", Vowel, P::None, true, 0.110, [0.30, 0.40, 0.35, 0.00, 0.00, 0.40, 0.60, 0.00, F],
        Source { rhotic_hz: 650.0, ..VOWEL }),
    diph("ay", 0.170, [0.80, 0.00, 0.00, 0.15, 0.00, 0.30, 0.15, 0.00, F], [0.25, 0.00, 0.00, 0.50, 0.00, 0.85, 0.75, 0.00, F]),
    diph("ey", 0.160, [0.45, 0.00, 0.00, 0.35, 0.00, 0.80, 0.55, 0.00, F], [0.18, 0.00, 0.00, 0.60, 0.00, 0.92, 0.85, 0.00, F]),
    diph("ow", 0.160, [0.45, 0.65, 0.50, 0.00, 0.00, 0.15, 0.55, 0.00, F], [0.25, 0.85, 0.70, 0.00, 0.00, 0.20, 0.80, 0.00, F]),
    diph("aw", 0.170, [0.80, 0.00, 0.00, 0.10, 0.00, 0.30, 0.15, 0.00, F], [0.25, 0.80, 0.65, 0.00, 0.00, 0.20, 0.80, 0.00, F]),
    // Stops: targets of the closure; the release frees the closing articulator.
    ph("p", Stop, P::Labial, false, 0.085, [0.20, F, F, F, 1.30, F, F, F, 0.00], src(0.0, 0.0, 0.0, 1100.0, 1800.0)),
    ph("b", Stop, P::Labial, true, 0.075, [0.20, F, F, F, 1.30, F, F, F, 0.00], src(0.5, 0.0, 0.0, 1100.0, 1800.0)),
    ph("t", Stop, P::Coronal, false, 0.080, [0.15, F, F, F, F, 0.70, F, 1.25, 0.00], src(0.0, 0.0, 0.0, 4200.0, 2000.0)),
    ph("d", Stop, P::Coronal, true, 0.070, [0.15, F, F, F, F, 0.70, F, 1.25, 0.00], src(0.5, 0.0, 0.0, 4200.0, 2000.0)),
    ph("k", Stop, P::Dorsal, false, 0.085, [0.25, F, F, F, F, F, 1.30, 0.00, 0.00], src(0.0, 0.0, 0.0, 2100.0, 700.0)),
    ph("g", Stop, P::Dorsal, true, 0.075, [0.25, F, F, F, F, F, 1.30, 0.00, 0.00], src(0.5, 0.0, 0.0, 2100.0, 700.0)),
    Phoneme {
        symbol: "ch",
        class: Affricate,
        place: P::Coronal,
        voiced: false,
        dur_s: 0.120,
        targets: [0.12, 0.40, 0.45, 0.00, F, 0.70, 0.80, 1.25, 0.00],
        targets2: Some([0.12, 0.45, 0.50, 0.00, F, 0.70, 0.80, 0.88, 0.00]),
        source: src(0.0, 0.0, 0.9, 2900.0, 1000.0),
    },
    Phoneme {
        symbol: "jh",
        class: Affricate,
        place: P::Coronal,
        voiced: true,
        dur_s: 0.105,
        targets: [0.12, 0.40, 0.45, 0.00, F, 0.70, 0.80, 1.25, 0.00],
        targets2: Some([0.12, 0.45, 0.50, 0.00, F, 0.70, 0.80, 0.88, 0.00]),
        source: src(0.5, 0.0, 0.6, 2900.0, 1000.0),
    },
    // Fricatives: near-closure and a frication source.
    ph("f", Fricative, P::Labial, false, 0.090, [0.15, F, F, 0.15, 0.85, F, F, F, 0.00], src(0.0, 0.0, 0.30, 4000.0, 4000.0)),
    ph("v", Fricative, P::Labial, true, 0.065, [0.15, F, F, 0.15, 0.85, F, F, F, 0.00], src(0.7, 0.0, 0.18, 4000.0, 4000.0)),
    ph("th", Fricative, P::Coronal, false, 0.090, [0.15, F, F, F, F, 0.85, F, 0.92, 0.00], src(0.0, 0.0, 0.18, 5000.0, 4000.0)),
    ph("dh", Fricative, P::Coronal, true, 0.045, [0.15, F, F, F, F, 0.85, F, 0.92, 0.00], src(0.7, 0.0, 0.06, 5000.0, 4000.0)),
    ph("s", Fricative, P::Coronal, false, 0.105, [0.06, F, F, 0.25, F, 0.75, 0.80, 0.90, 0.00], src(0.0, 0.0, 1.00, 5200.0, 1800.0)),
    ph("z", Fricative, P::Coronal, true, 0.075, [0.06, F, F, 0.25, F, 0.75, 0.80, 0.90, 0.00], src(0.6, 0.0, 0.60, 5200.0, 1800.0)),
    ph("sh", Fricative, P::Coronal, false, 0.110, [0.10, 0.45, 0.50, 0.00, F, 0.70, 0.80, 0.88, 0.00], src(0.0, 0.0, 1.40, 2900.0, 1000.0)),
    ph("zh", Fricative, P::Coronal, true, 0.080, [0.10, 0.45, 0.50, 0.00, F, 0.70, 0.80, 0.88, 0.00], src(0.6, 0.0, 0.80, 2900.0, 1000.0)),
    ph("hh", Aspirate, P::None, false, 0.060, [F, F, F, F, F, F, F, F, 0.00], src(0.0, 0.7, 0.0, 2500.0, 1500.0)),
    // Nasals: oral closure with the velum open.
    ph("m", Nasal, P::Labial, true, 0.070, [0.20, F, F, F, 1.30, F, F, F, 1.00], VOWEL),
    ph("n", Nasal, P::Coronal, true, 0.065, [0.18, F, F, F, F, 0.70, F, 1.25, 1.00], VOWEL),
    ph("ng", Nasal, P::Dorsal, true, 0.070, [0.25, F, F, F, F, F, 1.30, 0.00, 1.00], VOWEL),
    // Approximants.
    ph("l", Approximant, P::Coronal, true, 0.060, [0.25, F, F, F, F, 0.35, 0.55, 1.05, 0.00],
        Source { lateral: 1.0, ..VOWEL }),
    ph("r", Approximant, P::None, true, 0.060, [0.25, 0.50, 0.40, 0.00, F, 0.35, 0.60, 0.35, 0.00],
        Source { rhotic_hz: 900.0, ..VOWEL }),
    ph("w", Approximant, P::None, true, 0.060, [0.15, 0.95, 0.80, 0.00, 0.35, 0.10, 0.90, 0.00, 0.00], VOWEL),
    ph("y", Approximant, P::None, true, 0.055, [0.10, 0.00, 0.00, 0.50, 0.00, 1.00, 1.02, 0.00, 0.00], VOWEL),
];

/// Looks a phoneme up by symbol.
pub(crate) fn phoneme(symbol: &str) -> Option<&'static Phoneme> {
    INVENTORY.iter().find(|p| p.symbol == symbol)
}

/// The symbols of the inventory, in table order (without `sil`).
pub fn inventory_symbols() -> Vec<&'static str> {
    INVENTORY.iter().filter(|p| p.class != Silence).map(|p| p.symbol).collect()
}

/// A sentence: its text and its phonemes. In `phonemes`, `|` separates
/// words and a `1` after a vowel marks lexical stress (a possible pitch
/// accent).
#[derive(Debug, Clone, Copy)]
pub struct Sentence {
    pub text: &'static str,
    pub phonemes: &'static str,
}

/// The sentences, in corpus order (`s01` first).
pub const SENTENCES: &[Sentence] = &[
    Sentence { text: "Bob bought a blue boat.", phonemes: "b aa1 b | b ao1 t | ax | b l uw1 | b ow1 t" },
    Sentence { text: "My mama made lemon jam.", phonemes: "m ay1 | m aa1 m ax | m ey1 d | l eh1 m ax n | jh ae1 m" },
    Sentence {
        text: "She sells sea shells by the shore.",
        phonemes: "sh iy1 | s eh1 l z | s iy1 | sh eh1 l z | b ay1 | dh ax | sh ao1 r",
    },
    Sentence { text: "Peter picked five pink peppers.", phonemes: "p iy1 t er | p ih1 k t | f ay1 v | p ih1 ng k | p eh1 p er z" },
    Sentence { text: "We were away a year ago.", phonemes: "w iy1 | w er1 | ax w ey1 | ax | y ih1 r | ax g ow1" },
    Sentence {
        text: "Who knew the moon was so cool?",
        phonemes: "hh uw1 | n uw1 | dh ax | m uw1 n | w ax z | s ow1 | k uw1 l",
    },
    Sentence {
        text: "Father opened all the windows.",
        phonemes: "f aa1 dh er | ow1 p ax n d | ao1 l | dh ax | w ih1 n d ow z",
    },
    Sentence {
        text: "Please pass the peas and beans.",
        phonemes: "p l iy1 z | p ae1 s | dh ax | p iy1 z | ae n d | b iy1 n z",
    },
    Sentence {
        text: "A big wave moved the old boat.",
        phonemes: "ax | b ih1 g | w ey1 v | m uw1 v d | dh iy | ow1 l d | b ow1 t",
    },
    Sentence {
        text: "Keep the map in your pocket.",
        phonemes: "k iy1 p | dh ax | m ae1 p | ih n | y ao r | p aa1 k ax t",
    },
    Sentence { text: "Nine mice ran up the hill.", phonemes: "n ay1 n | m ay1 s | r ae1 n | ah1 p | dh ax | hh ih1 l" },
    Sentence {
        text: "Tom wore a warm wool robe.",
        phonemes: "t aa1 m | w ao1 r | ax | w ao1 r m | w uh1 l | r ow1 b",
    },
    Sentence {
        text: "Thank you, how are you?",
        phonemes: "th ae1 ng k | y uw | hh aw1 | aa r | y uw1",
    },
    Sentence {
        text: "Usually the chief judge wore a cap.",
        phonemes: "y uw1 zh ax l iy | dh ax | ch iy1 f | jh ah1 jh | w ao1 r | ax | k ae1 p",
    },
];

/// One phoneme of a sentence.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Token {
    pub phoneme: &'static Phoneme,
    pub stressed: bool,
    /// Index of the word in the sentence.
    pub word: usize,
}

/// Parses a phoneme string ("b aa1 b | ..."): unknown symbols are an error.
pub(crate) fn parse(phonemes: &str) -> Result<Vec<Token>, String> {
    let mut out = Vec::new();
    let mut word = 0;
    for tok in phonemes.split_whitespace() {
        if tok == "|" {
            word += 1;
            continue;
        }
        let (sym, stressed) = match tok.strip_suffix('1') {
            Some(s) => (s, true),
            None => (tok, false),
        };
        let p = phoneme(sym).ok_or_else(|| format!("unknown phoneme `{sym}` in \"{phonemes}\""))?;
        if stressed && !matches!(p.class, Vowel | Diphthong) {
            return Err(format!("stress mark on the consonant `{sym}` in \"{phonemes}\""));
        }
        out.push(Token { phoneme: p, stressed, word });
    }
    if out.is_empty() {
        return Err("empty phoneme string".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sentence_parses_and_every_phoneme_is_used() {
        let mut used = std::collections::HashSet::new();
        for s in SENTENCES {
            let toks = parse(s.phonemes).unwrap_or_else(|e| panic!("{}: {e}", s.text));
            assert!(toks.iter().any(|t| t.stressed), "{}", s.text);
            for t in toks {
                used.insert(t.phoneme.symbol);
            }
        }
        for p in INVENTORY.iter().filter(|p| p.class != Silence) {
            assert!(used.contains(p.symbol), "phoneme {} is never used", p.symbol);
        }
    }

    #[test]
    fn tables_are_consistent() {
        for p in INVENTORY {
            assert_eq!(p.targets2.is_some(), matches!(p.class, Diphthong | Affricate), "{}", p.symbol);
            if matches!(p.class, Stop | Affricate | Nasal) {
                let a = p.place.articulator().unwrap();
                assert!(p.targets[a] > 1.0, "{}: closure target must pass contact", p.symbol);
            }
            if matches!(p.class, Vowel | Diphthong) {
                assert!(p.targets[CLOSE] == 0.0 && p.targets[TIP] == 0.0, "{}", p.symbol);
            }
        }
        assert!(parse("b xx").is_err());
        assert!(parse("b1 aa").is_err());
        assert!(parse(" | ").is_err());
    }
}
