//! The marker rig: ties each marker of a corpus or model (its face-vector
//! columns `NAME_x, NAME_y, NAME_z`, in corpus units and axes) to a site on
//! the skin of a face mesh, and maps marker space to mesh space.
//!
//! # Frames and the transform
//!
//! Marker space is the corpus's: its units (usually mm) and axes. Mesh space
//! is metres, +Y up, the face looking along +Z (see [`crate::mesh`]). The rig
//! stores one similarity, [`Rig::mesh_from_markers`] (rotation, uniform
//! scale, translation), fitted when the rig is built. Each marker keeps its
//! **neutral position** in marker space (the mean over given frames, or a
//! given neutral frame: see [`MarkerLayout::mean_frame`] and
//! [`MarkerLayout::frame`]); a frame's displacement of marker `j` in mesh
//! space is `s R (x_j - neutral_j)`, and its drawn position is the mesh site
//! plus that displacement, which is exactly where the deformed mesh
//! ([`crate::animate::deform`]) puts the site.
//!
//! # How markers find their sites ([`RigMode`])
//!
//! * **Landmarks**: each marker is matched by name to a `[[marker]]` (then a
//!   `[[landmark]]`) of a landmarks file; the transform is the
//!   Umeyama/Procrustes similarity of the neutral markers onto those sites.
//!   A marker the file lacks is an error; sites the tracks lack are unused.
//! * **Partial names**: when at least 3 (non-collinear) markers match, the
//!   similarity is fitted on them; they keep their named sites and the
//!   others are moved by the transform and snapped to the nearest skin vertex.
//! * **Cloud** (no names at all): the marker axes are taken as the mesh's
//!   (x to the subject's left, y up, z forward) unless
//!   [`RigOptions::mesh_from_marker_axes`] says otherwise; the scale comes
//!   from the units (mm, cm, m) or, without units, from the cloud's size
//!   (the unit that makes its RMS radius nearest 30 mm). The translation is
//!   found by translation-only ICP against the skin vertices visible from the
//!   front (a 2 mm z-buffer), started from the corpus origin as it is and
//!   from the cloud placed on the facial midline at 10 mm steps of height
//!   with its front-most marker on the surface; the start with the smallest
//!   RMS closest-point distance wins (the corpus origin when it is within
//!   0.5 mm of the best). Then every marker is snapped to the nearest skin
//!   vertex. Names are always the better way; this is a last resort, and
//!   it refuses fewer than 3 markers (their rotation is undetermined).
//! * **Sites** ([`RigMethod::Sites`], in mode `Auto`): when the corpus gives
//!   its `orientation` or some marker's name resolves to an anatomical site
//!   ([`crate::corpus::sites`]: the corpus's `[markers]`, landmark aliases, the
//!   alias table), skin markers sit on their site's landmark and the
//!   transform is: the orientation with the units' scale and a fitted
//!   translation; else Umeyama's proper rotation on 3+ lip/cheek/nose
//!   anchors with the units' scale; else, with 2 anchors, an anatomical frame
//!   (the tongue and jaw sensors lie behind the lips). Chin and jaw sites
//!   drive the skin but do not anchor the fit (EMA's `JAW` is on the lower
//!   incisors). Anchors more than [`MAX_RMS_M`] RMS from their sites, too
//!   few anchors, or tongue sensors landing in front of the lips: refused,
//!   naming the markers. Intraoral and reference sensors are kept in
//!   [`Rig::off_skin`] and drive nothing; so are names with no site here.
//!
//! # Missing values
//!
//! A marker with any non-finite coordinate in a frame takes its **last good
//! position** (kept in a [`RigState`]; before any good frame, its neutral
//! position, i.e. no displacement). Every such fill is counted in the state
//! so that the caller can report it.

pub mod file;
pub mod opening;

use std::collections::HashMap;
use std::path::PathBuf;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::weld_representatives;
use crate::mesh::CpuMesh;
use crate::mesh::io::landmarks::{Landmarks, unit_scale};
use crate::corpus::sites::{Site, SiteKind};
use crate::corpus::Track;
use crate::corpus::tracks::group_sources;
use crate::model::FaceModel;
use crate::geometry::nearest::KdTree;

/// Errors of the rig; each names the marker, the file or the argument.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// A problem with one marker (unknown name, no site, bad neutral position).
    #[error("marker `{name}`: {msg}")]
    Marker { name: String, msg: String },
    /// A landmarks file that does not fit the mesh or the markers.
    #[error("{path}: {msg}")]
    Landmarks { path: PathBuf, msg: String },
    /// A mesh the rig cannot use (empty, no skin primitive, invalid arrays).
    #[error("mesh: {0}")]
    Mesh(String),
    /// Bad arguments: lengths that do not match, a transform that is not a rotation.
    #[error("{0}")]
    Usage(String),
    /// The corpus's rig file does not fit (see [`crate::animate::rig::file`]).
    #[error(transparent)]
    RigFile(#[from] file::RigFileError),
}

/// A similarity transform `p -> scale * R p + t` (serde-serialisable).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Similarity {
    /// Rotation matrix, row-major (det +1).
    pub rotation: [[f64; 3]; 3],
    /// Uniform scale (e.g. metres per marker unit).
    pub scale: f64,
    /// Translation, in the output frame (metres for `mesh_from_markers`).
    pub translation: [f64; 3],
}

impl Similarity {
    /// The identity.
    pub fn identity() -> Similarity {
        Similarity { rotation: IDENTITY, scale: 1.0, translation: [0.0; 3] }
    }

    /// `scale * R p + t`.
    pub fn apply_point(&self, p: [f64; 3]) -> [f64; 3] {
        let v = self.apply_vector(p);
        [v[0] + self.translation[0], v[1] + self.translation[1], v[2] + self.translation[2]]
    }

    /// `scale * R v` (a displacement: no translation).
    pub fn apply_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|i| self.scale * (r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2]))
    }

    /// The inverse transform (`None` when the scale is 0 or not finite).
    pub fn inverse(&self) -> Option<Similarity> {
        if !(self.scale.is_finite() && self.scale != 0.0) {
            return None;
        }
        let r = &self.rotation;
        let rt = [0, 1, 2].map(|i| [r[0][i], r[1][i], r[2][i]]);
        let inv = Similarity { rotation: rt, scale: 1.0 / self.scale, translation: [0.0; 3] };
        let t = inv.apply_vector(self.translation);
        Some(Similarity { translation: [-t[0], -t[1], -t[2]], ..inv })
    }

    /// The rotation's angle in degrees (0 for the identity).
    pub fn rotation_angle_deg(&self) -> f64 {
        let r = &self.rotation;
        let c = ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
        c.acos().to_degrees()
    }
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The `z` "column" of a 2D midsagittal marker (`NAME_x, NAME_y` only, as in
/// MOCHA-TIMIT): it reads 0, so the marker lies in the plane z = 0 of marker
/// space, which the rig puts on the face's midline (see [`MarkerLayout::is_midsagittal`]).
pub const MIDLINE: usize = usize::MAX;

/// A marker's position in a frame row, from its `x, y, z` columns (marker
/// units; [`MIDLINE`] reads 0).
pub fn marker_xyz(c: &[usize; 3], row: &[f64]) -> [f64; 3] {
    c.map(|i| if i == MIDLINE { 0.0 } else { row[i] })
}

/// `(name, [x, y, z])` of the markers among `sources`: the 3D ones when
/// there are any (a stray `A_x, A_y` pair beside 3D markers is left a pair
/// of channels), else the 2D `_x, _y` ones with `z` = [`MIDLINE`].
fn marker_columns<'a>(sources: impl Iterator<Item = (&'a str, &'a [usize])> + Clone) -> (Vec<String>, Vec<[usize; 3]>) {
    let want = if sources.clone().any(|(_, c)| c.len() == 3) { 3 } else { 2 };
    sources
        .filter(|(_, c)| c.len() == want)
        .map(|(n, c)| (n.to_string(), [c[0], c[1], if want == 3 { c[2] } else { MIDLINE }]))
        .unzip()
}

/// Where the markers are in a face vector: names and `x, y, z` column
/// indices, the row width, and the marker units.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerLayout {
    /// Marker names (`upper_lip_center`, `UL`, ...).
    pub names: Vec<String>,
    /// Column indices of `NAME_x, NAME_y, NAME_z` in a row.
    pub columns: Vec<[usize; 3]>,
    /// Values per row (markers and any scalar channels).
    pub width: usize,
    /// Metres per marker unit, when the units are known (mm: 0.001).
    pub metres_per_unit: Option<f64>,
}

