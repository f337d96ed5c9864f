//! The corpus format of FORMAT.md (corpus.toml + audio/*.wav + tracks/*.csv),
//! C3D marker files, and the paper's train/test split.
//!
//! A track file is `tracks/<id>.csv`, or `tracks/<id>.c3d` (or `.C3D`) when there is no
//! CSV (C3D points in the corpus `units`, times from 0 at POINT:RATE).

pub mod blendshapes;
pub mod c3d;
pub mod sites;
pub mod textgrid;
pub mod tracks;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

pub use tracks::{Source, Track};

use crate::audio::{self, AudioError, Signal};

/// Errors of the corpus module; each names the file (and line where known).
#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}: {msg}")]
    Toml { path: PathBuf, msg: String },
    #[error("{path}, line {line}: {msg}")]
    Manifest { path: PathBuf, line: usize, msg: String },
    #[error("{path}, line {line}: {msg}")]
    Csv { path: PathBuf, line: u64, msg: String },
    #[error("{path}: {msg}")]
    C3d { path: PathBuf, msg: String },
    #[error("{path}: {msg}")]
    Track { path: PathBuf, msg: String },
    #[error(transparent)]
    Audio(#[from] AudioError),
    #[error(transparent)]
    Labels(#[from] textgrid::TextGridError),
}

#[derive(Debug, Deserialize)]
struct RawManifest {
    name: String,
    #[serde(default)]
    description: String,
    frame_rate_hz: Spanned<f64>,
    units: String,
    #[serde(default)]
    axes: String,
    /// FORMAT.md v1.1: where each positive axis points on the speaker.
    #[serde(default)]
    orientation: Option<Spanned<RawOrientation>>,
    /// FORMAT.md v1.1: each marker's anatomical site.
    #[serde(default)]
    markers: Option<Spanned<BTreeMap<String, String>>>,
    /// talkface extension: channel -> morph target of a blendshape corpus.
    #[serde(default)]
    blendshapes: Option<Spanned<toml::Table>>,
    #[serde(default)]
    regions: Option<Spanned<toml::Table>>,
    /// Sentinel value(s) a tracker writes for a lost marker: a number or a
    /// list of numbers.
    #[serde(default)]
    missing_value: Option<Spanned<toml::Value>>,
    #[serde(default, rename = "utterance")]
    utterances: Vec<Spanned<RawUtterance>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOrientation {
    x: String,
    y: String,
    /// Optional for midsagittal (x/y-only) data.
    #[serde(default)]
    z: Option<String>,
}

#[derive(Debug, Deserialize)]
struct RawUtterance {
    id: Spanned<String>,
    speaker: String,
    sentence: String,
    take: Spanned<i64>,
    #[serde(default)]
    text: String,
    #[serde(default)]
    split: Option<Spanned<String>>,
}

/// Which set an utterance belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    Train,
    Test,
}

/// A facial region: the markers or channels scored together.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    pub name: String,
    pub members: Vec<String>,
}

/// One utterance of the manifest, with its files.
#[derive(Debug, Clone, PartialEq)]
pub struct Utterance {
    pub id: String,
    pub speaker: String,
    pub sentence: String,
    pub take: u32,
    pub text: String,
    /// The manifest's `split`, when it gives one.
    pub split: Option<Role>,
    pub audio_path: PathBuf,
    pub track_path: PathBuf,
    /// FORMAT.md v1.1: `labels/<id>.TextGrid`, when the corpus has one.
    pub labels_path: Option<PathBuf>,
}

/// Which take of each sentence the paper's protocol holds out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HoldOut {
    /// The take with the largest `take` number (default).
    #[default]
    Largest,
    /// The take with the smallest `take` number.
    Smallest,
    /// The take with this number (sentences without it hold nothing out).
    Take(u32),
}

impl std::str::FromStr for HoldOut {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "largest" | "last" => Ok(Self::Largest),
            "smallest" | "first" => Ok(Self::Smallest),
            n => n
                .parse::<u32>()
                .map(Self::Take)
                .map_err(|_| format!("`{s}`: expected largest, smallest or a take number")),
        }
    }
}

