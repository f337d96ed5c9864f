//! Scores by phonetic label (`eval --by-label TIER`, issue 20): where in
//! the speech do the estimators fail?
//!
//! Each held-out frame takes the label of the tier's interval at its time,
//! and the label a class from a phone-class table ([`PhoneClasses`]): the
//! default table maps SAMPA, IPA and ARPAbet symbols to the classes of
//! [`CLASSES`] by place of articulation and, for vowels, lip rounding and
//! opening; a TOML file extends or overrides it. Per class, pooled over a
//! speaker's held-out takes: the number of frames, the RMSE of the
//! estimate (corpus units, over every coordinate) and Pearson r within
//! those frames (per coordinate, averaged over the coordinates where it is
//! defined).

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::DMatrix;

use crate::corpus::textgrid::Tier;

/// The classes of the default table, in table order. Labels in no class
/// are `other`.
pub const CLASSES: &[&str] = &[
    "silence",
    "bilabial",
    "labiodental",
    "dental",
    "alveolar",
    "postalveolar",
    "velar",
    "glottal",
    "approximant",
    "labial-velar",
    "rounded vowel",
    "open vowel",
    "other vowel",
    "other",
];

/// The phone alphabet of a tier's labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Alphabet {
    Sampa,
    Ipa,
    Arpabet,
}

impl std::str::FromStr for Alphabet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "sampa" | "x-sampa" => Ok(Alphabet::Sampa),
            "ipa" => Ok(Alphabet::Ipa),
            "arpabet" => Ok(Alphabet::Arpabet),
            other => Err(format!("alphabet `{other}`: expected sampa, ipa or arpabet")),
        }
    }
}

impl Alphabet {
    pub fn name(self) -> &'static str {
        match self {
            Alphabet::Sampa => "sampa",
            Alphabet::Ipa => "ipa",
            Alphabet::Arpabet => "arpabet",
        }
    }
}

/// Silence and pause marks of aligners and annotators, in every alphabet.
const SILENCE: &[&str] = &["", "sil", "sp", "spn", "pau", "h#", "#", "_", "<p:>", "<sil>", "<p>", "silence"];

type Table = &'static [(&'static str, &'static [&'static str])];

const SAMPA: Table = &[
    ("bilabial", &["p", "b", "m"]),
    ("labiodental", &["f", "v", "pf", "F"]),
    ("dental", &["T", "D"]),
    ("alveolar", &["t", "d", "n", "s", "z", "l", "ts", "4"]),
    ("postalveolar", &["S", "Z", "tS", "dZ"]),
    ("velar", &["k", "g", "N", "x", "C"]),
    ("glottal", &["h", "?"]),
    ("approximant", &["j", "r", "R", "r\\"]),
    ("labial-velar", &["w", "W"]),
    ("rounded vowel", &["u", "U", "o", "O", "y", "Y", "2", "9", "Q", "OY", "OI", "oU", "@U"]),
    ("open vowel", &["a", "A", "6", "{", "V", "aI", "aU", "a6"]),
    ("other vowel", &["i", "I", "e", "E", "@", "3", "eI", "I@", "E@", "e@"]),
];

const IPA: Table = &[
    ("bilabial", &["p", "b", "m", "ɸ", "β"]),
    ("labiodental", &["f", "v", "ɱ", "pf"]),
    ("dental", &["θ", "ð"]),
    ("alveolar", &["t", "d", "n", "s", "z", "l", "ɾ", "ts"]),
    ("postalveolar", &["ʃ", "ʒ", "tʃ", "dʒ", "t͡ʃ", "d͡ʒ"]),
    ("velar", &["k", "g", "ɡ", "ŋ", "x", "ç"]),
    ("glottal", &["h", "ʔ"]),
    ("approximant", &["j", "r", "ɹ", "ʁ", "ʀ", "ɻ"]),
    ("labial-velar", &["w", "ʍ"]),
    ("rounded vowel", &["u", "ʊ", "o", "ɔ", "y", "ʏ", "ø", "œ", "ɒ", "ɔʏ", "ɔɪ", "oʊ", "əʊ"]),
    ("open vowel", &["a", "ɑ", "æ", "ɐ", "ʌ", "aɪ", "aʊ", "ɑɪ"]),
    ("other vowel", &["i", "ɪ", "e", "ɛ", "ə", "ɜ", "eɪ", "ɪə", "ɛə"]),
];