impl MarkerLayout {
    /// A layout from its parts; checks lengths and column ranges. `units` is
    /// `m`, `cm` or `mm` (anything else: unknown, see [`RigMode::Cloud`]).
    pub fn new(names: Vec<String>, columns: Vec<[usize; 3]>, width: usize, units: Option<&str>) -> Result<MarkerLayout, RigError> {
        if names.len() != columns.len() {
            return Err(RigError::Usage(format!("{} marker names for {} column triples", names.len(), columns.len())));
        }
        if names.is_empty() {
            return Err(RigError::Usage("no markers (a rig needs at least one `NAME_x, NAME_y, NAME_z` triple)".into()));
        }
        for (n, c) in names.iter().zip(&columns) {
            if let Some(&bad) = c.iter().find(|&&c| c >= width && c != MIDLINE) {
                return Err(RigError::Marker { name: n.clone(), msg: format!("column {bad} is out of range (rows have {width} values)") });
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(d) = names.iter().find(|n| !seen.insert(n.as_str())) {
            return Err(RigError::Marker { name: d.clone(), msg: "appears twice in the layout".into() });
        }
        Ok(MarkerLayout { names, columns, width, metres_per_unit: units.and_then(unit_scale) })
    }

    /// The markers of face-vector column names (`NAME_x, NAME_y, NAME_z`
    /// triples, as the tracks CSV groups them, or only `NAME_x, NAME_y`
    /// pairs for midsagittal data); scalar channels are skipped.
    pub fn from_columns(columns: &[String], units: Option<&str>) -> Result<MarkerLayout, RigError> {
        let sources = group_sources(columns);
        let (names, cols) = marker_columns(sources.iter().map(|s| (s.name.as_str(), s.columns.as_slice())));
        Self::new(names, cols, columns.len(), units)
    }

    /// The markers of a track (its rows are frames; `units` from the corpus manifest).
    pub fn from_track(track: &Track, units: Option<&str>) -> Result<MarkerLayout, RigError> {
        let (names, cols) = marker_columns(track.sources.iter().map(|s| (s.name.as_str(), s.columns.as_slice())));
        Self::new(names, cols, track.width(), units)
    }

    /// The markers of a model's face vector (rows of its estimates), in the
    /// model's units. A 2-column source is a midsagittal marker only when
    /// its columns are its `_x` and `_y` (a 3D marker whose constant `z` the
    /// training dropped is left out).
    pub fn from_model(model: &FaceModel) -> Result<MarkerLayout, RigError> {
        let xy = |s: &&crate::model::SourceInfo| {
            s.columns.len() != 2
                || (model.meta.columns.get(s.columns[0]) == Some(&format!("{}_x", s.name))
                    && model.meta.columns.get(s.columns[1]) == Some(&format!("{}_y", s.name)))
        };
        let (names, cols) = marker_columns(model.meta.sources.iter().filter(xy).map(|s| (s.name.as_str(), s.columns.as_slice())));
        Self::new(names, cols, model.meta.columns.len(), Some(&model.meta.units))
    }

    /// True when every marker is 2D (x, y in the midsagittal plane).
    pub fn is_midsagittal(&self) -> bool {
        !self.columns.is_empty() && self.columns.iter().all(|c| c[2] == MIDLINE)
    }

    /// Number of markers.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when there are no markers.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The marker positions of one row (marker units; NaN kept).
    pub fn frame(&self, row: &[f64]) -> Result<Vec<[f64; 3]>, RigError> {
        self.check_row(row)?;
        Ok(self.columns.iter().map(|c| marker_xyz(c, row)).collect())
    }

    /// The mean position of each marker over `rows` (frames × width,
    /// row-major), counting only frames where the marker is finite. A marker
    /// that is never finite is an error naming it.
    pub fn mean_frame(&self, rows: &[f64]) -> Result<Vec<[f64; 3]>, RigError> {
        if self.width == 0 || rows.len() % self.width != 0 || rows.is_empty() {
            return Err(RigError::Usage(format!("{} values are not a whole number of frames of {} values", rows.len(), self.width)));
        }
        let mut out = Vec::with_capacity(self.len());
        for (name, c) in self.names.iter().zip(&self.columns) {
            let mut sum = [0.0f64; 3];
            let mut n = 0usize;
            for row in rows.chunks_exact(self.width) {
                let p = marker_xyz(c, row);
                if p.iter().all(|v| v.is_finite()) {
                    for k in 0..3 {
                        sum[k] += p[k];
                    }
                    n += 1;
                }
            }
            if n == 0 {
                return Err(RigError::Marker { name: name.clone(), msg: "has no finite position in any frame".into() });
            }
            out.push(sum.map(|s| s / n as f64));
        }
        Ok(out)
    }

    /// This layout without the markers that have no finite position in any
    /// of `rows` (frames × width; e.g. a sensor absent from a take, all-NaN
    /// columns), and the names left out. An error only when no marker is left.
    pub fn without_absent(&self, rows: &[f64]) -> Result<(MarkerLayout, Vec<String>), RigError> {
        if self.width == 0 || rows.len() % self.width != 0 {
            return Err(RigError::Usage(format!("{} values are not a whole number of frames of {} values", rows.len(), self.width)));
        }
        let seen = |c: &[usize; 3]| rows.chunks_exact(self.width).any(|r| marker_xyz(c, r).iter().all(|v| v.is_finite()));
        let (mut names, mut columns, mut absent) = (Vec::new(), Vec::new(), Vec::new());
        for (n, c) in self.names.iter().zip(&self.columns) {
            if seen(c) {
                names.push(n.clone());
                columns.push(*c);
            } else {
                absent.push(n.clone());
            }
        }
        if names.is_empty() {
            return Err(RigError::Usage(format!("no marker has a finite position in any frame ({})", absent.join(", "))));
        }
        Ok((MarkerLayout { names, columns, width: self.width, metres_per_unit: self.metres_per_unit }, absent))
    }

    /// The model's mean face vector (its PCA mean) as a neutral frame.
    pub fn model_mean(&self, model: &FaceModel) -> Result<Vec<[f64; 3]>, RigError> {
        self.frame(&model.pca.mean)
    }

    fn check_row(&self, row: &[f64]) -> Result<(), RigError> {
        if row.len() != self.width {
            return Err(RigError::Usage(format!("a frame has {} values, the markers' rows have {}", row.len(), self.width)));
        }
        Ok(())
    }
}

/// A speaker's markers and measured neutral (the mean frame over all of
/// the speaker's takes), for rigging a corpus on a face.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeakerNeutral {
    pub speaker: String,
    /// The markers seen (finite) in at least one frame of the speaker's takes.
    pub layout: MarkerLayout,
    /// One per `layout` marker, in corpus units and axes.
    pub neutral: Vec<[f64; 3]>,
    /// Markers of the tracks with no finite value in any of the speaker's takes.
    pub absent: Vec<String>,
    /// The track columns (every take of the speaker has these).
    pub columns: Vec<String>,
}

impl SpeakerNeutral {
    /// The neutral of `speaker` (default: the corpus's first speaker).
    pub fn of_corpus(corpus: &crate::corpus::Corpus, speaker: Option<&str>) -> Result<SpeakerNeutral, Box<dyn std::error::Error + Send + Sync>> {
        let speakers = corpus.speakers();
        let speaker = match speaker {
            Some(s) if speakers.iter().any(|x| x == s) => s.to_string(),
            Some(s) => return Err(format!("no speaker `{s}` in {} (it has: {})", corpus.root.display(), speakers.join(", ")).into()),
            None => speakers.first().cloned().ok_or("the corpus has no utterances")?,
        };
        let mut columns: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        for u in corpus.utterances.iter().filter(|u| u.speaker == speaker) {
            let t = corpus.load_track(u)?;
            match &columns {
                None => columns = Some(t.columns.clone()),
                Some(c) if *c != t.columns => {
                    return Err(format!("{}: its columns differ from the speaker's first take", t.path.display()).into());
                }
                Some(_) => {}
            }
            rows.extend_from_slice(&t.data);
        }
        let columns = columns.ok_or("the speaker has no takes")?;
        let full = MarkerLayout::from_columns(&columns, Some(&corpus.units))?;
        let (layout, absent) = full.without_absent(&rows)?;
        let neutral = layout.mean_frame(&rows)?;
        Ok(SpeakerNeutral { speaker, layout, neutral, absent, columns })
    }
}

impl RigOptions {
    /// The default options with a corpus's `orientation` and `[markers]`.
    pub fn for_corpus(corpus: &crate::corpus::Corpus) -> RigOptions {
        RigOptions {
            orientation: corpus.orientation,
            marker_sites: corpus.marker_sites.clone(),
            corpus_root: Some(corpus.root.clone()),
            ..Default::default()
        }
    }
}

/// One marker of a rig report (`talkface rig --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportMarker {
    pub name: String,
    /// The anatomical site, or the landmarks-file name for an exact-named marker.
    pub site: Option<String>,
    /// Where the marker sits on (or in) the mesh at the neutral, mesh units (m).
    pub mesh_position: [f64; 3],
    pub intraoral: bool,
    /// Distance (m) from the fitted transform of the measured neutral to the
    /// site's landmark: the placement's residual for this marker.
    pub distance_to_site: Option<f64>,
    /// `skin`, `intraoral`, `reference` or `unplaced`.
    pub placement: String,
}

impl Rig {
    /// Every layout marker of the rig, on the skin or off it, as report rows.
    pub fn report(&self, landmarks: Option<&Landmarks>) -> Vec<ReportMarker> {
        let file_name = |v: usize| {
            landmarks.and_then(|lm| {
                lm.markers.iter().find(|m| m.vertex == v && m.primitive == self.skin_primitive).map(|m| m.name.clone()).or_else(|| {
                    lm.landmarks.iter().find(|m| m.vertex == v && m.primitive == self.skin_primitive).map(|m| m.name.clone())
                })
            })
        };
        let mut out: Vec<ReportMarker> = self
            .markers
            .iter()
            .map(|m| ReportMarker {
                name: m.name.clone(),
                site: m.site.map(|s| s.as_str().to_string()).or_else(|| if m.named_site { file_name(m.vertex) } else { None }),
                mesh_position: m.site_m.map(f64::from),
                intraoral: false,
                distance_to_site: Some(m.residual_m),
                placement: "skin".into(),
            })
            .collect();
        out.extend(self.off_skin.iter().map(|m| ReportMarker {
            name: m.name.clone(),
            site: m.site.map(|s| s.as_str().to_string()),
            mesh_position: m.position_m,
            intraoral: m.kind == OffSkinKind::Intraoral,
            distance_to_site: m.distance_to_site_m,
            placement: match m.kind {
                OffSkinKind::Intraoral => "intraoral",
                OffSkinKind::Reference => "reference",
                OffSkinKind::Unplaced => "unplaced",
            }
            .into(),
        }));
        out
    }
}