/// Cross-validation by take (`eval --folds`): every take of a speaker is
/// held out in exactly one fold, and the models of each fold train on the
/// speaker's other takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Folds {
    /// k folds: take i (in take order) of the s-th sentence of a speaker
    /// goes to fold (i + s) mod k, so that a fold holds about one take of
    /// each sentence and folds stay balanced when sentences have one take.
    K(usize),
    /// Each take on its own (leave one take out).
    All,
}

impl std::str::FromStr for Folds {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "all" | "takes" => Ok(Self::All),
            n => match n.parse::<usize>() {
                Ok(k) if k >= 2 => Ok(Self::K(k)),
                _ => Err(format!("`{s}`: expected a number of folds (2 or more) or `all` (leave one take out)")),
            },
        }
    }
}

/// An opened, validated corpus.
#[derive(Debug, Clone)]
pub struct Corpus {
    pub root: PathBuf,
    pub manifest_path: PathBuf,
    pub name: String,
    pub description: String,
    pub frame_rate_hz: f64,
    pub units: String,
    pub axes: String,
    /// The manifest's optional `orientation` (FORMAT.md v1.1) as the map
    /// from corpus axes to mesh axes (mesh +X = the speaker's left, +Y
    /// superior, +Z anterior); see [`crate::corpus::sites::mesh_from_orientation`].
    pub orientation: Option<[[f64; 3]; 3]>,
    /// The manifest's optional `[markers]` table: marker name -> site.
    pub marker_sites: BTreeMap<String, crate::corpus::sites::Site>,
    /// The manifest's optional `[blendshapes]` table (a talkface extension):
    /// channel -> morph target, see [`crate::animate::blendshapes`].
    pub blendshapes: BTreeMap<String, crate::corpus::blendshapes::Override>,
    pub regions: Vec<Region>,
    pub utterances: Vec<Utterance>,
    /// Values that mean "not measured" in this corpus's tracks (the
    /// manifest's optional `missing_value`: X-ray microbeam files write
    /// 1000000, some trackers 0 or 9999), read as missing.
    pub missing_values: Vec<f64>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// True when `id` is a plain file stem that cannot leave the corpus folder.
fn is_plain_id(id: &str) -> bool {
    !id.is_empty()
        && !id.starts_with('.')
        && id.chars().all(|c| c.is_ascii_alphanumeric() || "-_+.@".contains(c))
}

impl Corpus {
    /// Opens `dir/corpus.toml`, checks it and every file it names.
    ///
    /// Checks: UTF-8 text; TOML syntax; required fields; frame rate > 0; ids unique and
    /// plain file stems; takes >= 1; `split` on all utterances or none, and
    /// only "train"/"test"; audio and track files exist; every region member
    /// is a marker or channel of at least one track. The manifest checks
    /// alone, on text, are [`Corpus::from_manifest_str`].
    pub fn open(dir: &Path) -> Result<Corpus, CorpusError> {
        let manifest_path = dir.join("corpus.toml");
        let bytes = std::fs::read(&manifest_path)
            .map_err(|error| CorpusError::Io { path: manifest_path.clone(), error })?;
        let text = std::str::from_utf8(&bytes).map_err(|e| CorpusError::Toml {
            path: manifest_path.clone(),
            msg: crate::io::not_utf8_message(&bytes, &e),
        })?;
        let (mut corpus, regions_at) = Self::parse_manifest(text, dir, &manifest_path, &mut |id| {
            let audio_path = dir.join("audio").join(format!("{id}.wav"));
            if !audio_path.is_file() {
                return Err(format!("utterance `{id}`: missing audio file {}", audio_path.display()));
            }
            let csv = dir.join("tracks").join(format!("{id}.csv"));
            // Vicon and Motion Analysis software write `.C3D` as often as `.c3d`.
            let c3d = ["c3d", "C3D"].map(|ext| dir.join("tracks").join(format!("{id}.{ext}"))).into_iter().find(|p| p.is_file());
            let track_path = if csv.is_file() {
                csv
            } else if let Some(c3d) = c3d {
                c3d
            } else {
                return Err(format!("utterance `{id}`: missing track file {}", csv.display()));
            };
            Ok((audio_path, track_path))
        })?;
        corpus.check_regions_in_tracks(text, regions_at)?;
        for u in &mut corpus.utterances {
            let labels = ["TextGrid", "textgrid"].map(|ext| dir.join("labels").join(format!("{}.{ext}", u.id)));
            u.labels_path = labels.into_iter().find(|p| p.is_file());
        }
        Ok(corpus)
    }

