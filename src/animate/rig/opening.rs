//! The frame of largest jaw opening of a speaker, for `talkface rig`'s
//! picture: the frame whose jaw markers (sites `chin`, `jaw_left`,
//! `jaw_right`, or names with `chin`/`jaw`) are lowest relative to the upper
//! lip, in mesh space (the opening is the drop of the jaw's mean height
//! below its neutral, minus the upper lip's drop, so a nod of the head does
//! not count). Without jaw markers the lower lip stands in for the jaw;
//! without either there is no opening to find.

use super::{Rig, RigError, RigState};
use crate::corpus::sites::Site;

/// Which markers measure the opening.
fn role(rig: &Rig) -> (Vec<usize>, Vec<usize>) {
    let named = |j: usize, keys: &[&str]| {
        let n = rig.markers[j].name.to_ascii_lowercase();
        keys.iter().any(|k| n.contains(k))
    };
    let idx = |f: &dyn Fn(usize) -> bool| (0..rig.len()).filter(|&j| f(j)).collect::<Vec<_>>();
    let mut jaw = idx(&|j| rig.markers[j].is_jaw());
    if jaw.is_empty() {
        jaw = idx(&|j| rig.markers[j].site.map_or(named(j, &["lower_lip"]), |s| s == Site::LowerLip));
    }
    let upper = idx(&|j| rig.markers[j].site.map_or(named(j, &["upper_lip"]), |s| s == Site::UpperLip));
    (jaw, upper)
}

/// The widest opening seen so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Opening {
    /// Which take (the caller's index) and frame.
    pub take: usize,
    pub frame: usize,
    /// How far the jaw has dropped from its neutral, relative to the upper lip (metres).
    pub opening_m: f64,
    /// That frame's row (marker units), to pose the face with.
    pub row: Vec<f64>,
}

/// Scans frames for the largest jaw opening.
#[derive(Debug, Clone)]
pub struct OpeningSearch {
    jaw: Vec<usize>,
    upper: Vec<usize>,
    best: Option<Opening>,
}

impl OpeningSearch {
    /// `None` when the rig has neither jaw nor lower-lip markers.
    pub fn new(rig: &Rig) -> Option<OpeningSearch> {
        let (jaw, upper) = role(rig);
        (!jaw.is_empty()).then_some(OpeningSearch { jaw, upper, best: None })
    }

    /// The opening of one frame (metres; positive = jaw lowered).
    pub fn opening_m(&self, rig: &Rig, row: &[f64], state: &mut RigState) -> Result<f64, RigError> {
        let d = rig.displacements_m(row, state)?;
        let mean_y = |ids: &[usize]| ids.iter().map(|&j| f64::from(d[j][1])).sum::<f64>() / ids.len().max(1) as f64;
        Ok(mean_y(&self.upper) - mean_y(&self.jaw))
    }

    /// Considers every frame of one take (`rows`: frames × `rig.width`).
    /// Frames where a measuring marker is missing are skipped.
    pub fn scan(&mut self, rig: &Rig, take: usize, rows: &[f64]) -> Result<(), RigError> {
        if rig.width == 0 || rows.len() % rig.width != 0 {
            return Err(RigError::Usage(format!("{} values are not whole frames of {}", rows.len(), rig.width)));
        }
        for (f, row) in rows.chunks_exact(rig.width).enumerate() {
            let complete = self.jaw.iter().chain(&self.upper).all(|&j| {
                let c = rig.markers[j].columns;
                super::marker_xyz(&c, row).iter().all(|v| v.is_finite())
            });
            if !complete {
                continue;
            }
            let o = self.opening_m(rig, row, &mut RigState::new(rig))?;
            if self.best.as_ref().is_none_or(|b| o > b.opening_m) {
                self.best = Some(Opening { take, frame: f, opening_m: o, row: row.to_vec() });
            }
        }
        Ok(())
    }

    /// The widest frame seen (none when every frame missed a marker).
    pub fn best(self) -> Option<Opening> {
        self.best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::default_face;
    use crate::animate::rig::{MarkerLayout, RigOptions};

    /// The synthetic face's markers (mesh axes, mm): the frame with the chin
    /// lowest relative to the upper lip wins, a head nod (everything down)
    /// does not count, and frames missing the chin are skipped.
    #[test]
    fn the_lowest_chin_relative_to_the_upper_lip_wins() {
        let (mesh, lm) = default_face::load().unwrap();
        let names: Vec<String> = ["upper_lip_center", "lower_lip_center", "chin_lower"].iter().map(|s| s.to_string()).collect();
        let neutral: Vec<[f64; 3]> = names.iter().map(|n| lm.marker(n).unwrap().position_m.map(|v| f64::from(v) * 1000.0)).collect();
        let layout = MarkerLayout::new(names, vec![[0, 1, 2], [3, 4, 5], [6, 7, 8]], 9, Some("mm")).unwrap();
        let rig = Rig::new(&layout, &neutral, &mesh, Some(&lm), &RigOptions::default()).unwrap();
        let frame = |ul_dy: f64, chin_dy: f64| {
            let mut r: Vec<f64> = neutral.iter().flatten().copied().collect();
            r[1] += ul_dy;
            r[4] += chin_dy / 2.0;
            r[7] += chin_dy;
            r
        };
        let mut rows = Vec::new();
        rows.extend(frame(0.0, -4.0)); // opens 4 mm
        rows.extend(frame(-20.0, -20.0)); // a nod: opens 0
        rows.extend(frame(1.0, -9.0)); // opens 10 mm
        let mut missing = frame(0.0, -30.0);
        missing[7] = f64::NAN;
        rows.extend(missing);
        let mut s = OpeningSearch::new(&rig).unwrap();
        s.scan(&rig, 3, &rows).unwrap();
        let b = s.best().unwrap();
        assert_eq!((b.take, b.frame), (3, 2));
        // Displacements are f32 and the fitted rotation is not exactly the identity: 10 µm.
        assert!((b.opening_m - 0.010).abs() < 1e-5, "{}", b.opening_m);
    }
}