/// How markers are placed on the mesh (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RigMode {
    /// Landmarks when every marker has a named site in a file that fits the
    /// mesh, else partial names when 3 or more match, else the cloud alignment.
    #[default]
    Auto,
    /// Every marker must have a named site in the landmarks file.
    Landmarks,
    /// Fit the similarity on the markers whose names match, then snap every
    /// marker (named or not) to the nearest skin vertex.
    Align,
    /// Ignore names: align the marker cloud to the face and snap.
    Cloud,
}

/// Options of [`Rig::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct RigOptions {
    pub mode: RigMode,
    /// Rig only these markers (default: every marker of the layout).
    pub markers: Option<Vec<String>>,
    /// The skin primitive (default: the landmarks file's `meta.primitive`,
    /// else the primitive named `skin`, else the one with most vertices).
    pub skin_primitive: Option<usize>,
    /// Rotation from marker axes to mesh axes assumed by the cloud alignment
    /// (row-major; default identity: marker x to the subject's left, y up, z forward).
    pub mesh_from_marker_axes: [[f64; 3]; 3],
    /// A named site whose vertex lies farther than this from the file's
    /// `position` means the file is for another mesh (default 1 mm).
    pub site_tolerance_m: f32,
    /// The corpus's `orientation` (FORMAT.md v1.1) as corpus-to-mesh axes:
    /// when given, the placement uses it as the rotation (see [`RigMethod::Sites`]).
    pub orientation: Option<[[f64; 3]; 3]>,
    /// The corpus's `[markers]` table (marker name -> site); it overrides
    /// the alias table of [`crate::corpus::sites`].
    pub marker_sites: std::collections::BTreeMap<String, Site>,
    /// The largest RMS distance (metres) of the anchor markers from their
    /// sites that a site placement accepts (default 5 mm).
    pub max_rms_m: f64,
    /// The corpus folder, whose `rig/` holds its rig files (set by [`RigOptions::for_corpus`]).
    pub corpus_root: Option<PathBuf>,
    /// The placement read from the corpus's rig file for this mesh
    /// ([`RigOptions::with_rig_file`]): its markers override the automatic placement.
    pub rig_file: Option<file::RigFile>,
}

impl Default for RigOptions {
    fn default() -> Self {
        RigOptions {
            mode: RigMode::Auto,
            markers: None,
            skin_primitive: None,
            mesh_from_marker_axes: IDENTITY,
            site_tolerance_m: 0.001,
            orientation: None,
            marker_sites: Default::default(),
            max_rms_m: MAX_RMS_M,
            corpus_root: None,
            rig_file: None,
        }
    }
}

/// How a rig was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "lowercase")]
pub enum RigMethod {
    /// Every marker on its named site of this landmarks file.
    Landmarks { path: PathBuf },
    /// The similarity fitted on `matched` named markers; the others snapped.
    Procrustes { path: PathBuf, matched: Vec<String> },
    /// The marker cloud aligned to the face without names; all snapped.
    Cloud,
    /// Markers tied to anatomical sites (by the corpus's `[markers]`, the
    /// alias table or exact names); the transform is `fit` on the `anchors`
    /// (see [`Rig::new`]): `orientation` (the corpus's axes, scale from the
    /// units, translation fitted), `umeyama` (3 or more anchors) or
    /// `anatomical` (2 anchors and the intraoral/jaw sensors behind them).
    Sites { path: PathBuf, fit: String, anchors: Vec<String>, rms_m: f64 },
    /// The automatic placement, then the `markers` of the corpus's rig file
    /// at `path` put where it says ([`crate::animate::rig::file`]).
    RigFile { path: PathBuf, markers: Vec<String>, automatic: Box<RigMethod> },
}

/// The default bound on the anchors' RMS distance from their sites after
/// the fit: 10 mm. It is there to catch wrong axes, units or names (swapped
/// lip corners are ~25 mm off each); a speaker's lips are not the mesh's, and
/// vtl-synth's lip model (a mouth 28 mm wide, the faces' 51 mm) fits the
/// ICT face at 8.6 mm RMS with the scale of its units (see the README).
pub const MAX_RMS_M: f64 = 0.010;

/// Why a marker is not on the skin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OffSkinKind {
    /// A tongue or incisor sensor: inside the mouth, never drives the skin.
    Intraoral,
    /// A head reference sensor (nose, forehead, mastoid): not face motion.
    Reference,
    /// No site of this mesh: left off the face (see the rig's notes).
    Unplaced,
}

/// A marker of the layout that the rig does not put on the skin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OffSkinMarker {
    pub name: String,
    pub columns: [usize; 3],
    pub site: Option<Site>,
    pub kind: OffSkinKind,
    /// The neutral position in marker space.
    pub neutral: [f64; 3],
    /// `mesh_from_markers(neutral)`, in metres.
    pub position_m: [f64; 3],
    /// Distance from `position_m` to the site's landmark, when the mesh has one.
    pub distance_to_site_m: Option<f64>,
}

/// One rigged marker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigMarker {
    pub name: String,
    /// Its `x, y, z` columns in a frame row.
    pub columns: [usize; 3],
    /// Its site: a vertex of the skin primitive ([`Rig::skin_primitive`]).
    pub vertex: usize,
    /// The site's neutral position in mesh space (metres).
    pub site_m: [f32; 3],
    /// The neutral position in marker space (corpus units and axes).
    pub neutral: [f64; 3],
    /// Distance from `mesh_from_markers(neutral)` to the site (metres): the fit's residual.
    pub residual_m: f64,
    /// True when the site came from a landmarks file by name, false when snapped.
    pub named_site: bool,
    /// The anatomical site, when the marker was tied to one (see [`crate::corpus::sites`]).
    #[serde(default)]
    pub site: Option<Site>,
}

impl RigMarker {
    /// Whether this marker stands for the mandible (the jaw rules of the
    /// deformation and of the opening search): its site when it has one
    /// (`chin`, `jaw_left`, `jaw_right`), else a name containing `chin` or
    /// `jaw` (any case). The one place this test is written.
    pub fn is_jaw(&self) -> bool {
        self.site.map_or_else(|| is_jaw_name(&self.name), Site::is_jaw)
    }
}

/// A marker name that stands for the jaw: it contains `chin` or `jaw`, any case.
pub fn is_jaw_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("chin") || n.contains("jaw")
}

/// Markers tied to mesh sites, with the marker-to-mesh transform.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    pub method: RigMethod,
    /// Marker space (corpus units and axes) to mesh space (metres, +Y up, +Z forward).
    pub mesh_from_markers: Similarity,
    /// The primitive every site lies on.
    pub skin_primitive: usize,
    /// Values per frame row.
    pub width: usize,
    pub markers: Vec<RigMarker>,
    /// What the builder decided on the way (a landmarks file ignored, ...).
    pub notes: Vec<String>,
    /// Layout markers not on the skin (intraoral, head references, unplaced):
    /// they drive nothing.
    #[serde(default)]
    pub off_skin: Vec<OffSkinMarker>,
}

/// Per-stream state of [`Rig`] queries: the last good position of each
/// marker (the NaN fallback) and how often it was used.
#[derive(Debug, Clone, PartialEq)]
pub struct RigState {
    last_good: Vec<[f64; 3]>,
    filled: Vec<u64>,
    frames: u64,
}

impl RigState {
    /// A fresh state: the fallback of every marker is its neutral position.
    pub fn new(rig: &Rig) -> RigState {
        RigState { last_good: rig.markers.iter().map(|m| m.neutral).collect(), filled: vec![0; rig.len()], frames: 0 }
    }
    /// Marker-frames filled with a last good (or neutral) position so far.
    pub fn filled_total(&self) -> u64 {
        self.filled.iter().sum()
    }
    /// Per rig marker: frames filled so far.
    pub fn filled_per_marker(&self) -> &[u64] {
        &self.filled
    }
    /// Frames resolved so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }
}

impl Rig {
    /// Ties `layout`'s markers, whose neutral positions are `neutral` (one per
    /// layout marker, marker units), to `mesh`, using `landmarks` when given
    /// (see [`RigMode`] for how), then the rig file of `opts` when it has one.
    pub fn new(
        layout: &MarkerLayout,
        neutral: &[[f64; 3]],
        mesh: &CpuMesh,
        landmarks: Option<&Landmarks>,
        opts: &RigOptions,
    ) -> Result<Rig, RigError> {
        let rig = Self::automatic(layout, neutral, mesh, landmarks, opts)?;
        match &opts.rig_file {
            Some(file) => Ok(file.apply(rig, mesh)?),
            None => Ok(rig),
        }
    }