    /// The manifest checks of [`Corpus::open`] on manifest text, without
    /// touching the disk: `dir` is the corpus folder the paths are made in
    /// (`dir/audio/<id>.wav`, `dir/tracks/<id>.csv`), nothing is checked to
    /// exist, and region members are not checked against the tracks. Errors
    /// name `dir/corpus.toml`.
    pub fn from_manifest_str(text: &str, dir: &Path) -> Result<Corpus, CorpusError> {
        let manifest_path = dir.join("corpus.toml");
        let (corpus, _) = Self::parse_manifest(text, dir, &manifest_path, &mut |id| {
            Ok((dir.join("audio").join(format!("{id}.wav")), dir.join("tracks").join(format!("{id}.csv"))))
        })?;
        Ok(corpus)
    }

    /// Parses and checks the manifest; `locate` gives an utterance's audio
    /// and track paths from its id, or the message of a missing file. Also
    /// returns the byte offset of `[regions]` (for messages).
    fn parse_manifest(
        text: &str,
        dir: &Path,
        manifest_path: &Path,
        locate: &mut dyn FnMut(&str) -> Result<(PathBuf, PathBuf), String>,
    ) -> Result<(Corpus, usize), CorpusError> {
        let raw: RawManifest = toml::from_str(text)
            .map_err(|e| CorpusError::Toml { path: manifest_path.to_owned(), msg: toml_message(text, &e) })?;
        let err = |offset: usize, msg: String| CorpusError::Manifest {
            path: manifest_path.to_owned(),
            line: line_of(text, offset),
            msg,
        };

        let rate = *raw.frame_rate_hz.get_ref();
        if !(rate.is_finite() && rate > 0.0) {
            return Err(err(raw.frame_rate_hz.span().start, format!("frame_rate_hz = {rate} must be positive")));
        }
        let regions_at = raw.regions.as_ref().map(|r| r.span().start).unwrap_or(0);
        let regions = manifest_regions(raw.regions.as_ref().map(|r| r.get_ref()), regions_at, &err)?;
        let utterances = manifest_utterances(&raw.utterances, text, locate, &err)?;
        let missing_values = raw.missing_value.as_ref().map(|v| manifest_missing_values(v, &err)).transpose()?.unwrap_or_default();
        let orientation = match &raw.orientation {
            None => None,
            Some(o) => {
                let r = o.get_ref();
                Some(
                    crate::corpus::sites::mesh_from_orientation(&r.x, &r.y, r.z.as_deref())
                        .map_err(|m| err(o.span().start, format!("orientation: {m}")))?,
                )
            }
        };
        let marker_sites = raw.markers.as_ref().map(|m| manifest_marker_sites(m, &err)).transpose()?.unwrap_or_default();
        let mut blendshapes = BTreeMap::new();
        if let Some(b) = &raw.blendshapes {
            for (channel, v) in b.get_ref() {
                let o = crate::corpus::blendshapes::Override::from_toml(channel, v).map_err(|e| err(b.span().start, e.to_string()))?;
                blendshapes.insert(channel.clone(), o);
            }
        }
        let corpus = Corpus {
            orientation,
            blendshapes,
            marker_sites,
            missing_values,
            root: dir.to_owned(),
            manifest_path: manifest_path.to_owned(),
            name: raw.name,
            description: raw.description,
            frame_rate_hz: rate,
            units: raw.units,
            axes: raw.axes,
            regions,
            utterances,
        };
        Ok((corpus, regions_at))
    }

    /// Every region member must be a marker or channel of some track
    /// (`text` is the manifest and `regions_at` where its `[regions]` is, for line numbers).
    fn check_regions_in_tracks(&self, text: &str, regions_at: usize) -> Result<(), CorpusError> {
        let corpus = self;
        let err = |offset: usize, msg: String| CorpusError::Manifest {
            path: corpus.manifest_path.clone(),
            line: line_of(text, offset),
            msg,
        };
        let mut names_in_tracks = std::collections::HashSet::new();
        for u in &corpus.utterances {
            for s in corpus.track_sources(u)? {
                names_in_tracks.insert(s);
            }
        }
        for r in &corpus.regions {
            for m in &r.members {
                if !names_in_tracks.contains(m) {
                    let at = text.find(&format!("\"{m}\"")).unwrap_or(regions_at);
                    return Err(err(at, format!("region `{}` names `{m}`, which no track has", r.name)));
                }
            }
        }
        Ok(())
    }