/// Lower case, stress digits stripped (`AA1` -> `aa`).
const ARPABET: Table = &[
    ("bilabial", &["p", "b", "m", "em"]),
    ("labiodental", &["f", "v"]),
    ("dental", &["th", "dh"]),
    ("alveolar", &["t", "d", "n", "s", "z", "l", "el", "en", "dx", "nx"]),
    ("postalveolar", &["sh", "zh", "ch", "jh"]),
    ("velar", &["k", "g", "ng", "eng"]),
    ("glottal", &["hh", "q"]),
    ("approximant", &["r", "y"]),
    ("labial-velar", &["w", "wh"]),
    ("rounded vowel", &["uw", "uh", "ow", "ao", "oy", "ux"]),
    ("open vowel", &["aa", "ae", "ah", "aw", "ay"]),
    ("other vowel", &["iy", "ih", "eh", "ey", "er", "ax", "axr", "ix", "ax-h"]),
];

/// Symbols only ARPAbet has (two letters, lower case): one of them among
/// ASCII labels says ARPAbet rather than SAMPA.
const ARPABET_ONLY: &[&str] = &["aa", "ae", "ah", "ao", "aw", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw", "sh", "zh", "ch", "jh", "th", "dh", "ng", "hh", "ax"];

/// Symbol -> class, per alphabet: the default table plus a user's file.
#[derive(Debug, Clone, PartialEq)]
pub struct PhoneClasses {
    maps: BTreeMap<&'static str, BTreeMap<String, String>>,
    /// Classes in table order (the defaults, then any a file adds).
    pub order: Vec<String>,
}

/// What `--by-label` asks for: the tier, the class table, the alphabet
/// (`None`: detected from the labels).
#[derive(Debug, Clone, PartialEq)]
pub struct LabelSpec {
    pub tier: String,
    pub classes: PhoneClasses,
    pub alphabet: Option<Alphabet>,
}

#[derive(Debug, thiserror::Error)]
pub enum LabelError {
    #[error("{path}: {msg}")]
    ClassFile { path: std::path::PathBuf, msg: String },
}

impl Default for PhoneClasses {
    fn default() -> Self {
        let mut maps = BTreeMap::new();
        for (alphabet, table) in [(Alphabet::Sampa, SAMPA), (Alphabet::Ipa, IPA), (Alphabet::Arpabet, ARPABET)] {
            let mut m = BTreeMap::new();
            for (class, symbols) in table {
                for s in *symbols {
                    m.insert(s.to_string(), class.to_string());
                }
            }
            maps.insert(alphabet.name(), m);
        }
        PhoneClasses { maps, order: CLASSES.iter().map(|c| c.to_string()).collect() }
    }
}

impl PhoneClasses {
    /// The default table with `path`'s additions: TOML tables `[sampa]`,
    /// `[ipa]`, `[arpabet]`, each `class = ["symbol", ...]`; a symbol
    /// given moves to that class, a new class name is added.
    pub fn with_file(path: &Path) -> Result<Self, LabelError> {
        let err = |msg: String| LabelError::ClassFile { path: path.to_owned(), msg };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let doc: toml::Table = toml::from_str(&text).map_err(|e| err(e.message().trim().to_string()))?;
        let mut out = PhoneClasses::default();
        for (alphabet, classes) in doc {
            let a: Alphabet = alphabet.parse().map_err(err)?;
            let classes = classes.as_table().ok_or_else(|| err(format!("[{alphabet}] must be a table of class = [symbols]")))?;
            for (class, symbols) in classes {
                let list = symbols.as_array().ok_or_else(|| err(format!("[{alphabet}] {class}: expected a list of symbols")))?;
                for s in list {
                    let s = s.as_str().ok_or_else(|| err(format!("[{alphabet}] {class}: `{s}` is not a string")))?;
                    out.maps.get_mut(a.name()).unwrap().insert(s.to_string(), class.clone());
                }
                if !out.order.contains(class) {
                    let other = out.order.len() - 1;
                    out.order.insert(other, class.clone());
                }
            }
        }
        Ok(out)
    }

    /// The class of `label` in `alphabet`: silence marks, then the symbol
    /// as written, then without length and nasality marks (`a:`, `aː`,
    /// `a~`) or ARPAbet's stress digit, then (SAMPA) without a vocalised r
    /// (`o:6`); `other` when none matches.
    pub fn class_of(&self, label: &str, alphabet: Alphabet) -> &str {
        let label = label.trim();
        if SILENCE.iter().any(|s| s.eq_ignore_ascii_case(label)) {
            return "silence";
        }
        let map = &self.maps[alphabet.name()];
        let key = match alphabet {
            Alphabet::Arpabet => label.trim_end_matches(|c: char| c.is_ascii_digit()).to_ascii_lowercase(),
            _ => label.to_string(),
        };
        let bare = |k: &str| k.trim_end_matches([':', 'ː', '~', '\u{303}']).to_string();
        // German SAMPA's vocalised r after a long vowel (`e:6`, `o:6`): the vowel's class.
        let unr = key.strip_suffix('6').filter(|k| !k.is_empty() && alphabet == Alphabet::Sampa).map(bare);
        [Some(key.clone()), Some(bare(&key)), unr].into_iter().flatten().find_map(|k| map.get(&k)).map_or("other", String::as_str)
    }
}

/// The alphabet of `labels`: IPA when any is not ASCII, ARPAbet when every
/// one is an ARPAbet symbol (or silence) and one is ARPAbet's alone, else SAMPA.
pub fn detect_alphabet<'a>(labels: impl IntoIterator<Item = &'a str>) -> Alphabet {
    let arpabet = PhoneClasses::default();
    let (mut all_arpabet, mut arpabet_only) = (true, false);
    for l in labels {
        if !l.is_ascii() {
            return Alphabet::Ipa;
        }
        let key = l.trim().trim_end_matches(|c: char| c.is_ascii_digit()).to_ascii_lowercase();
        arpabet_only |= ARPABET_ONLY.contains(&key.as_str());
        all_arpabet &= arpabet.class_of(l, Alphabet::Arpabet) != "other";
    }
    if all_arpabet && arpabet_only { Alphabet::Arpabet } else { Alphabet::Sampa }
}

