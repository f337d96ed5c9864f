//! Articulator dynamics: each articulator is a critically damped
//! second-order system tracking its target curve, with its own time
//! constant; free stretches of the target curve interpolate between the
//! neighbouring specified targets (coarticulation), and each articulator
//! anticipates its targets by its own lead time.

use super::phonemes::{NA, REST, Source, TAU_S};
use super::plan::Plan;
use super::speaker::Speaker;

/// Smoothed source controls at one control step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct SourceState {
    pub av: f64,
    pub ah: f64,
    pub af: f64,
    pub ff_hz: f64,
    pub bf_hz: f64,
    pub lateral: f64,
    pub rhotic_hz: f64,
}

impl SourceState {
    fn from(s: &Source) -> Self {
        SourceState { av: s.av, ah: s.ah, af: s.af, ff_hz: s.ff_hz, bf_hz: s.bf_hz, lateral: s.lateral, rhotic_hz: s.rhotic_hz }
    }
}

/// Time constants (s) of the source controls.
const SOURCE_TAU_S: [f64; 7] = [0.006, 0.006, 0.005, 0.008, 0.008, 0.010, 0.015];

/// Control-rate trajectories of one utterance.
#[derive(Debug, Clone)]
pub(crate) struct Trajectories {
    pub dt_s: f64,
    pub articulators: Vec<[f64; NA]>,
    pub source: Vec<SourceState>,
}

impl Trajectories {
    /// Articulators at time `t` (linear interpolation between control steps).
    pub(crate) fn articulators_at(&self, t: f64) -> [f64; NA] {
        let x = (t / self.dt_s).max(0.0);
        let i = (x.floor() as usize).min(self.articulators.len() - 1);
        let j = (i + 1).min(self.articulators.len() - 1);
        let f = (x - i as f64).clamp(0.0, 1.0);
        let (a, b) = (&self.articulators[i], &self.articulators[j]);
        std::array::from_fn(|k| a[k] + f * (b[k] - a[k]))
    }
}

/// A piecewise-linear target curve through anchors (time, value); two
/// anchors at one time make a step. Evaluated at increasing times.
struct TargetCurve {
    anchors: Vec<(f64, f64)>,
    at: usize,
}

impl TargetCurve {
    fn new(plan: &Plan, articulator: usize, lead_s: f64) -> TargetCurve {
        let mut anchors = Vec::new();
        for s in &plan.segments {
            let v = s.targets[articulator];
            if v.is_finite() {
                anchors.push((s.start_s - lead_s, v));
                anchors.push((s.end_s - lead_s, v));
            }
        }
        if anchors.is_empty() {
            anchors.push((0.0, REST[articulator]));
        }
        TargetCurve { anchors, at: 0 }
    }

    fn value(&mut self, t: f64) -> f64 {
        let a = &self.anchors;
        while self.at + 1 < a.len() && a[self.at + 1].0 <= t {
            self.at += 1;
        }
        let (t0, v0) = a[self.at];
        if t <= t0 || self.at + 1 >= a.len() {
            return v0;
        }
        let (t1, v1) = a[self.at + 1];
        if t1 <= t0 { v1 } else { v0 + (v1 - v0) * (t - t0) / (t1 - t0) }
    }
}

/// Runs the dynamics over the plan at control step `dt_s`.
pub(crate) fn trajectories(plan: &Plan, speaker: &Speaker, dt_s: f64) -> Trajectories {
    let steps = (plan.duration_secs / dt_s).ceil() as usize + 2;
    let mut curves: Vec<TargetCurve> = Vec::with_capacity(NA);
    let mut decay = [0.0; NA];
    let mut omega = [0.0; NA];
    for a in 0..NA {
        let tau = TAU_S[a] / speaker.speed;
        omega[a] = 1.0 / tau;
        decay[a] = (-dt_s / tau).exp();
        // The articulator is halfway to a step target 1.68 tau after it:
        // leading by that much centres its transitions on the boundaries.
        curves.push(TargetCurve::new(plan, a, 1.68 * tau));
    }
    let mut x: [f64; NA] = std::array::from_fn(|a| curves[a].value(0.0));
    let mut v = [0.0; NA];

    let mut articulators = Vec::with_capacity(steps);
    let mut source = Vec::with_capacity(steps);
    let src_decay: [f64; 7] = std::array::from_fn(|k| (-dt_s / SOURCE_TAU_S[k]).exp());
    let mut seg = 0;
    let mut s = SourceState::from(&plan.segments[0].source);
    for k in 0..steps {
        let t = k as f64 * dt_s;
        articulators.push(x);
        source.push(s);
        // Articulators: exact step of x'' = w² (T − x) − 2w x' over dt with
        // the target held at its mid-step value.
        for a in 0..NA {
            let target = curves[a].value(t + 0.5 * dt_s);
            let w = omega[a];
            let e0 = x[a] - target;
            let c = v[a] + w * e0;
            x[a] = target + (e0 + c * dt_s) * decay[a];
            v[a] = (v[a] - w * c * dt_s) * decay[a];
        }
        // Source: first-order smoothing of the segment's values.
        while seg + 1 < plan.segments.len() && plan.segments[seg].end_s <= t {
            seg += 1;
        }
        let goal = SourceState::from(&plan.segments[seg].source);
        let mix = |cur: &mut f64, g: f64, d: f64| *cur = g + (*cur - g) * d;
        mix(&mut s.av, goal.av, src_decay[0]);
        mix(&mut s.ah, goal.ah, src_decay[1]);
        mix(&mut s.af, goal.af, src_decay[2]);
        mix(&mut s.ff_hz, goal.ff_hz, src_decay[3]);
        mix(&mut s.bf_hz, goal.bf_hz, src_decay[4]);
        mix(&mut s.lateral, goal.lateral, src_decay[5]);
        mix(&mut s.rhotic_hz, goal.rhotic_hz, src_decay[6]);
    }
    Trajectories { dt_s, articulators, source }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::phonemes::{CLOSE, JAW, SENTENCES};
    use crate::synth::plan::{self, TakeStyle};
    use crate::rng::Rng;

    #[test]
    fn bilabial_closes_and_vowels_open() {
        let spk = Speaker::new(0, 1);
        let style = TakeStyle { rate: 1.0, loudness_db: 0.0, f0_shift_st: 0.0, articulation: 1.0, declination_st: 2.0 };
        let p = plan::plan(&SENTENCES[0], &spk, &style, &mut Rng::new(3)).unwrap();
        let tr = trajectories(&p, &spk, 0.001);
        // "Bob": b closure, aa open jaw.
        let b = &p.segments[1];
        let aa = &p.segments[3];
        assert_eq!((b.symbol, aa.symbol), ("b", "aa"));
        let at_b = tr.articulators_at(0.5 * (b.start_s + b.end_s));
        let at_aa = tr.articulators_at(aa.end_s - 0.01);
        assert!(at_b[CLOSE] > 0.9, "{at_b:?}");
        assert!(at_aa[JAW] > 0.6 && at_aa[CLOSE] < 0.2, "{at_aa:?}");
        // Smooth: no jumps between control steps.
        for w in tr.articulators.windows(2) {
            assert!(w[1].iter().zip(&w[0]).all(|(a, b)| (a - b).abs() < 0.1));
        }
    }
}