    /// The marker and channel names of an utterance's track (CSV: header only).
    fn track_sources(&self, u: &Utterance) -> Result<Vec<String>, CorpusError> {
        if u.track_path.extension().is_some_and(|e| e.eq_ignore_ascii_case("c3d")) {
            let t = self.load_track(u)?;
            return Ok(t.sources.into_iter().map(|s| s.name).chain(t.columns).collect());
        }
        let path = &u.track_path;
        let file = std::fs::File::open(path).map_err(|error| CorpusError::Io { path: path.clone(), error })?;
        let mut rdr = csv::ReaderBuilder::new().has_headers(true).from_reader(std::io::BufReader::new(file));
        let headers = rdr
            .headers()
            .map_err(|e| CorpusError::Csv { path: path.clone(), line: 1, msg: e.to_string() })?;
        let columns: Vec<String> = headers.iter().skip(1).map(|h| h.trim().to_string()).collect();
        let mut names: Vec<String> = tracks::group_sources(&columns).into_iter().map(|s| s.name).collect();
        // A region may name a 2D marker's columns (`TT_x`) as well as the marker.
        names.extend(columns);
        Ok(names)
    }

    pub fn utterance(&self, id: &str) -> Option<&Utterance> {
        self.utterances.iter().find(|u| u.id == id)
    }

    /// Speakers in manifest order.
    pub fn speakers(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for u in &self.utterances {
            if !out.contains(&u.speaker) {
                out.push(u.speaker.clone());
            }
        }
        out
    }

    /// True when the manifest gives `split` (on every utterance).
    pub fn has_manifest_split(&self) -> bool {
        self.utterances.first().is_some_and(|u| u.split.is_some())
    }

    /// The role of every utterance (same order as `utterances`).
    ///
    /// With the manifest's `split`, that. Otherwise the paper's protocol: per
    /// speaker and sentence, the take chosen by `hold_out` is the test take
    /// and the others train; a sentence with a single take has nothing to
    /// hold out and trains.
    pub fn split(&self, hold_out: HoldOut) -> Vec<Role> {
        if self.has_manifest_split() {
            return self.utterances.iter().map(|u| u.split.unwrap_or(Role::Train)).collect();
        }
        let mut groups: BTreeMap<(&str, &str), Vec<u32>> = BTreeMap::new();
        for u in &self.utterances {
            groups.entry((&u.speaker, &u.sentence)).or_default().push(u.take);
        }
        self.utterances
            .iter()
            .map(|u| {
                let takes = &groups[&(u.speaker.as_str(), u.sentence.as_str())];
                if takes.len() < 2 {
                    return Role::Train;
                }
                let held = match hold_out {
                    HoldOut::Largest => *takes.iter().max().unwrap(),
                    HoldOut::Smallest => *takes.iter().min().unwrap(),
                    HoldOut::Take(n) => n,
                };
                if u.take == held { Role::Test } else { Role::Train }
            })
            .collect()
    }

    /// The roles of every utterance (same order as `utterances`) in each
    /// cross-validation fold of `speaker`: test = the fold's takes of that
    /// speaker, train = the speaker's other takes; other speakers' takes
    /// are train (they are not loaded for this speaker). A manifest
    /// `split` is ignored. Folds without a test take are left out.
    pub fn fold_roles(&self, speaker: &str, folds: Folds) -> Vec<Vec<Role>> {
        let mine: Vec<usize> = (0..self.utterances.len()).filter(|&i| self.utterances[i].speaker == speaker).collect();
        let mut sentences: Vec<&str> = Vec::new();
        for &i in &mine {
            if !sentences.contains(&self.utterances[i].sentence.as_str()) {
                sentences.push(&self.utterances[i].sentence);
            }
        }
        // The fold of each of the speaker's utterances.
        let mut fold_of = vec![0usize; self.utterances.len()];
        let k = match folds {
            Folds::All => {
                for (f, &i) in mine.iter().enumerate() {
                    fold_of[i] = f;
                }
                mine.len()
            }
            Folds::K(k) => {
                for (si, sentence) in sentences.iter().enumerate() {
                    let mut takes: Vec<usize> = mine.iter().copied().filter(|&i| self.utterances[i].sentence == *sentence).collect();
                    takes.sort_by_key(|&i| (self.utterances[i].take, i));
                    for (pos, &i) in takes.iter().enumerate() {
                        fold_of[i] = (pos + si) % k;
                    }
                }
                k
            }
        };
        (0..k)
            .map(|f| {
                (0..self.utterances.len())
                    .map(|i| if self.utterances[i].speaker == speaker && fold_of[i] == f { Role::Test } else { Role::Train })
                    .collect::<Vec<Role>>()
            })
            .filter(|roles| roles.contains(&Role::Test))
            .collect()
    }