/// One class's scores for one estimator.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClassScore {
    pub class: String,
    pub frames: usize,
    /// Over every coordinate of those frames (corpus units).
    pub rmse: Option<f64>,
    /// Mean over the coordinates of Pearson r within those frames.
    pub r: Option<f64>,
}

/// Pools held-out frames by class for one estimator.
#[derive(Debug, Default)]
pub struct ClassPool {
    /// class -> (frames, per coordinate: measured and estimated values).
    pools: BTreeMap<String, (usize, Vec<(Vec<f64>, Vec<f64>)>)>,
}

impl ClassPool {
    /// Adds an utterance: row k of `measured`/`estimated` (frames × coordinates)
    /// is at `times_s[k]` and takes its class from `tier` (frames outside
    /// every interval are not counted).
    pub fn add(&mut self, tier: &Tier, times_s: &[f64], measured: &DMatrix<f64>, estimated: &DMatrix<f64>, classes: &PhoneClasses, alphabet: Alphabet) {
        let cols = measured.ncols();
        for (k, &t) in times_s.iter().enumerate().take(measured.nrows().min(estimated.nrows())) {
            let Some(iv) = tier.interval_at(t) else { continue };
            let class = classes.class_of(&iv.label, alphabet).to_string();
            let entry = self.pools.entry(class).or_insert_with(|| (0, vec![(Vec::new(), Vec::new()); cols]));
            entry.0 += 1;
            for (j, (m, e)) in entry.1.iter_mut().enumerate() {
                let (a, b) = (measured[(k, j)], estimated[(k, j)]);
                if a.is_finite() && b.is_finite() {
                    m.push(a);
                    e.push(b);
                }
            }
        }
    }

    /// The scores, in `order` (classes with no frame left out).
    pub fn scores(&self, order: &[String]) -> Vec<ClassScore> {
        let mut out = Vec::new();
        for class in order {
            let Some((frames, coords)) = self.pools.get(class) else { continue };
            let (mut sq, mut n) = (0.0, 0usize);
            let mut rs = Vec::new();
            for (m, e) in coords {
                sq += m.iter().zip(e).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
                n += m.len();
                rs.extend(super::pearson(m, e));
            }
            let rmse = (n > 0).then(|| (sq / n as f64).sqrt());
            let r = (!rs.is_empty()).then(|| rs.iter().sum::<f64>() / rs.len() as f64);
            out.push(ClassScore { class: class.clone(), frames: *frames, rmse, r });
        }
        out
    }
}