    /// [`Rig::new`] without the rig file.
    fn automatic(
        layout: &MarkerLayout,
        neutral: &[[f64; 3]],
        mesh: &CpuMesh,
        landmarks: Option<&Landmarks>,
        opts: &RigOptions,
    ) -> Result<Rig, RigError> {
        check_rig_inputs(layout, neutral, mesh, opts)?;
        let picked = picked_markers(layout, neutral, opts)?;
        let mut notes = Vec::new();
        let skin = pick_skin(mesh, landmarks, opts)?;
        let skin_pos = &mesh.primitives[skin].positions_m;
        // Named sites from the landmarks file (when it fits this mesh).
        let (named, file_fits) = file_sites(landmarks, mesh, skin, &picked, layout, opts, &mut notes)?;
        // Anatomical sites (corpus [markers], landmark aliases, the alias table).
        if let Some(lm) = landmarks.filter(|_| file_fits && matches!(opts.mode, RigMode::Auto | RigMode::Align)) {
            let site_of_marker: Vec<Option<Site>> = picked
                .iter()
                .zip(&named)
                .map(|(&i, nm)| if nm.is_some() { None } else { resolve_site(&layout.names[i], lm, opts) })
                .collect();
            if opts.orientation.is_some() || site_of_marker.iter().any(Option::is_some) {
                return place_by_sites(layout, neutral, mesh, lm, skin, &picked, &named, &site_of_marker, opts, notes);
            }
        }
        if opts.mode == RigMode::Landmarks {
            require_all_named(landmarks, &named, &picked, layout)?;
        }
        let src: Vec<[f64; 3]> = picked.iter().map(|&i| neutral[i]).collect();
        let (method, transform, snap_all) = name_or_cloud_fit(layout, &src, mesh, skin, landmarks, &picked, &named, file_fits, opts, &mut notes)?;
        // Sites: named ones kept (unless snapping all), the others snapped.
        let reps = weld_representatives(skin_pos);
        let tree = KdTree::new(skin_pos, (0..skin_pos.len() as u32).filter(|&v| reps[v as usize] == v as usize));
        let mut markers = Vec::with_capacity(picked.len());
        for (k, &i) in picked.iter().enumerate() {
            let moved = transform.apply_point(src[k]);
            let (vertex, named_site) = match named[k] {
                Some(v) if !snap_all => (v, true),
                _ => {
                    let q = moved.map(|x| x as f32);
                    let (v, _) = tree.nearest(q).ok_or_else(|| RigError::Mesh("the skin primitive has no vertices".into()))?;
                    (v as usize, false)
                }
            };
            let site = skin_pos[vertex].map(f64::from);
            let residual_m = ((moved[0] - site[0]).powi(2) + (moved[1] - site[1]).powi(2) + (moved[2] - site[2]).powi(2)).sqrt();
            let (name, columns) = (layout.names[i].clone(), layout.columns[i]);
            markers.push(RigMarker { name, columns, vertex, site_m: skin_pos[vertex], neutral: src[k], residual_m, named_site, site: None });
        }
        one_marker_per_vertex(&markers, &reps, skin)?;
        Ok(Rig { method, mesh_from_markers: transform, skin_primitive: skin, width: layout.width, markers, notes, off_skin: Vec::new() })
    }

    /// [`Rig::new`] in mode [`RigMode::Landmarks`]: every marker on its named site.
    pub fn from_landmarks(layout: &MarkerLayout, neutral: &[[f64; 3]], mesh: &CpuMesh, landmarks: &Landmarks) -> Result<Rig, RigError> {
        Self::new(layout, neutral, mesh, Some(landmarks), &RigOptions { mode: RigMode::Landmarks, ..Default::default() })
    }

    /// Number of rigged markers.
    pub fn len(&self) -> usize {
        self.markers.len()
    }

    /// True when no marker is rigged (never for a rig from [`Rig::new`]).
    pub fn is_empty(&self) -> bool {
        self.markers.is_empty()
    }

    /// A rigged marker's index by name.
    pub fn marker_index(&self, name: &str) -> Option<usize> {
        self.markers.iter().position(|m| m.name == name)
    }

    /// The sites' neutral positions (metres), one per rig marker.
    pub fn sites_m(&self) -> Vec<[f32; 3]> {
        self.markers.iter().map(|m| m.site_m).collect()
    }

    /// Mesh-space displacement of each rig marker from its neutral position
    /// in one frame row (see the module documentation for missing values).
    pub fn displacements_m(&self, frame: &[f64], state: &mut RigState) -> Result<Vec<[f32; 3]>, RigError> {
        let mut out = vec![[0.0; 3]; self.len()];
        self.displacements_m_into(frame, state, &mut out)?;
        Ok(out)
    }

    /// [`Rig::displacements_m`] into a caller buffer (one entry per rig marker).
    pub fn displacements_m_into(&self, frame: &[f64], state: &mut RigState, out: &mut [[f32; 3]]) -> Result<(), RigError> {
        self.pose_m_into(frame, state, Some(out), None)
    }

    /// Mesh-space positions of the rig markers in one frame (for drawing):
    /// each site plus its displacement, i.e. on the deformed mesh.
    pub fn markers_m(&self, frame: &[f64], state: &mut RigState) -> Result<Vec<[f32; 3]>, RigError> {
        let mut out = vec![[0.0; 3]; self.len()];
        self.markers_m_into(frame, state, &mut out)?;
        Ok(out)
    }

    /// [`Rig::markers_m`] into a caller buffer.
    pub fn markers_m_into(&self, frame: &[f64], state: &mut RigState, out: &mut [[f32; 3]]) -> Result<(), RigError> {
        self.pose_m_into(frame, state, None, Some(out))
    }

    /// Displacements and drawn positions of one frame at once (the NaN
    /// fallback is counted once); either output may be `None`.
    pub fn pose_m_into(
        &self,
        frame: &[f64],
        state: &mut RigState,
        displacements_m: Option<&mut [[f32; 3]]>,
        markers_m: Option<&mut [[f32; 3]]>,
    ) -> Result<(), RigError> {
        if frame.len() != self.width {
            return Err(RigError::Usage(format!("a frame has {} values, the rig's rows have {}", frame.len(), self.width)));
        }
        let n = self.len();
        if state.last_good.len() != n {
            return Err(RigError::Usage(format!("the rig state is for {} markers, the rig has {n}", state.last_good.len())));
        }
        for (what, len) in [("displacement", displacements_m.as_ref().map(|o| o.len())), ("marker", markers_m.as_ref().map(|o| o.len()))] {
            if let Some(len) = len.filter(|&l| l != n) {
                return Err(RigError::Usage(format!("{what} buffer has {len} entries for {n} rig markers")));
            }
        }
        let mut disp = displacements_m;
        let mut pos = markers_m;
        for (j, m) in self.markers.iter().enumerate() {
            let x = marker_xyz(&m.columns, frame);
            let x = if x.iter().all(|v| v.is_finite()) {
                state.last_good[j] = x;
                x
            } else {
                state.filled[j] += 1;
                state.last_good[j]
            };
            let d = self.mesh_from_markers.apply_vector([x[0] - m.neutral[0], x[1] - m.neutral[1], x[2] - m.neutral[2]]);
            let d = d.map(|v| v as f32);
            if let Some(o) = disp.as_deref_mut() {
                o[j] = d;
            }
            if let Some(o) = pos.as_deref_mut() {
                o[j] = [m.site_m[0] + d[0], m.site_m[1] + d[1], m.site_m[2] + d[2]];
            }
        }
        state.frames += 1;
        Ok(())
    }
}

fn check_rotation(r: &[[f64; 3]; 3]) -> Result<(), RigError> {
    let m = Matrix3::from_fn(|i, j| r[i][j]);
    let err = (m * m.transpose() - Matrix3::identity()).abs().max();
    if !(err < 1e-6 && (m.determinant() - 1.0).abs() < 1e-6) {
        return Err(RigError::Usage("mesh_from_marker_axes is not a rotation (orthonormal, det +1)".into()));
    }
    Ok(())
}

/// The skin primitive: the option, else the landmarks file's primitive,
/// else the one named `skin`, else the largest.
fn pick_skin(mesh: &CpuMesh, landmarks: Option<&Landmarks>, opts: &RigOptions) -> Result<usize, RigError> {
    let n = mesh.primitives.len();
    let skin = if let Some(s) = opts.skin_primitive {
        s
    } else if let Some(lm) = landmarks.filter(|l| l.primitive < n && opts.mode != RigMode::Cloud) {
        lm.primitive
    } else if let Some(i) = mesh.primitives.iter().position(|p| p.name.eq_ignore_ascii_case("skin")) {
        i
    } else {
        (0..n).max_by_key(|&i| mesh.primitives[i].vertex_count()).unwrap_or(0)
    };
    match mesh.primitives.get(skin) {
        None => Err(RigError::Mesh(format!("skin primitive {skin} does not exist ({n} primitives)"))),
        Some(p) if p.triangle_count() == 0 => Err(RigError::Mesh(format!("skin primitive {skin} ({}) has no triangles", p.name))),
        Some(_) => Ok(skin),
    }
}

/// Per picked marker, the skin vertex of its named site in `lm` (markers
/// first, then landmarks); errors when a named site does not fit the mesh.
fn named_sites(
    lm: &Landmarks,
    mesh: &CpuMesh,
    skin: usize,
    picked: &[usize],
    layout: &MarkerLayout,
    opts: &RigOptions,
) -> Result<Vec<Option<usize>>, RigError> {
    let tolerance_m = opts.site_tolerance_m;
    let err = |msg: String| RigError::Landmarks { path: lm.path.clone(), msg };
    let mut out = Vec::with_capacity(picked.len());
    for &i in picked {
        let name = &layout.names[i];
        // The file's own names, then its aliases (unless the corpus's [markers] names the marker).
        let aliased = |aliases: &[String]| !opts.marker_sites.contains_key(name) && aliases.iter().any(|a| a.eq_ignore_ascii_case(name));
        let site = lm
            .markers
            .iter()
            .find(|m| &m.name == name)
            .map(|m| (m.primitive, m.vertex, m.position_m))
            .or_else(|| lm.landmarks.iter().find(|m| &m.name == name).map(|m| (m.primitive, m.vertex, m.position_m)))
            .or_else(|| lm.markers.iter().find(|m| aliased(&m.aliases)).map(|m| (m.primitive, m.vertex, m.position_m)))
            .or_else(|| lm.landmarks.iter().find(|m| aliased(&m.aliases)).map(|m| (m.primitive, m.vertex, m.position_m)));
        let Some((prim, vertex, pos)) = site else {
            out.push(None);
            continue;
        };
        if prim != skin {
            return Err(err(format!("site `{name}` is on primitive {prim}, the rig's skin is primitive {skin}")));
        }
        let p = mesh.primitives[skin].positions_m.get(vertex).ok_or_else(|| {
            err(format!("site `{name}`: vertex {vertex} is out of range (primitive {skin} has {})", mesh.primitives[skin].vertex_count()))
        })?;
        let d = ((p[0] - pos[0]).powi(2) + (p[1] - pos[1]).powi(2) + (p[2] - pos[2]).powi(2)).sqrt();
        if d.is_nan() || d > tolerance_m {
            return Err(err(format!(
                "site `{name}`: vertex {vertex} is {:.2} mm from the file's position: the file is for another mesh",
                d * 1000.0
            )));
        }
        out.push(Some(vertex));
    }
    Ok(out)
}