    /// Reads an utterance's track, checked against the corpus frame rate;
    /// the corpus's `missing_value`s become missing (NaN), and a value no
    /// measurement has (|v| > [`tracks::MAX_ABS_VALUE`]) is an error naming
    /// the file and the row.
    pub fn load_track(&self, u: &Utterance) -> Result<Track, CorpusError> {
        let mut track = self.read_track_file(u)?;
        if !self.missing_values.is_empty() {
            for v in &mut track.data {
                if self.missing_values.contains(v) {
                    *v = f64::NAN;
                }
            }
        }
        track.check_magnitudes()?;
        Ok(track)
    }

    fn read_track_file(&self, u: &Utterance) -> Result<Track, CorpusError> {
        let track = if u.track_path.extension().is_some_and(|e| e.eq_ignore_ascii_case("c3d")) {
            let (track, info) = c3d::read_c3d(&u.track_path)?;
            if (info.frame_rate_hz - self.frame_rate_hz).abs() > 1e-3 * self.frame_rate_hz {
                return Err(CorpusError::Track {
                    path: u.track_path.clone(),
                    msg: format!("POINT:RATE {} Hz, the manifest says {} Hz", info.frame_rate_hz, self.frame_rate_hz),
                });
            }
            track
        } else {
            tracks::read_csv(&u.track_path)?
        };
        if track.frames() >= 2 {
            let n = track.frames();
            let mean_dt = (track.times_s[n - 1] - track.times_s[0]) / (n - 1) as f64;
            let want = 1.0 / self.frame_rate_hz;
            if (mean_dt - want).abs() > 0.02 * want {
                return Err(CorpusError::Track {
                    path: u.track_path.clone(),
                    msg: format!(
                        "frames are {:.3} ms apart on average, but frame_rate_hz = {} means {:.3} ms",
                        mean_dt * 1e3,
                        self.frame_rate_hz,
                        want * 1e3
                    ),
                });
            }
        }
        Ok(track)
    }

    /// Reads an utterance's audio (`channel` counts from 0).
    pub fn load_audio(&self, u: &Utterance, channel: usize) -> Result<Signal, CorpusError> {
        Ok(audio::read_wav(&u.audio_path, channel)?)
    }

