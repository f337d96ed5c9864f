//! The marker model: 12 facial markers (mm) as a nonlinear function of the
//! articulators, and the lip geometry (aperture, width, protrusion) that the
//! acoustics share with it.

use super::phonemes::{CLOSE, JAW, NA, PROTRUDE, ROUND, SPREAD};
use super::speaker::Speaker;

/// Number of markers.
pub const N_MARKERS: usize = 12;

/// Marker names, in track column order.
pub const MARKERS: [&str; N_MARKERS] = [
    "chin_lower",
    "chin_upper",
    "upper_lip_center",
    "upper_lip_right",
    "upper_lip_left",
    "lower_lip_center",
    "lower_lip_right",
    "lower_lip_left",
    "lip_corner_right",
    "lip_corner_left",
    "cheek_right",
    "cheek_left",
];

/// The facial regions of the paper (Table 3) and their markers.
pub const REGIONS: [(&str, &[&str]); 5] = [
    ("chin", &["chin_lower", "chin_upper"]),
    ("upper_lip", &["upper_lip_center", "upper_lip_right", "upper_lip_left"]),
    ("lower_lip", &["lower_lip_center", "lower_lip_right", "lower_lip_left"]),
    ("lip_corner", &["lip_corner_right", "lip_corner_left"]),
    ("cheek", &["cheek_right", "cheek_left"]),
];

/// Neutral marker positions (mm) of the reference face (a real scan):
/// x towards the subject's left, y up, z forward, origin inside the head at
/// about eye height.
pub const NEUTRAL_MM: [[f64; 3]; N_MARKERS] = [
    [0.0, -75.7, 104.3],
    [0.0, -64.7, 110.4],
    [0.0, -24.8, 118.4],
    [-11.9, -26.3, 115.4],
    [11.9, -26.3, 115.4],
    [0.0, -43.8, 115.5],
    [-14.4, -42.1, 111.8],
    [14.4, -42.1, 111.8],
    [-25.4, -35.2, 101.9],
    [25.4, -35.2, 101.9],
    [-44.1, -36.2, 88.8],
    [44.1, -36.2, 88.8],
];

const CHIN_UPPER: usize = 1;
const UL_C: usize = 2;
const UL_R: usize = 3;
const UL_L: usize = 4;
const LL_C: usize = 5;
const LL_R: usize = 6;
const LL_L: usize = 7;
const CORNER_R: usize = 8;
const CORNER_L: usize = 9;
const CHEEK_R: usize = 10;
const CHEEK_L: usize = 11;

/// How much of the jaw's rigid rotation each marker follows (skin between
/// the jaw and the skull moves part of the way).
const JAW_WEIGHT: [f64; N_MARKERS] = [1.0, 0.97, 0.03, 0.03, 0.03, 0.88, 0.84, 0.84, 0.45, 0.45, 0.24, 0.24];

/// Inner lip aperture (mm) at rest with the jaw closed.
const REST_APERTURE_MM: f64 = 1.5;
/// Softness (mm) of the lip-contact nonlinearity.
const CONTACT_SOFTNESS_MM: f64 = 0.6;

/// Lip geometry used by the acoustics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LipGeometry {
    /// Inner vertical aperture (mm), > 0.
    pub aperture_mm: f64,
    /// Inner width of the lip opening (mm).
    pub width_mm: f64,
    /// Forward lip protrusion (mm), which lengthens the vocal tract.
    pub protrusion_mm: f64,
}

impl LipGeometry {
    /// Area of the (elliptic) lip opening, mm².
    pub fn area_mm2(&self) -> f64 {
        std::f64::consts::FRAC_PI_4 * self.aperture_mm * self.width_mm
    }
}

fn softplus(x: f64, k: f64) -> f64 {
    let z = x / k;
    if z > 30.0 { x } else { k * z.exp().ln_1p() }
}

/// A speaker's face: neutral positions, hinge, and movement scales.
#[derive(Debug, Clone)]
pub(crate) struct Face {
    neutral: [[f64; 3]; N_MARKERS],
    hinge_yz: [f64; 2],
    jaw_max_rad: f64,
    lip: f64,
    scale: f64,
    /// Curvature of the face surface at the mouth (z = z0 + k (x0² − x²)).
    curvature: [f64; N_MARKERS],
}