/// A marker's site: the corpus's `[markers]` (exact name, then any case),
/// else the alias table.
fn resolve_site(name: &str, _lm: &Landmarks, opts: &RigOptions) -> Option<Site> {
    opts.marker_sites
        .get(name)
        .or_else(|| opts.marker_sites.iter().find(|(k, _)| k.eq_ignore_ascii_case(name)).map(|(_, s)| s))
        .copied()
        .or_else(|| crate::corpus::sites::alias(name))
}

/// The skin vertex (and the file's name) of `site` on this mesh: the first of
/// [`Site::landmark_names`] among the file's markers, then its landmarks,
/// on the skin primitive and within the tolerance of its position.
fn site_vertex(lm: &Landmarks, mesh: &CpuMesh, skin: usize, site: Site, tolerance_m: f32) -> Option<(usize, &'static str)> {
    let pos = &mesh.primitives[skin].positions_m;
    for &n in site.landmark_names() {
        let entry = lm
            .markers
            .iter()
            .find(|m| m.name == n)
            .map(|m| (m.primitive, m.vertex, m.position_m))
            .or_else(|| lm.landmarks.iter().find(|m| m.name == n).map(|m| (m.primitive, m.vertex, m.position_m)));
        if let Some((prim, v, p)) = entry {
            let ok = prim == skin
                && pos.get(v).is_some_and(|q| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt() <= tolerance_m);
            if ok {
                return Some((v, n));
            }
        }
    }
    None
}