    /// Reads and checks an utterance's TextGrid (`None` without one): its
    /// labels must end within the audio (+ one face frame, for writers
    /// that round the end up to a frame).
    pub fn load_labels(&self, u: &Utterance) -> Result<Option<textgrid::TextGrid>, CorpusError> {
        let Some(path) = &u.labels_path else { return Ok(None) };
        let grid = textgrid::read(path)?;
        let audio_s = audio::wav::WavBlocks::open(&u.audio_path, 0)?.declared_secs();
        if let Some(audio_s) = audio_s {
            grid.check_within(audio_s, 1.0 / self.frame_rate_hz, path)?;
        }
        Ok(Some(grid))
    }
}

/// Makes a manifest error at a byte offset of the manifest.
type ManifestErr<'a> = dyn Fn(usize, String) -> CorpusError + 'a;

/// `[regions]`: each a non-empty list of names (`at` = where the table is).
fn manifest_regions(table: Option<&toml::Table>, at: usize, err: &ManifestErr) -> Result<Vec<Region>, CorpusError> {
    let mut regions = Vec::new();
    let empty = toml::Table::new();
    for (name, members) in table.unwrap_or(&empty) {
        let list = members.as_array().ok_or_else(|| err(at, format!("region `{name}` must be a list of names")))?;
        let mut names = Vec::new();
        for m in list {
            let s = m.as_str().ok_or_else(|| err(at, format!("region `{name}`: `{m}` is not a name")))?;
            names.push(s.to_string());
        }
        if names.is_empty() {
            return Err(err(at, format!("region `{name}` is empty")));
        }
        regions.push(Region { name: name.clone(), members: names });
    }
    Ok(regions)
}

/// The `[[utterance]]` entries: at least one, `split` on all or none,
/// plain unique ids, positive takes; `locate` finds each id's audio and
/// track files.
fn manifest_utterances(
    raw: &[Spanned<RawUtterance>],
    text: &str,
    locate: &mut dyn FnMut(&str) -> Result<(PathBuf, PathBuf), String>,
    err: &ManifestErr,
) -> Result<Vec<Utterance>, CorpusError> {
    if raw.is_empty() {
        return Err(err(0, "no [[utterance]] entries".into()));
    }
    let with_split = raw.iter().filter(|u| u.get_ref().split.is_some()).count();
    if with_split != 0 && with_split != raw.len() {
        let first_missing = raw.iter().find(|u| u.get_ref().split.is_none()).unwrap();
        return Err(err(
            first_missing.span().start,
            format!("`split` is given on {with_split} of {} utterances: give it on every utterance or on none", raw.len()),
        ));
    }
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut utterances = Vec::new();
    for su in raw {
        let u = su.get_ref();
        let id = u.id.get_ref().clone();
        let id_at = u.id.span().start;
        if !is_plain_id(&id) {
            return Err(err(id_at, format!("id `{id}` must be a plain file name (letters, digits, - _ + . @; no path)")));
        }
        if let Some(prev) = seen.insert(id.clone(), id_at) {
            return Err(err(id_at, format!("duplicate id `{id}` (first at line {})", line_of(text, prev))));
        }
        let take = *u.take.get_ref();
        if !(1..=u32::MAX as i64).contains(&take) {
            return Err(err(u.take.span().start, format!("take = {take} must be a positive integer")));
        }
        let split = u.split.as_ref().map(|s| manifest_role(s, err)).transpose()?;
        let (audio_path, track_path) = locate(&id).map_err(|msg| err(id_at, msg))?;
        let (speaker, sentence, text) = (u.speaker.clone(), u.sentence.clone(), u.text.clone());
        let labels_path = None;
        utterances.push(Utterance { id, speaker, sentence, take: take as u32, text, split, audio_path, track_path, labels_path });
    }
    Ok(utterances)
}

/// `split = "train"` or `"test"`.
fn manifest_role(s: &Spanned<String>, err: &ManifestErr) -> Result<Role, CorpusError> {
    match s.get_ref().as_str() {
        "train" => Ok(Role::Train),
        "test" => Ok(Role::Test),
        other => Err(err(s.span().start, format!("split = \"{other}\": expected \"train\" or \"test\""))),
    }
}

/// `missing_value`: a finite number or a list of them.
fn manifest_missing_values(v: &Spanned<toml::Value>, err: &ManifestErr) -> Result<Vec<f64>, CorpusError> {
    let at = v.span().start;
    let number = |x: &toml::Value| match x {
        toml::Value::Float(f) if f.is_finite() => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let list: Vec<&toml::Value> = match v.get_ref() {
        toml::Value::Array(a) => a.iter().collect(),
        other => vec![other],
    };
    let mut out = Vec::new();
    for x in list {
        out.push(number(x).ok_or_else(|| {
            err(at, format!("missing_value: `{x}` is not a finite number (give a number or a list of numbers)"))
        })?);
    }
    Ok(out)
}

/// `[markers]`: marker name -> anatomical site.
fn manifest_marker_sites(
    m: &Spanned<BTreeMap<String, String>>,
    err: &ManifestErr,
) -> Result<BTreeMap<String, crate::corpus::sites::Site>, CorpusError> {
    let mut marker_sites = BTreeMap::new();
    for (name, site) in m.get_ref() {
        let s = crate::corpus::sites::Site::parse(site).ok_or_else(|| {
            let all: Vec<&str> = crate::corpus::sites::Site::ALL.iter().map(|s| s.as_str()).collect();
            err(m.span().start, format!("[markers]: {name} = \"{site}\" is not a site (sites: {})", all.join(", ")))
        })?;
        marker_sites.insert(name.clone(), s);
    }
    Ok(marker_sites)
}

/// A TOML error as one line: "line L, column C: message".
fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let line = line_of(text, span.start);
            let col = span.start - text[..span.start.min(text.len())].rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
            format!("line {line}, column {col}: {msg}")
        }
        None => msg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MANIFEST: &str = "name = \"t\"\nframe_rate_hz = 100.0\nunits = \"mm\"\n[regions]\nlips = [\"UL\"]\n\
        [[utterance]]\nid = \"a1\"\nspeaker = \"S\"\nsentence = \"s1\"\ntake = 1\n\
        [[utterance]]\nid = \"a2\"\nspeaker = \"S\"\nsentence = \"s1\"\ntake = 2\n";