impl Face {
    pub(crate) fn new(s: &Speaker) -> Face {
        let mut neutral = NEUTRAL_MM;
        for p in &mut neutral {
            for v in p.iter_mut() {
                *v *= s.face_scale;
            }
        }
        let mut curvature = [0.0; N_MARKERS];
        // Lip markers and corners lie on a surface that curves back from the
        // midline: corners follow it when they move in x.
        for (m, c) in [(UL_R, UL_C), (UL_L, UL_C), (LL_R, LL_C), (LL_L, LL_C), (CORNER_R, UL_C), (CORNER_L, UL_C)] {
            let dz = neutral[c][2] - neutral[m][2];
            curvature[m] = 0.6 * dz / (neutral[m][0] * neutral[m][0]);
        }
        Face {
            neutral,
            hinge_yz: [s.jaw_hinge_yz_mm[0] * s.face_scale, s.jaw_hinge_yz_mm[1] * s.face_scale],
            jaw_max_rad: s.jaw_max_rad,
            lip: s.lip_scale * s.face_scale,
            scale: s.face_scale,
            curvature,
        }
    }

    /// Neutral (rest) marker positions of this face.
    #[cfg(test)]
    pub(crate) fn neutral(&self) -> &[[f64; 3]; N_MARKERS] {
        &self.neutral
    }

    /// Marker positions (mm) for an articulator vector, and the lip geometry.
    pub(crate) fn pose(&self, art: &[f64; NA], out: &mut [[f64; 3]; N_MARKERS]) -> LipGeometry {
        let g = Gestures {
            jaw: art[JAW].clamp(-0.1, 1.3),
            round: art[ROUND].clamp(-0.2, 1.3),
            spread: art[SPREAD].clamp(-0.2, 1.3),
            prot: art[PROTRUDE].clamp(-0.3, 1.3),
            close: art[CLOSE].clamp(0.0, 1.5),
        };
        self.pose_jaw(g.jaw, out);
        let closure = self.lip_closure(&g, out);
        self.pose_lips(&g, &closure, out);
        let (lip, round) = (self.lip, g.round);
        let corner_width = out[CORNER_L][0] - out[CORNER_R][0];
        LipGeometry {
            aperture_mm: closure.aperture_mm,
            width_mm: (corner_width - 8.0 * self.scale - 14.0 * round.clamp(0.0, 1.0) * lip).max(2.0),
            protrusion_mm: lip * 5.5 * g.prot,
        }
    }

    /// 1. Jaw: rotation about a hinge near the ear plus the condyle's
    /// forward glide (which grows with the square of the opening). Each
    /// marker follows a fraction of that rigid motion from its neutral place.
    fn pose_jaw(&self, jaw: f64, out: &mut [[f64; 3]; N_MARKERS]) {
        let theta = self.jaw_max_rad * jaw;
        let (sn, cs) = theta.sin_cos();
        let glide = jaw.max(0.0).powi(2) * self.scale;
        let [hy, hz] = self.hinge_yz;
        for m in 0..N_MARKERS {
            let [x, y, z] = self.neutral[m];
            let (vy, vz) = (y - hy, z - hz);
            let ry = hy + vy * cs - vz * sn - 0.8 * glide;
            let rz = hz + vy * sn + vz * cs + 2.2 * glide;
            let w = JAW_WEIGHT[m];
            out[m] = [x, y + w * (ry - y), z + w * (rz - z)];
        }
    }