/// The mesh's midline (mesh x, metres): the mean x of its midline sites
/// (lip centres, nose, chin) that the landmarks give, else the skin's centre.
fn midline_x_m(lm: &Landmarks, mesh: &CpuMesh, skin: usize, opts: &RigOptions) -> f64 {
    let pos = &mesh.primitives[skin].positions_m;
    let xs: Vec<f64> = [Site::UpperLip, Site::LowerLip, Site::Nose, Site::Chin]
        .into_iter()
        .filter_map(|s| site_vertex(lm, mesh, skin, s, opts.site_tolerance_m))
        .map(|(v, _)| f64::from(pos[v][0]))
        .collect();
    if xs.is_empty() {
        let (lo, hi) = pos.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
        return f64::from(lo + hi) / 2.0;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// `t` turned (by the least rotation) so that marker z, the normal of a
/// midsagittal marker plane, points along mesh ±x, and shifted so that the
/// plane z = 0 lands on mesh x = `midline_x_m`; where `centre` (marker
/// space: the anchors' centroid) lands within the plane is kept.
fn onto_midline(t: &Similarity, midline_x_m: f64, centre: [f64; 3]) -> Similarity {
    let r = Matrix3::from_fn(|i, j| t.rotation[i][j]);
    let n = r.column(2).into_owned();
    let target = nalgebra::Vector3::new(if n[0] < 0.0 { -1.0 } else { 1.0 }, 0.0, 0.0);
    let q = nalgebra::Rotation3::rotation_between(&n, &target)
        .unwrap_or_else(|| nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), std::f64::consts::PI));
    let r2 = q.matrix() * r;
    let turned = Similarity { rotation: [0, 1, 2].map(|i| [r2[(i, 0)], r2[(i, 1)], r2[(i, 2)]]), translation: [0.0; 3], ..*t };
    let was = t.apply_point(centre);
    let now = turned.apply_point(centre);
    let goal = [midline_x_m, was[1], was[2]];
    Similarity { translation: [0, 1, 2].map(|i| goal[i] - now[i]), ..turned }
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A rotation from two point pairs and a direction cue: maps the data frame
/// (`a - b`, `w` made orthogonal to it) onto the mesh frame (`c - d`, `v`
/// made orthogonal). `None` when a vector is (near) zero or parallel.
fn frame_rotation(a: [f64; 3], b: [f64; 3], w: [f64; 3], c: [f64; 3], d: [f64; 3], v: [f64; 3]) -> Option<Matrix3<f64>> {
    let basis = |p: Vector3<f64>, q: Vector3<f64>| -> Option<Matrix3<f64>> {
        let e1 = p.try_normalize(1e-12)?;
        let e2 = (q - q.dot(&e1) * e1).try_normalize(1e-6 * q.norm().max(1e-300))?;
        let e3 = e1.cross(&e2);
        Some(Matrix3::from_columns(&[e1, e2, e3]))
    };
    let e = basis(Vector3::from(a) - Vector3::from(b), Vector3::from(w))?;
    let f = basis(Vector3::from(c) - Vector3::from(d), Vector3::from(v))?;
    Some(f * e.transpose())
}

/// [`Rig::new`]'s checks of its arguments: one neutral position per layout
/// marker, a rotation for the axes, a valid mesh with vertices.
fn check_rig_inputs(layout: &MarkerLayout, neutral: &[[f64; 3]], mesh: &CpuMesh, opts: &RigOptions) -> Result<(), RigError> {
    if neutral.len() != layout.len() {
        return Err(RigError::Usage(format!("{} neutral positions for {} markers", neutral.len(), layout.len())));
    }
    check_rotation(&opts.mesh_from_marker_axes)?;
    if mesh.primitives.iter().all(|p| p.positions_m.is_empty()) {
        return Err(RigError::Mesh("the mesh has no vertices".into()));
    }
    mesh.validate().map_err(|e| RigError::Mesh(e.to_string()))
}

/// The layout indices of the markers to rig (all, or the options' list, in
/// its order, each once); each must have a finite neutral position.
fn picked_markers(layout: &MarkerLayout, neutral: &[[f64; 3]], opts: &RigOptions) -> Result<Vec<usize>, RigError> {
    let picked: Vec<usize> = match &opts.markers {
        None => (0..layout.len()).collect(),
        Some(list) => {
            let mut seen = std::collections::BTreeSet::new();
            let mut out = Vec::with_capacity(list.len());
            for name in list {
                let i = layout.names.iter().position(|n| n == name).ok_or_else(|| RigError::Marker {
                    name: name.clone(),
                    msg: format!("the tracks have no such marker (they have: {})", layout.names.join(", ")),
                })?;
                if !seen.insert(i) {
                    return Err(RigError::Marker { name: name.clone(), msg: "asked for twice".into() });
                }
                out.push(i);
            }
            if out.is_empty() {
                return Err(RigError::Usage("no markers to rig".into()));
            }
            out
        }
    };
    for &i in &picked {
        if neutral[i].iter().any(|v| !v.is_finite()) {
            return Err(RigError::Marker { name: layout.names[i].clone(), msg: "its neutral position is not finite".into() });
        }
    }
    Ok(picked)
}

/// Per picked marker, the skin vertex the landmarks file names for it, and
/// whether the file fits this mesh at all (in mode `Auto` a file that does
/// not is noted and ignored; in the others it is an error; `Cloud` reads none).
fn file_sites(
    landmarks: Option<&Landmarks>,
    mesh: &CpuMesh,
    skin: usize,
    picked: &[usize],
    layout: &MarkerLayout,
    opts: &RigOptions,
    notes: &mut Vec<String>,
) -> Result<(Vec<Option<usize>>, bool), RigError> {
    if let Some(lm) = landmarks.filter(|_| opts.mode != RigMode::Cloud) {
        match named_sites(lm, mesh, skin, picked, layout, opts) {
            Ok(n) => return Ok((n, true)),
            Err(e) if opts.mode == RigMode::Auto => notes.push(format!("landmarks file ignored: {e}")),
            Err(e) => return Err(e),
        }
    }
    Ok((vec![None; picked.len()], false))
}

/// Mode `Landmarks`: a landmarks file naming every picked marker.
fn require_all_named(landmarks: Option<&Landmarks>, named: &[Option<usize>], picked: &[usize], layout: &MarkerLayout) -> Result<(), RigError> {
    let lm = landmarks.ok_or_else(|| RigError::Usage("rig mode `landmarks` needs a landmarks file".into()))?;
    if let Some(k) = named.iter().position(Option::is_none) {
        let mut have: Vec<&str> = lm.markers.iter().map(|m| m.name.as_str()).collect();
        have.extend(lm.landmarks.iter().map(|m| m.name.as_str()));
        return Err(RigError::Landmarks {
            path: lm.path.clone(),
            msg: format!("no site named `{}` for that marker (the file has: {})", layout.names[picked[k]], have.join(", ")),
        });
    }
    Ok(())
}

/// The placement by names or by the cloud (see [`RigMethod`]): the method,
/// the transform, and whether every marker is snapped to its nearest vertex.
#[allow(clippy::too_many_arguments)]
fn name_or_cloud_fit(
    layout: &MarkerLayout,
    src: &[[f64; 3]],
    mesh: &CpuMesh,
    skin: usize,
    landmarks: Option<&Landmarks>,
    picked: &[usize],
    named: &[Option<usize>],
    file_fits: bool,
    opts: &RigOptions,
    notes: &mut Vec<String>,
) -> Result<(RigMethod, Similarity, bool), RigError> {
    let site_of = |v: usize| mesh.primitives[skin].positions_m[v].map(f64::from);
    let n_named = named.iter().filter(|n| n.is_some()).count();
    let all_named = file_fits && n_named == picked.len();
    let use_names = matches!(opts.mode, RigMode::Auto | RigMode::Landmarks | RigMode::Align) && file_fits;
    let matched: Vec<usize> = (0..picked.len()).filter(|&k| named[k].is_some()).collect();
    let procrustes = if use_names && matched.len() >= 3 {
        let s: Vec<[f64; 3]> = matched.iter().map(|&k| src[k]).collect();
        let d: Vec<[f64; 3]> = matched.iter().map(|&k| site_of(named[k].unwrap_or(0))).collect();
        umeyama(&s, &d)
    } else {
        None
    };
    if opts.mode == RigMode::Align && procrustes.is_none() {
        return Err(RigError::Usage(format!(
            "rig mode `align` needs 3 or more non-collinear markers named in the landmarks file ({} match)",
            matched.len()
        )));
    }
    let path = || landmarks.map(|l| l.path.clone()).unwrap_or_default();
    if opts.mode == RigMode::Landmarks || (opts.mode == RigMode::Auto && all_named) {
        let t = match procrustes {
            Some(t) => t,
            None => {
                notes.push(format!(
                    "{} named markers are too few (or collinear) for a similarity fit: scale from the units, axes as given, centroids matched",
                    matched.len()
                ));
                let d: Vec<[f64; 3]> = named.iter().map(|v| site_of(v.unwrap_or(0))).collect();
                centroid_transform(src, &d, layout.metres_per_unit, &opts.mesh_from_marker_axes)
            }
        };
        return Ok((RigMethod::Landmarks { path: path() }, t, false));
    }
    if let Some(t) = procrustes {
        let names = matched.iter().map(|&k| layout.names[picked[k]].clone()).collect();
        return Ok((RigMethod::Procrustes { path: path(), matched: names }, t, opts.mode == RigMode::Align));
    }
    if src.len() < 3 {
        let names: Vec<String> = picked.iter().map(|&i| format!("`{}`", layout.names[i])).collect();
        return Err(RigError::Usage(format!(
            "cannot place markers {}: no name is a site of the landmarks file or the alias table, and {} unnamed markers are too few \
             for a cloud alignment (3 or more); name their sites in the corpus's [markers] table",
            names.join(", "),
            src.len()
        )));
    }
    if opts.mode == RigMode::Auto && landmarks.is_some() && file_fits {
        notes.push(format!("only {n_named} marker names match the landmarks file: aligned without names"));
    }
    let axes = opts.orientation.unwrap_or(opts.mesh_from_marker_axes);
    let t = cloud_transform(src, mesh, skin, layout.metres_per_unit, &axes, notes)?;
    Ok((RigMethod::Cloud, t, true))
}

/// Two markers on one (welded) vertex would make the interpolation singular.
fn one_marker_per_vertex(markers: &[RigMarker], reps: &[usize], skin: usize) -> Result<(), RigError> {
    let mut owner: HashMap<usize, usize> = HashMap::new();
    for (k, m) in markers.iter().enumerate() {
        if let Some(&o) = owner.get(&reps[m.vertex]) {
            return Err(RigError::Marker {
                name: m.name.clone(),
                msg: format!("its site is vertex {} of primitive {skin}, which marker `{}` already has", m.vertex, markers[o].name),
            });
        }
        owner.insert(reps[m.vertex], k);
    }
    Ok(())
}

/// The site placement of [`Rig::new`] (see the module documentation).
#[allow(clippy::too_many_arguments)]
fn place_by_sites(
    layout: &MarkerLayout,
    neutral: &[[f64; 3]],
    mesh: &CpuMesh,
    lm: &Landmarks,
    skin: usize,
    picked: &[usize],
    named: &[Option<usize>],
    site_of_marker: &[Option<Site>],
    opts: &RigOptions,
    mut notes: Vec<String>,
) -> Result<Rig, RigError> {
    let names: Vec<&str> = picked.iter().map(|&i| layout.names[i].as_str()).collect();
    let vertex = site_vertices(lm, mesh, skin, named, site_of_marker, &names, opts, &mut notes);
    let src: Vec<[f64; 3]> = picked.iter().map(|&i| neutral[i]).collect();
    // Midsagittal (x/y) data lies in a plane: fit it to the sites seen in
    // the face's midline plane, where it is then put (see `onto_midline`).
    let midline = layout.is_midsagittal().then(|| midline_x_m(lm, mesh, skin, opts));
    let a = Anchored::new(names, src, &vertex, named, site_of_marker, &mesh.primitives[skin].positions_m, midline);
    let scale = match layout.metres_per_unit {
        Some(s) => s,
        None => {
            let s = guess_scale(&a.src);
            notes.push(format!("marker units unknown: guessed {s} m per unit from the cloud's size"));
            s
        }
    };
    let (fit, transform) = a.fit(opts.orientation, layout.metres_per_unit, scale, &mut notes)?;
    let transform = match midline {
        Some(x) => {
            notes.push(format!("midsagittal (x, y) markers: placed in the face's midline plane, x = {:.1} mm", x * 1000.0));
            let m = a.a_src.len().max(1) as f64;
            let centre = [0, 1, 2].map(|i| a.a_src.iter().map(|p| p[i]).sum::<f64>() / m);
            onto_midline(&transform, x, centre)
        }
        None => transform,
    };
    let rms = a.check_fit(fit, &transform, opts.max_rms_m)?;
    notes.push(format!("placed by sites ({fit} on {}): anchors {:.2} mm RMS from their sites", a.anchor_names(), rms * 1000.0));
    let (markers, off_skin) = a.place(layout, picked, &vertex, site_of_marker, &transform, &mesh.primitives[skin].positions_m, &mut notes);
    if markers.is_empty() {
        return Err(a.refuse("none of them is a skin marker with a site on this mesh".into()));
    }
    let method = RigMethod::Sites {
        path: lm.path.clone(),
        fit: fit.to_string(),
        anchors: a.anchors.iter().map(|&k| a.names[k].to_string()).collect(),
        rms_m: rms,
    };
    Ok(Rig { method, mesh_from_markers: transform, skin_primitive: skin, width: layout.width, markers, notes, off_skin })
}

/// Per picked marker, its skin vertex: the named one, else its anatomical
/// site's (skin sites only; a site already taken is noted and left off).
#[allow(clippy::too_many_arguments)]
fn site_vertices(
    lm: &Landmarks,
    mesh: &CpuMesh,
    skin: usize,
    named: &[Option<usize>],
    site_of_marker: &[Option<Site>],
    names: &[&str],
    opts: &RigOptions,
    notes: &mut Vec<String>,
) -> Vec<Option<usize>> {
    let reps = weld_representatives(&mesh.primitives[skin].positions_m);
    let mut taken: std::collections::HashSet<usize> = named.iter().flatten().map(|&v| reps[v]).collect();
    let mut vertex: Vec<Option<usize>> = named.to_vec();
    for k in 0..named.len() {
        let Some(s) = site_of_marker[k] else { continue };
        if s.is_intraoral() {
            continue;
        }
        if let Some((v, _)) = site_vertex(lm, mesh, skin, s, opts.site_tolerance_m) {
            if taken.insert(reps[v]) {
                vertex[k] = Some(v);
            } else {
                notes.push(format!("marker `{}`: its site {s} is already another marker's: left off the face", names[k]));
            }
        }
    }
    vertex
}

/// Whether a marker anchors the site placement: sensors that sit on the
/// skin point their site names (lips, lip corners, cheeks, nose, forehead;
/// any exact landmark name). The chin and jaw sites are not anchors: EMA's
/// JAW sensor is glued to the lower incisors' gum, centimetres from the
/// skin of the chin it drives.
fn is_anchor(site: Option<Site>, has_vertex: bool, named: bool) -> bool {
    has_vertex
        && match site {
            Some(s) => s.is_lip() || matches!(s, Site::CheekLeft | Site::CheekRight | Site::Nose | Site::Forehead),
            None => named,
        }
}

/// The markers of a site placement, its anchors (marker space and where
/// they are fitted to) and the sensors behind the lips.
struct Anchored<'a> {
    names: Vec<&'a str>,
    src: Vec<[f64; 3]>,
    anchors: Vec<usize>,
    a_src: Vec<[f64; 3]>,
    a_fit: Vec<[f64; 3]>,
    behind: Vec<usize>,
    /// Midsagittal (x, y) data, fitted in the face's midline plane.
    midsagittal: bool,
}