    #[test]
    fn manifest_text_parses_without_files() {
        let c = Corpus::from_manifest_str(MANIFEST, Path::new("/nowhere/c")).unwrap();
        assert_eq!(c.manifest_path, Path::new("/nowhere/c/corpus.toml"));
        assert_eq!(c.utterances.len(), 2);
        assert_eq!(c.utterances[1].audio_path, Path::new("/nowhere/c/audio/a2.wav"));
        assert_eq!(c.utterances[1].track_path, Path::new("/nowhere/c/tracks/a2.csv"));
        assert_eq!(c.regions, vec![Region { name: "lips".into(), members: vec!["UL".into()] }]);
        assert_eq!(c.split(HoldOut::Largest), vec![Role::Train, Role::Test]);
        let e = Corpus::from_manifest_str(&MANIFEST.replace("take = 2", "take = 0"), Path::new("/nowhere/c")).unwrap_err();
        assert!(matches!(e, CorpusError::Manifest { line: 15, .. }), "{e}");
        assert!(e.to_string().starts_with("/nowhere/c/corpus.toml, line 15: take = 0"), "{e}");
    }

    /// The steps of `parse_manifest` on values parsed from TOML snippets;
    /// their errors carry the byte offset they were given.
    fn at_offset(offset: usize, msg: String) -> CorpusError {
        CorpusError::Manifest { path: "m.toml".into(), line: offset, msg }
    }

    #[test]
    fn manifest_steps_alone() {
        #[derive(Deserialize)]
        struct V {
            v: Spanned<toml::Value>,
        }
        let value = |s: &str| toml::from_str::<V>(&format!("v = {s}")).unwrap().v;
        assert_eq!(manifest_missing_values(&value("-999"), &at_offset).unwrap(), [-999.0]);
        assert_eq!(manifest_missing_values(&value("[0, 1.5]"), &at_offset).unwrap(), [0.0, 1.5]);
        let e = manifest_missing_values(&value("[1, \"x\"]"), &at_offset).unwrap_err();
        assert!(matches!(e, CorpusError::Manifest { line: 4, .. }), "{e}");
        let table: toml::Table = toml::from_str("lips = [\"UL\", \"LL\"]\njaw = []").unwrap();
        let e = manifest_regions(Some(&table), 7, &at_offset).unwrap_err();
        assert!(matches!(e, CorpusError::Manifest { line: 7, ref msg, .. } if msg == "region `jaw` is empty"), "{e}");
        let table: toml::Table = toml::from_str("lips = [\"UL\", \"LL\"]").unwrap();
        let r = manifest_regions(Some(&table), 0, &at_offset).unwrap();
        assert_eq!(r, vec![Region { name: "lips".into(), members: vec!["UL".into(), "LL".into()] }]);
        assert!(manifest_regions(None, 0, &at_offset).unwrap().is_empty());
        let role = |s: &str| manifest_role(&Spanned::new(0..1, s.to_string()), &at_offset);
        assert_eq!((role("train").unwrap(), role("test").unwrap()), (Role::Train, Role::Test));
        assert!(role("Train").is_err());
    }

    #[test]
    fn non_utf8_manifest_is_a_toml_error_with_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let mut bytes = MANIFEST.as_bytes().to_vec();
        bytes.splice(8..8, [0xE9]); // Latin-1 "é" inside the name on line 1
        std::fs::write(dir.path().join("corpus.toml"), &bytes).unwrap();
        let e = Corpus::open(dir.path()).unwrap_err();
        assert!(matches!(e, CorpusError::Toml { .. }), "{e:?}");
        assert!(e.to_string().ends_with("corpus.toml: line 1: not UTF-8 text (byte 9 is 0xe9)"), "{e}");
    }
}