/// The by-label table: a row per class (those of the first column), its
/// frames, then the RMSE and r of each named column of scores (estimators,
/// or study rows), all over the same classes and frames.
pub fn class_table(columns: &[(String, &[ClassScore])], units: &str) -> String {
    let mut header = vec!["class".to_string(), "frames".into()];
    header.extend(columns.iter().flat_map(|(name, _)| [format!("{name} RMSE ({units})"), format!("{name} r")]));
    let mut rows = vec![header];
    let cell = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
    for (i, c) in columns.first().map_or(&[][..], |(_, s)| *s).iter().enumerate() {
        let mut row = vec![c.class.clone(), c.frames.to_string()];
        for (_, scores) in columns {
            row.push(cell(scores[i].rmse));
            row.push(cell(scores[i].r));
        }
        rows.push(row);
    }
    super::format_table(&rows, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::corpus::textgrid::{Interval, TierItems};

    #[test]
    fn classes_in_three_alphabets() {
        let c = PhoneClasses::default();
        assert_eq!(c.class_of("m", Alphabet::Sampa), "bilabial");
        assert_eq!(c.class_of("a:", Alphabet::Sampa), "open vowel");
        assert_eq!(c.class_of("S", Alphabet::Sampa), "postalveolar");
        assert_eq!(c.class_of("s", Alphabet::Sampa), "alveolar");
        assert_eq!(c.class_of("y:", Alphabet::Sampa), "rounded vowel");
        assert_eq!(c.class_of("o:6", Alphabet::Sampa), "rounded vowel");
        assert_eq!(c.class_of("e:6", Alphabet::Sampa), "other vowel");
        assert_eq!(c.class_of("6", Alphabet::Sampa), "open vowel");
        assert_eq!(c.class_of("ʃ", Alphabet::Ipa), "postalveolar");
        assert_eq!(c.class_of("uː", Alphabet::Ipa), "rounded vowel");
        assert_eq!(c.class_of("UW1", Alphabet::Arpabet), "rounded vowel");
        assert_eq!(c.class_of("y", Alphabet::Arpabet), "approximant");
        assert_eq!(c.class_of("", Alphabet::Arpabet), "silence");
        assert_eq!(c.class_of("<p:>", Alphabet::Sampa), "silence");
        assert_eq!(c.class_of("qq", Alphabet::Sampa), "other");
    }

    #[test]
    fn alphabet_detection() {
        assert_eq!(detect_alphabet(["b", "aa", "t", ""]), Alphabet::Arpabet);
        assert_eq!(detect_alphabet(["m", "a", "m", "a:"]), Alphabet::Sampa);
        assert_eq!(detect_alphabet(["m", "ɑ"]), Alphabet::Ipa);
        // `y` alone is ambiguous: SAMPA (the rounded vowel).
        assert_eq!(detect_alphabet(["y", "t"]), Alphabet::Sampa);
    }

    #[test]
    fn pooled_scores_per_class() {
        let iv = |a: f64, b: f64, l: &str| Interval { start_s: a, end_s: b, label: l.into() };
        let tier = Tier { name: "phones".into(), start_s: 0.0, end_s: 1.0, items: TierItems::Intervals(vec![iv(0.0, 0.5, "m"), iv(0.5, 1.0, "a")]) };
        let times: Vec<f64> = (0..10).map(|k| k as f64 / 10.0).collect();
        // Column 0: estimate exact on "m" frames, off by 2 on "a" frames.
        let measured = DMatrix::from_fn(10, 1, |k, _| k as f64);
        let estimated = DMatrix::from_fn(10, 1, |k, _| if k < 5 { k as f64 } else { k as f64 + 2.0 });
        let mut pool = ClassPool::default();
        pool.add(&tier, &times, &measured, &estimated, &PhoneClasses::default(), Alphabet::Sampa);
        let s = pool.scores(&PhoneClasses::default().order);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].class.as_str(), s[0].frames, s[0].rmse), ("bilabial", 5, Some(0.0)));
        assert_eq!((s[1].class.as_str(), s[1].frames, s[1].rmse), ("open vowel", 5, Some(2.0)));
        // An offset leaves r at 1 within the class.
        assert!((s[1].r.unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_class_file_extends_the_table() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("classes.toml");
        std::fs::write(&p, "[sampa]\nbilabial = [\"pf\"]\nclick = [\"!\"]\n").unwrap();
        let c = PhoneClasses::with_file(&p).unwrap();
        assert_eq!(c.class_of("pf", Alphabet::Sampa), "bilabial");
        assert_eq!(c.class_of("!", Alphabet::Sampa), "click");
        assert_eq!(c.order.last().unwrap(), "other");
        std::fs::write(&p, "[klingon]\nx = [\"q\"]\n").unwrap();
        let e = PhoneClasses::with_file(&p).unwrap_err().to_string();
        assert!(e.contains("classes.toml") && e.contains("klingon"), "{e}");
    }
}