impl<'a> Anchored<'a> {
    fn new(
        names: Vec<&'a str>,
        src: Vec<[f64; 3]>,
        vertex: &[Option<usize>],
        named: &[Option<usize>],
        site_of_marker: &[Option<Site>],
        skin_pos: &[[f32; 3]],
        midline_x_m: Option<f64>,
    ) -> Anchored<'a> {
        let n = names.len();
        let anchors: Vec<usize> = (0..n).filter(|&k| is_anchor(site_of_marker[k], vertex[k].is_some(), named[k].is_some())).collect();
        let a_src: Vec<[f64; 3]> = anchors.iter().map(|&k| src[k]).collect();
        let a_dst = anchors.iter().map(|&k| skin_pos[vertex[k].unwrap_or(0)].map(f64::from));
        let a_fit: Vec<[f64; 3]> = match midline_x_m {
            Some(x) => a_dst.map(|d| [x, d[1], d[2]]).collect(),
            None => a_dst.collect(),
        };
        let behind: Vec<usize> = (0..n).filter(|&k| site_of_marker[k].is_some_and(|s| s.is_intraoral() || s.is_jaw())).collect();
        Anchored { names, src, anchors, a_src, a_fit, behind, midsagittal: midline_x_m.is_some() }
    }

    fn all_names(&self) -> String {
        self.names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
    }

    fn anchor_names(&self) -> String {
        self.anchors.iter().map(|&k| format!("`{}`", self.names[k])).collect::<Vec<_>>().join(", ")
    }

    fn refuse(&self, why: String) -> RigError {
        RigError::Usage(format!("cannot place markers {}: {why}", self.all_names()))
    }

    /// The rotation and scale given, the translation matching the anchors' centroids.
    fn translate(&self, rot: [[f64; 3]; 3], scale: f64) -> Similarity {
        let base = Similarity { rotation: rot, scale, translation: [0.0; 3] };
        let m = self.a_src.len().max(1) as f64;
        let mut t = [0.0; 3];
        for (s, d) in self.a_src.iter().zip(&self.a_fit) {
            let q = base.apply_point(*s);
            for i in 0..3 {
                t[i] += (d[i] - q[i]) / m;
            }
        }
        Similarity { translation: t, ..base }
    }

    /// The fit's name and transform: the corpus's orientation, else a
    /// similarity on the anchors, else the anatomical frame of two anchors
    /// and the sensors behind them; else the reason there is none.
    fn fit(
        &self,
        orientation: Option<[[f64; 3]; 3]>,
        metres_per_unit: Option<f64>,
        scale: f64,
        notes: &mut Vec<String>,
    ) -> Result<(&'static str, Similarity), RigError> {
        if let Some(r) = orientation {
            return Ok(("orientation", self.fit_orientation(r, scale, notes)?));
        }
        if let Some(u) = umeyama(&self.a_src, &self.a_fit) {
            // The rotation of the fit; the scale from the units when known (the
            // motion keeps its size), the translation refitted for that scale.
            let u = match metres_per_unit {
                Some(m) => {
                    let ratio = u.scale / m;
                    if !(0.5..=2.0).contains(&ratio) {
                        return Err(self.refuse(format!(
                            "the similarity fitted on {} scales the markers {ratio:.2} times their units (outside 0.5 to 2): the names do not fit this face",
                            self.anchor_names()
                        )));
                    }
                    self.translate(u.rotation, m)
                }
                None => u,
            };
            return Ok(("umeyama", u));
        }
        if self.anchors.len() == 2 && !self.behind.is_empty() {
            return Ok(("anatomical", self.fit_anatomical(scale)?));
        }
        Err(self.refuse(self.no_fit_reason()))
    }

    /// The corpus's orientation, with the checks that it can place these markers.
    fn fit_orientation(&self, r: [[f64; 3]; 3], scale: f64, notes: &mut Vec<String>) -> Result<Similarity, RigError> {
        // 2D data is midsagittal: its missing z must be the lateral axis.
        if self.midsagittal && r[0][2].abs() < 0.5 {
            return Err(self.refuse(
                "the markers have x and y only (midsagittal data), but the corpus's orientation puts them in another plane: \
                 x and y must be anterior/posterior and superior/inferior"
                    .into(),
            ));
        }
        if self.anchors.is_empty() {
            return Err(self.refuse(
                "the corpus gives its orientation, but no marker has a lip, cheek or nose site of this mesh to fix the position".into(),
            ));
        }
        if Matrix3::from_fn(|i, j| r[i][j]).determinant() < 0.0 {
            notes.push("the corpus's orientation is a left-handed frame: the placement mirrors it".into());
        }
        Ok(self.translate(r, scale))
    }

    /// Two anchors and the mean of the sensors behind them fix a frame.
    fn fit_anatomical(&self, scale: f64) -> Result<Similarity, RigError> {
        let (a, b) = (self.anchors[0], self.anchors[1]);
        let src = &self.src;
        let n_b = self.behind.len() as f64;
        let cue = [0, 1, 2].map(|i| self.behind.iter().map(|&k| src[k][i]).sum::<f64>() / n_b);
        let mid = [0, 1, 2].map(|i| (src[a][i] + src[b][i]) / 2.0);
        let w = [0, 1, 2].map(|i| mid[i] - cue[i]);
        let r = frame_rotation(src[a], src[b], w, self.a_fit[0], self.a_fit[1], [0.0, 0.0, 1.0]).ok_or_else(|| {
            self.refuse(format!("{} and the sensors behind them are in one line: the rotation is ambiguous", self.anchor_names()))
        })?;
        Ok(self.translate([0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]), scale))
    }

    /// Why no fit places these markers.
    fn no_fit_reason(&self) -> String {
        match self.anchors.len() {
            0 => "no marker has a lip, cheek or nose site of this mesh (by the alias table, the corpus's [markers] or the landmarks file), \
                  and the corpus gives no orientation"
                .to_string(),
            2 => format!(
                "{} alone leave the rotation about the line through them unknown (give the corpus's orientation, or a tongue or jaw sensor)",
                self.anchor_names()
            ),
            _ => format!("{} are too few or in one line for a fit, and the corpus gives no orientation", self.anchor_names()),
        }
    }

    /// The fit's checks: sensors behind the lips land behind them (unless
    /// the corpus gave the orientation), the anchors within `max_rms_m`
    /// RMS of their sites (midsagittal data: of the sites' projections). The RMS.
    fn check_fit(&self, fit: &str, transform: &Similarity, max_rms_m: f64) -> Result<f64, RigError> {
        if fit != "orientation" && !self.behind.is_empty() {
            let z = |ks: &[usize]| ks.iter().map(|&k| transform.apply_point(self.src[k])[2]).sum::<f64>() / ks.len() as f64;
            if z(&self.behind) > z(&self.anchors) {
                return Err(self.refuse(format!("the {fit} fit on {} puts the tongue and jaw sensors in front of the lips", self.anchor_names())));
            }
        }
        let dists: Vec<f64> = self.a_src.iter().zip(&self.a_fit).map(|(s, d)| dist3(transform.apply_point(*s), *d)).collect();
        let rms = (dists.iter().map(|d| d * d).sum::<f64>() / dists.len().max(1) as f64).sqrt();
        if !(rms <= max_rms_m) {
            let each: Vec<String> =
                self.anchors.iter().zip(&dists).map(|(&k, d)| format!("`{}` {:.1} mm", self.names[k], d * 1000.0)).collect();
            return Err(self.refuse(format!(
                "after the {fit} fit the anchors are {:.1} mm RMS from their sites (bound {:.1} mm): {}",
                rms * 1000.0,
                max_rms_m * 1000.0,
                each.join(", ")
            )));
        }
        Ok(rms)
    }

    /// Skin markers with a vertex onto the face, the others off it (noting why).
    #[allow(clippy::too_many_arguments)]
    fn place(
        &self,
        layout: &MarkerLayout,
        picked: &[usize],
        vertex: &[Option<usize>],
        site_of_marker: &[Option<Site>],
        transform: &Similarity,
        skin_pos: &[[f32; 3]],
        notes: &mut Vec<String>,
    ) -> (Vec<RigMarker>, Vec<OffSkinMarker>) {
        let mut markers = Vec::new();
        let mut off_skin = Vec::new();
        for k in 0..self.names.len() {
            let (name, columns, neutral) = (self.names[k].to_string(), layout.columns[picked[k]], self.src[k]);
            let p = transform.apply_point(neutral);
            let site = site_of_marker[k];
            let kind = site.map(Site::kind);
            match (vertex[k], kind) {
                (Some(v), None | Some(SiteKind::Skin)) => {
                    let residual_m = dist3(p, skin_pos[v].map(f64::from));
                    markers.push(RigMarker { name, columns, vertex: v, site_m: skin_pos[v], neutral, residual_m, named_site: true, site });
                }
                _ => {
                    let kind = match kind {
                        Some(SiteKind::Intraoral) => OffSkinKind::Intraoral,
                        Some(SiteKind::Reference) => OffSkinKind::Reference,
                        _ => {
                            notes.push(unplaced_note(&name, site));
                            OffSkinKind::Unplaced
                        }
                    };
                    let distance_to_site_m = vertex[k].map(|v| dist3(p, skin_pos[v].map(f64::from)));
                    off_skin.push(OffSkinMarker { name, columns, site, kind, neutral, position_m: p, distance_to_site_m });
                }
            }
        }
        (markers, off_skin)
    }
}

/// The note of a marker left off the face for want of a site.
fn unplaced_note(name: &str, site: Option<Site>) -> String {
    match site {
        Some(s) => format!("marker `{name}`: this mesh's landmarks have no {s} site (looked for {}): left off the face", s.landmark_names().join(", ")),
        None => format!("marker `{name}`: its name is not in the alias table, the corpus's [markers] or the landmarks file: left off the face"),
    }
}

/// Umeyama (1991): the similarity minimising `sum |dst - (c R src + t)|^2`;
/// `None` for fewer than 3 points or a (near-)collinear source.
pub(crate) fn umeyama(src: &[[f64; 3]], dst: &[[f64; 3]]) -> Option<Similarity> {
    let n = src.len();
    if n < 3 || dst.len() != n {
        return None;
    }
    let mean = |pts: &[[f64; 3]]| pts.iter().fold(Vector3::zeros(), |a, p| a + Vector3::from(*p)) / n as f64;
    let (ms, md) = (mean(src), mean(dst));
    let mut cov = Matrix3::zeros();
    let mut src_cov = Matrix3::zeros();
    let mut var_s = 0.0;
    for (s, d) in src.iter().zip(dst) {
        let (a, b) = (Vector3::from(*s) - ms, Vector3::from(*d) - md);
        cov += b * a.transpose();
        src_cov += a * a.transpose();
        var_s += a.norm_squared();
    }
    cov /= n as f64;
    var_s /= n as f64;
    // Non-collinear: the source spread needs two clear directions.
    let sv = src_cov.symmetric_eigenvalues();
    let mut ev: Vec<f64> = sv.iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    if !(var_s > 0.0 && ev[1] > 1e-9 * ev[0]) {
        return None;
    }
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut s = Matrix3::identity();
    if u.determinant() * vt.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * vt;
    let d = svd.singular_values;
    let scale = (d[0] * s[(0, 0)] + d[1] * s[(1, 1)] + d[2] * s[(2, 2)]) / var_s;
    let t = md - scale * r * ms;
    let out = Similarity { rotation: [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]), scale, translation: [t[0], t[1], t[2]] };
    (scale.is_finite() && scale > 0.0).then_some(out)
}

