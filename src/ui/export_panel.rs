//! File → Export motion: the shown take's motion (the first estimate, else
//! the measured tracks) on the face shown, written by the same export as
//! `talkface export` ([`crate::export::job`]) on a worker thread, with a
//! progress bar under the transport.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::animate::DeformMode;
use crate::export::job::{self, Face, Format};
use crate::export::Motion;
use crate::model::FaceModel;
use crate::session::UtteranceView;

/// The File menu's label of a format.
pub fn label(format: Format) -> &'static str {
    match format {
        Format::Glb => "glTF animation (.glb)…",
        Format::ArkitCsv => "ARKit curves, Live Link Face CSV…",
        Format::ArkitJson => "ARKit curves, Audio2Face JSON…",
        Format::C3d => "Markers as C3D…",
        Format::Trc => "Markers as TRC (OpenSim)…",
        Format::Npy => "Markers as NPY…",
    }
}

/// A running export: its progress and, once done, its outcome.
pub struct ExportJob {
    pub path: PathBuf,
    done: Arc<AtomicUsize>,
    total: usize,
    outcome: Arc<Mutex<Option<Result<Vec<String>, String>>>>,
}

impl ExportJob {
    /// Starts writing `format` of `view` to `path`: the first estimate
    /// (with `model`, whose PCA modes the glTF uses), else the measured
    /// tracks; `face` for the formats that pose one.
    pub fn start(view: &UtteranceView, model: Option<&FaceModel>, face: Option<Face>, format: Format, path: PathBuf) -> Result<ExportJob, String> {
        let (motion, model) = motion_of(view, model)?;
        let total = motion.frames();
        let done = Arc::new(AtomicUsize::new(0));
        let outcome = Arc::new(Mutex::new(None));
        let (d, o, p) = (done.clone(), outcome.clone(), path.clone());
        std::thread::Builder::new()
            .name("talkface-export".into())
            .spawn(move || {
                let progress = |k: usize, _: usize| d.store(k, Ordering::Relaxed);
                let request = job::Request { motion: &motion, model: model.as_ref(), deform: DeformMode::Markers, progress: &progress };
                let r = job::write(&request, face.as_ref(), format, &p).map_err(|e| format!("{}: {e}", p.display()));
                *o.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
            })
            .map_err(|e| format!("cannot start the export: {e}"))?;
        Ok(ExportJob { path, done, total, outcome })
    }

    /// The progress bar; `Some(outcome)` once the export has finished.
    pub fn ui(&mut self, ui: &mut egui::Ui) -> Option<Result<Vec<String>, String>> {
        let finished = self.outcome.lock().unwrap_or_else(|e| e.into_inner()).take();
        if finished.is_some() {
            return finished;
        }
        let frac = self.done.load(Ordering::Relaxed) as f32 / self.total.max(1) as f32;
        let name = self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        ui.add(egui::ProgressBar::new(frac).desired_width(240.0).text(format!("exporting {name}: {:.0}%", 100.0 * frac)));
        ui.ctx().request_repaint();
        None
    }
}

/// The motion of `view`: its first estimate (and the model it came from),
/// else its measured tracks.
fn motion_of(view: &UtteranceView, model: Option<&FaceModel>) -> Result<(Motion, Option<FaceModel>), String> {
    let (data, source, model) = match (view.estimates.first(), model) {
        (Some(e), Some(m)) => (&e.data, format!("{} estimate of {}", e.estimator.name(), view.audio_path.display()), Some(m.clone())),
        _ => match &view.measured {
            Some(x) => (x, format!("measured {}", view.id), None),
            None => return Err("nothing to export: the take has no estimate and no measured tracks".into()),
        },
    };
    let motion = Motion {
        columns: view.columns.clone(),
        units: view.marker_units.clone().or_else(|| model.as_ref().map(|m| m.meta.units.clone())).unwrap_or_else(|| "mm".into()),
        frame_rate_hz: view.frame_rate_hz,
        times_s: view.times_s.clone(),
        data: (0..data.nrows()).flat_map(|r| data.row(r).iter().copied().collect::<Vec<_>>()).collect(),
        source,
    };
    Ok((motion, model))
}
