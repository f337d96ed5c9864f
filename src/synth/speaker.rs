//! Speakers: voice (F0, vocal tract length, voice quality), anatomy (face
//! scale, jaw hinge, lip size) and articulation habits.

use crate::rng::Rng;

/// One synthetic speaker. Four are designed by hand; more are drawn from the
/// seed within the same ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct Speaker {
    /// Speaker id in the manifest (`spk1`, ...).
    pub id: String,
    /// Mean F0 (Hz) of a neutral take.
    pub f0_hz: f64,
    /// Pitch-accent height (semitones).
    pub accent_st: f64,
    /// Vocal tract length (mm); formants scale with 175 mm / this.
    pub vocal_tract_mm: f64,
    /// Open quotient of the glottal pulse (0.4..0.8: pressed..breathy).
    pub open_quotient: f64,
    /// Aspiration noise mixed into voicing (breathiness, 0..0.2).
    pub breathiness: f64,
    /// Jitter (s.d. of the period, relative) and shimmer (s.d. of the pulse amplitude, relative).
    pub jitter: f64,
    pub shimmer: f64,
    /// Face size: the neutral marker positions are scaled by this about the origin.
    pub face_scale: f64,
    /// Jaw hinge (rotation axis along x) in mm: (y, z), before `face_scale`.
    pub jaw_hinge_yz_mm: [f64; 2],
    /// Jaw rotation (rad) at jaw_opening = 1.
    pub jaw_max_rad: f64,
    /// Scale of lip movements (protrusion, corner motion).
    pub lip_scale: f64,
    /// Habits: gain on jaw targets and on lip rounding/spreading targets.
    pub jaw_use: f64,
    pub lip_use: f64,
    /// Speaking-rate factor of the speaker (durations are divided by it).
    pub rate: f64,
    /// Articulator speed factor (time constants are divided by it).
    pub speed: f64,
}

impl Speaker {
    /// Speaker `index` (from 0): a designed one for 0..4, else drawn from `seed`.
    pub(crate) fn new(index: usize, seed: u64) -> Speaker {
        let id = format!("spk{}", index + 1);
        let d = |f0_hz, accent_st, vocal_tract_mm, open_quotient, breathiness, face_scale, hinge: [f64; 2], jaw_max_rad, lip_scale, jaw_use, lip_use, rate, speed| Speaker {
            id: id.clone(),
            f0_hz,
            accent_st,
            vocal_tract_mm,
            open_quotient,
            breathiness,
            jitter: 0.008,
            shimmer: 0.04,
            face_scale,
            jaw_hinge_yz_mm: hinge,
            jaw_max_rad,
            lip_scale,
            jaw_use,
            lip_use,
            rate,
            speed,
        };
        match index {
            // A lower-voiced speaker with a large face and a long vocal tract.
            0 => d(112.0, 3.0, 175.0, 0.55, 0.03, 1.03, [-22.0, 14.0], 0.165, 1.00, 1.00, 1.00, 1.00, 1.00),
            // A higher-voiced speaker: short tract, small face, more lip than jaw.
            1 => d(205.0, 4.0, 148.0, 0.66, 0.08, 0.94, [-19.0, 18.0], 0.150, 0.92, 0.88, 1.15, 1.08, 1.10),
            // A speaker who uses the jaw a lot, speaks slowly, tense voice.
            2 => d(132.0, 2.5, 166.0, 0.50, 0.04, 1.00, [-26.0, 11.0], 0.185, 1.12, 1.12, 0.90, 0.92, 0.95),
            3 => d(182.0, 3.5, 155.0, 0.62, 0.06, 0.97, [-21.0, 16.0], 0.160, 1.05, 0.95, 1.05, 1.03, 1.05),
            _ => {
                let mut r = Rng::derive(seed, &[0x5EA7, index as u64]);
                let high = r.chance(0.5);
                let mut s = d(
                    if high { r.range(170.0, 230.0) } else { r.range(95.0, 140.0) },
                    r.range(2.0, 4.5),
                    if high { r.range(143.0, 160.0) } else { r.range(160.0, 182.0) },
                    r.range(0.5, 0.7),
                    r.range(0.02, 0.09),
                    if high { r.range(0.92, 1.0) } else { r.range(0.98, 1.07) },
                    [r.range(-28.0, -18.0), r.range(10.0, 19.0)],
                    r.range(0.145, 0.19),
                    r.range(0.88, 1.15),
                    r.range(0.85, 1.15),
                    r.range(0.85, 1.15),
                    r.range(0.9, 1.1),
                    r.range(0.9, 1.12),
                );
                s.jitter = r.range(0.005, 0.012);
                s.shimmer = r.range(0.03, 0.06);
                s
            }
        }
    }
}