    /// 2. Lip aperture: the jaw (already posed in `out`) opens it; the
    /// closure gesture brings the lips together up to contact, where they
    /// press (soft saturation).
    fn lip_closure(&self, g: &Gestures, out: &[[f64; 3]; N_MARKERS]) -> Closure {
        let jaw_drop = self.neutral[LL_C][1] - out[LL_C][1];
        let raw = REST_APERTURE_MM * self.scale + jaw_drop - 2.0 * g.round.max(0.0) * g.jaw.max(0.0);
        let free = softplus(raw, CONTACT_SOFTNESS_MM);
        let reach = g.close * (raw.max(0.0) + 1.5);
        let aperture = softplus(raw - reach, CONTACT_SOFTNESS_MM);
        let press = 0.25 * softplus(reach - raw - 0.5, CONTACT_SOFTNESS_MM);
        Closure { aperture_mm: aperture, delta_mm: free - aperture, press_mm: press }
    }

    /// 3. The lips, chin and cheeks: closure, protrusion, and the lip width
    /// (spreading pulls the corners out and back along the face, rounding
    /// pulls them in and forward; the two are antagonists and saturate).
    fn pose_lips(&self, g: &Gestures, c: &Closure, out: &mut [[f64; 3]; N_MARKERS]) {
        let (lip, round, spread, prot) = (self.lip, g.round, g.spread, g.prot);
        let (delta, press) = (c.delta_mm, c.press_mm);
        let dw = 0.22 * spread * (1.0 - 0.5 * round.max(0.0)) - 0.28 * round;
        let width_factor = 1.0 + 0.35 * (dw / 0.35).tanh() * lip / self.scale;
        let on_surface = |m: usize, x_new: f64| {
            let x0 = self.neutral[m][0];
            self.curvature[m] * (x0 * x0 - x_new * x_new)
        };
        for m in [CORNER_R, CORNER_L] {
            let x = self.neutral[m][0] * width_factor;
            let p = &mut out[m];
            p[1] += lip * (1.6 * spread - 0.8 * round);
            p[2] += on_surface(m, x) + lip * (2.5 * prot + 2.0 * round);
            p[0] = x;
        }
        let side_factor = 1.0 + 0.5 * (width_factor - 1.0);
        // Upper lip: down with closure, up and forward with protrusion (eversion).
        for (m, k) in [(UL_C, 1.0), (UL_R, 0.85), (UL_L, 0.85)] {
            let x = self.neutral[m][0] * side_factor;
            let p = &mut out[m];
            p[1] += -k * (0.3 * delta + 0.5 * press) + lip * (1.1 * prot + 0.4 * spread);
            p[2] += on_surface(m, x) + lip * k * (5.5 * prot + 1.5 * round);
            p[0] = x;
        }
        // Lower lip: carried by the jaw, up with closure, down and forward with protrusion.
        for (m, k) in [(LL_C, 1.0), (LL_R, 0.85), (LL_L, 0.85)] {
            let x = out[m][0] * side_factor;
            let p = &mut out[m];
            p[1] += k * (0.7 * delta + 0.5 * press) - lip * (0.8 * prot + 0.3 * spread);
            p[2] += on_surface(m, x) + lip * k * (5.0 * prot + 1.5 * round);
            p[0] = x;
        }
        // Chin: the mentolabial sulcus follows the lower lip a little.
        out[CHIN_UPPER][2] += lip * 0.8 * prot;
        out[CHIN_UPPER][1] += 0.15 * delta;
        // Cheeks: small, following spreading (raised, out) and rounding (in).
        for (m, side) in [(CHEEK_R, -1.0), (CHEEK_L, 1.0)] {
            let p = &mut out[m];
            p[0] += side * lip * (1.2 * spread - 0.9 * round);
            p[1] += lip * 1.0 * spread;
            p[2] += lip * (-0.5 * spread + 0.5 * prot);
        }
    }
}

/// The lip gestures of one frame, clamped to their working ranges.
struct Gestures {
    jaw: f64,
    round: f64,
    spread: f64,
    prot: f64,
    close: f64,
}

/// Step 2 of [`Face::pose`]: the aperture, how much closure took off the
/// free aperture (`delta`), and the contact pressure (all mm).
struct Closure {
    aperture_mm: f64,
    delta_mm: f64,
    press_mm: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    const CHIN_LOWER: usize = 0;

    fn face() -> Face {
        Face::new(&Speaker::new(0, 1))
    }