/// Scale from the units (or the cloud size), the given rotation, centroid onto centroid.
fn centroid_transform(src: &[[f64; 3]], dst: &[[f64; 3]], metres_per_unit: Option<f64>, axes: &[[f64; 3]; 3]) -> Similarity {
    let scale = metres_per_unit.unwrap_or_else(|| guess_scale(src));
    let base = Similarity { rotation: *axes, scale, translation: [0.0; 3] };
    let n = src.len().max(1) as f64;
    let mut t = [0.0; 3];
    for (s, d) in src.iter().zip(dst) {
        let q = base.apply_point(*s);
        for k in 0..3 {
            t[k] += (d[k] - q[k]) / n;
        }
    }
    Similarity { translation: t, ..base }
}

/// Metres per unit for a cloud of unknown units: the unit (m, cm, mm) that
/// makes its RMS radius nearest 30 mm.
fn guess_scale(src: &[[f64; 3]]) -> f64 {
    let n = src.len().max(1) as f64;
    let c = [0, 1, 2].map(|k| src.iter().map(|p| p[k]).sum::<f64>() / n);
    let r = (src.iter().map(|p| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>()).sum::<f64>() / n).sqrt();
    if !(r > 0.0 && r.is_finite()) {
        return 0.001;
    }
    [1.0, 0.01, 0.001].into_iter().min_by(|a, b| (a * r / 0.03).ln().abs().total_cmp(&(b * r / 0.03).ln().abs())).unwrap_or(0.001)
}

/// The cloud alignment of the module documentation.
fn cloud_transform(
    src: &[[f64; 3]],
    mesh: &CpuMesh,
    skin: usize,
    metres_per_unit: Option<f64>,
    axes: &[[f64; 3]; 3],
    notes: &mut Vec<String>,
) -> Result<Similarity, RigError> {
    let scale = match metres_per_unit {
        Some(s) => s,
        None => {
            let s = guess_scale(src);
            notes.push(format!("marker units unknown: guessed {s} m per unit from the cloud's size"));
            s
        }
    };
    let base = Similarity { rotation: *axes, scale, translation: [0.0; 3] };
    let q: Vec<[f64; 3]> = src.iter().map(|p| base.apply_point(*p)).collect();
    let pos = &mesh.primitives[skin].positions_m;
    let front = front_vertices(pos);
    if front.is_empty() {
        return Err(RigError::Mesh("the skin primitive has no vertices".into()));
    }
    let tree = KdTree::new(pos, front.iter().map(|&v| v as u32));

    let n = q.len() as f64;
    let mean = [0, 1, 2].map(|k| q.iter().map(|p| p[k]).sum::<f64>() / n);
    let max_z = q.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
    let fb = crate::mesh::Bounds::of_points(front.iter().map(|&v| &pos[v])).ok_or_else(|| RigError::Mesh("no front skin".into()))?;
    let cx = f64::from(fb.center()[0]);
    let mut starts = vec![[0.0; 3]];
    let mut y = f64::from(fb.min[1]);
    while y <= f64::from(fb.max[1]) {
        // The surface depth on the midline at this height.
        let (_, zs) = front
            .iter()
            .map(|&v| pos[v])
            .filter(|p| (f64::from(p[0]) - cx).abs() < 0.004 && (f64::from(p[1]) - y).abs() < 0.004)
            .fold((0, f64::NEG_INFINITY), |(c, z), p| (c + 1, z.max(f64::from(p[2]))));
        if zs.is_finite() {
            starts.push([cx - mean[0], y - mean[1], zs - max_z]);
        }
        y += 0.01;
    }
    let mut best: Option<([f64; 3], f64)> = None;
    let mut origin_rms = f64::INFINITY;
    for (si, t0) in starts.iter().enumerate() {
        let (t, rms) = icp_translation(&q, &tree, pos, *t0);
        if si == 0 {
            origin_rms = rms;
        }
        if best.is_none_or(|(_, b)| rms < b) {
            best = Some((t, rms));
        }
    }
    let (mut t, best_rms) = best.unwrap_or(([0.0; 3], f64::INFINITY));
    if origin_rms <= best_rms + 0.0005 {
        t = icp_translation(&q, &tree, pos, [0.0; 3]).0;
    }
    notes.push(format!("cloud alignment: RMS distance to the skin {:.2} mm", best_rms.min(origin_rms) * 1000.0));
    Ok(Similarity { translation: t, ..base })
}

/// Translation-only ICP from `t0`: (translation, RMS closest-point distance).
fn icp_translation(q: &[[f64; 3]], tree: &KdTree, pos: &[[f32; 3]], t0: [f64; 3]) -> ([f64; 3], f64) {
    let n = q.len() as f64;
    let mut t = t0;
    let mut rms = f64::INFINITY;
    for _ in 0..60 {
        let mut step = [0.0; 3];
        let mut sq = 0.0;
        for p in q {
            let moved = [p[0] + t[0], p[1] + t[1], p[2] + t[2]];
            let Some((v, d2)) = tree.nearest(moved.map(|x| x as f32)) else { return (t, f64::INFINITY) };
            let s = pos[v as usize];
            for k in 0..3 {
                step[k] += (f64::from(s[k]) - moved[k]) / n;
            }
            sq += f64::from(d2);
        }
        rms = (sq / n).sqrt();
        for k in 0..3 {
            t[k] += step[k];
        }
        if step.iter().map(|s| s * s).sum::<f64>().sqrt() < 1e-7 {
            break;
        }
    }
    (t, rms)
}

/// Vertices seen from the front (+Z): within 1.5 mm of the front-most
/// vertex of their 2 mm x-y cell.
fn front_vertices(pos: &[[f32; 3]]) -> Vec<usize> {
    const CELL: f32 = 0.002;
    let key = |p: &[f32; 3]| ((p[0] / CELL).floor() as i64, (p[1] / CELL).floor() as i64);
    let mut zmax: HashMap<(i64, i64), f32> = HashMap::new();
    for p in pos {
        let e = zmax.entry(key(p)).or_insert(f32::NEG_INFINITY);
        *e = e.max(p[2]);
    }
    (0..pos.len()).filter(|&i| pos[i][2] >= zmax[&key(&pos[i])] - 0.0015).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn marker(name: &str, site: Option<Site>) -> RigMarker {
        RigMarker {
            name: name.into(),
            columns: [0, 1, 2],
            vertex: 0,
            site_m: [0.0; 3],
            neutral: [0.0; 3],
            residual_m: 0.0,
            named_site: false,
            site,
        }
    }

    /// The jaw test: the site decides when there is one, else the name (any case).
    #[test]
    fn a_jaw_marker_is_told_by_its_site_before_its_name() {
        assert!(marker("JAW", None).is_jaw());
        assert!(marker("Chin_Lower", None).is_jaw());
        assert!(!marker("upper_lip", None).is_jaw());
        assert!(marker("sensor3", Some(Site::JawLeft)).is_jaw());
        assert!(marker("x", Some(Site::Chin)).is_jaw());
        assert!(!marker("chin_lip", Some(Site::LowerLip)).is_jaw());
        assert!(is_jaw_name("jawR") && !is_jaw_name("lip_corner"));
    }

    /// Two anchors with a site each and a sensor behind them: the anchors
    /// are the lips, not the jaw; a name-only marker anchors when named.
    #[test]
    fn anchors_are_skin_sites_not_the_jaw() {
        assert!(is_anchor(Some(Site::UpperLip), true, false));
        assert!(is_anchor(Some(Site::Nose), true, false));
        assert!(!is_anchor(Some(Site::Chin), true, false));
        assert!(!is_anchor(Some(Site::UpperLip), false, false));
        assert!(is_anchor(None, true, true));
        assert!(!is_anchor(None, true, false));
    }

    #[test]
    fn umeyama_recovers_a_similarity() {
        let a = 0.3f64;
        let truth = Similarity {
            rotation: [[a.cos(), 0.0, a.sin()], [0.0, 1.0, 0.0], [-a.sin(), 0.0, a.cos()]],
            scale: 0.001,
            translation: [0.01, -0.02, 0.03],
        };
        let src = [[0.0, 0.0, 0.0], [10.0, 0.0, 1.0], [0.0, 20.0, 2.0], [5.0, 5.0, -7.0]];
        let dst: Vec<[f64; 3]> = src.iter().map(|p| truth.apply_point(*p)).collect();
        let t = umeyama(&src, &dst).unwrap();
        assert!((t.scale - 0.001).abs() < 1e-12);
        assert!((t.rotation_angle_deg() - a.to_degrees()).abs() < 1e-9);
        for (s, d) in src.iter().zip(&dst) {
            let p = t.apply_point(*s);
            assert!((0..3).all(|k| (p[k] - d[k]).abs() < 1e-12));
        }
        let inv = t.inverse().unwrap();
        let back = inv.apply_point(dst[3]);
        assert!((0..3).all(|k| (back[k] - src[3][k]).abs() < 1e-9));
        // Collinear: no fit.
        assert!(umeyama(&[[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], &dst[..3]).is_none());
    }

    #[test]
    fn scale_guess() {
        let mm = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [0.0, 40.0, 0.0]];
        assert_eq!(guess_scale(&mm), 0.001);
        let m = mm.map(|p| p.map(|v| v * 0.001));
        assert_eq!(guess_scale(&m), 1.0);
    }
}