    #[test]
    fn jaw_step_is_a_rotation_about_the_hinge() {
        let f = face();
        let mut out = [[9.0; 3]; N_MARKERS];
        f.pose_jaw(0.0, &mut out);
        for (p, n) in out.iter().zip(f.neutral()) {
            assert!(p.iter().zip(n).all(|(a, b)| (a - b).abs() < 1e-9), "{p:?} {n:?}");
        }
        // Closing past rest (jaw < 0) has no glide: a marker that follows the
        // jaw fully keeps its distance from the hinge and its x.
        f.pose_jaw(-0.1, &mut out);
        let [hy, hz] = f.hinge_yz;
        let m = (0..N_MARKERS).find(|&m| JAW_WEIGHT[m] == 1.0).expect("a marker on the jaw");
        let r = |p: &[f64; 3]| ((p[1] - hy).powi(2) + (p[2] - hz).powi(2)).sqrt();
        assert!((r(&out[m]) - r(&f.neutral()[m])).abs() < 1e-9);
        assert_eq!(out[m][0], f.neutral()[m][0]);
        assert!(out[m] != f.neutral()[m]);
    }

    #[test]
    fn lip_closure_without_the_gesture_takes_nothing_off() {
        let f = face();
        let mut out = [[0.0; 3]; N_MARKERS];
        f.pose_jaw(0.5, &mut out);
        let g = Gestures { jaw: 0.5, round: 0.0, spread: 0.0, prot: 0.0, close: 0.0 };
        let c = f.lip_closure(&g, &out);
        assert_eq!(c.delta_mm, 0.0);
        assert!(c.aperture_mm > REST_APERTURE_MM * f.scale, "the jaw opens the lips: {}", c.aperture_mm);
        // Full closure brings the aperture to contact (soft, ~0) and presses.
        let c = f.lip_closure(&Gestures { close: 1.0, ..g }, &out);
        assert!(c.aperture_mm < 1.0 && c.delta_mm > 0.0 && c.press_mm > 0.0, "{} {}", c.aperture_mm, c.press_mm);
    }

    #[test]
    fn rest_is_near_neutral_and_jaw_moves_down_and_back() {
        let f = face();
        let mut out = [[0.0; 3]; N_MARKERS];
        let zero = [0.0; NA];
        f.pose(&zero, &mut out);
        for (m, (p, n)) in out.iter().zip(f.neutral()).enumerate() {
            assert!(p.iter().zip(n).all(|(a, b)| (a - b).abs() < 1.0), "{}", MARKERS[m]);
        }
        let mut open = zero;
        open[JAW] = 0.8;
        let mut o2 = [[0.0; 3]; N_MARKERS];
        f.pose(&open, &mut o2);
        let dy = o2[CHIN_LOWER][1] - out[CHIN_LOWER][1];
        let dz = o2[CHIN_LOWER][2] - out[CHIN_LOWER][2];
        assert!((-18.0..-8.0).contains(&dy), "chin dy {dy}");
        assert!(dz < -3.0, "chin dz {dz}");
        assert!(o2[CHEEK_L][1] - out[CHEEK_L][1] > dy * 0.4);
    }

    #[test]
    fn closure_closes_and_rounding_narrows() {
        let f = face();
        let mut a = [0.0; NA];
        a[JAW] = 0.6;
        let mut out = [[0.0; 3]; N_MARKERS];
        let open = f.pose(&a, &mut out);
        a[CLOSE] = 1.3;
        let closed = f.pose(&a, &mut out);
        assert!(open.aperture_mm > 8.0 && closed.aperture_mm < 0.05, "{open:?} {closed:?}");
        let mut r = [0.0; NA];
        r[ROUND] = 1.0;
        r[PROTRUDE] = 1.0;
        let rounded = f.pose(&r, &mut out);
        let corner_r = out[CORNER_L][0];
        let mut s = [0.0; NA];
        s[SPREAD] = 1.0;
        let spread = f.pose(&s, &mut out);
        assert!(out[CORNER_L][0] - corner_r > 8.0);
        assert!(spread.width_mm > rounded.width_mm + 15.0);
    }
}
