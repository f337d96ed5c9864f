//! The mouth morph targets as displacement fields (ARKit names; _L is the
//! subject's left, +X). Magnitudes follow the ICT-FaceKit targets at the
//! marker sites so that either face responds alike to the same weights.

use super::detmath::{atan2, gauss, sin_cos, smoothstep};
use super::sdf::{JAW_HINGE, MOUTH_CORNER, V3, lip_line, v3};
use super::skin::Side;

/// The targets, in the order they are stored.
pub const TARGETS: [&str; 12] = [
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthLowerDown_L",
    "mouthLowerDown_R",
    "mouthPucker",
    "mouthSmile_L",
    "mouthSmile_R",
    "mouthStretch_L",
    "mouthStretch_R",
    "mouthUpperUp_L",
    "mouthUpperUp_R",
];

/// Jaw rotation at jawOpen = 1, radians (about X through [`JAW_HINGE`]).
pub const JAW_ANGLE: f64 = 16.0 * std::f64::consts::PI / 180.0;

/// What a vertex is, for the fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// Skin.
    Skin,
    /// Mouth cavity: its jaw weight, and how close it is to the lip edge
    /// (1 on the edge, where it must move exactly as the skin does).
    Cavity { jaw: f64, rim: f64 },
    /// Teeth (jaw weight 0 upper, 1 lower).
    Teeth { jaw: f64 },
    /// Does not move.
    Fixed,
}

/// How much a point belongs to the lower lip / jaw (0..1): an angle round the
/// nearer mouth corner, cut along the lip line, so that upper and lower lip
/// edges separate while everything else varies smoothly.
pub fn lowerness(p: V3, side: Side) -> f64 {
    let ax = p.x.abs();
    let xc = MOUTH_CORNER.x;
    let u = ax - xc;
    let mut v = if u < 0.0 { p.y - lip_line(ax).0 } else { p.y - MOUTH_CORNER.y };
    if u < 0.0 && v.abs() < 0.0015 {
        v = match side {
            Side::Upper => v.abs().max(1e-7),
            Side::Lower => -v.abs().max(1e-7),
        };
    }
    let psi = atan2(v, u);
    let pi = std::f64::consts::PI;
    let psi0 = -0.45;
    let w = if psi >= psi0 { 0.5 * (pi - psi) / (pi - psi0) } else { 0.5 + 0.5 * (psi0 - psi) / (psi0 + pi) };
    smoothstep(0.12, 0.78, w)
}

/// Distance from the lip contact line (between the corners).
fn lip_distance(p: V3) -> f64 {
    let ax = p.x.abs().min(MOUTH_CORNER.x);
    let (y, z) = lip_line(ax);
    v3(p.x.abs() - ax, p.y - y, p.z - z).len()
}

fn rotate_about_hinge(p: V3, angle: f64) -> V3 {
    let (s, c) = sin_cos(angle);
    let ry = p.y - JAW_HINGE.y;
    let rz = p.z - JAW_HINGE.z;
    v3(p.x, JAW_HINGE.y + ry * c - rz * s, JAW_HINGE.z + ry * s + rz * c)
}

/// Jaw weight of a skin vertex: lowerness, fading down the neck and behind the ears.
fn skin_jaw_weight(p: V3, side: Side) -> f64 {
    let jaw_line_y = -0.047 - 0.033 * smoothstep(0.03, 0.10, p.z);
    let neck = smoothstep(jaw_line_y - 0.05, jaw_line_y + 0.002, p.y);
    let back = smoothstep(-0.015, 0.03, p.z);
    lowerness(p, side) * neck * back
}

/// Displacement of a vertex for target `t` at weight 1 (metres).
pub fn displacement(t: usize, p: V3, side: Side, kind: Kind) -> V3 {
    let zero = v3(0.0, 0.0, 0.0);
    match kind {
        Kind::Fixed => zero,
        Kind::Skin => skin_displacement(t, p, side),
        Kind::Teeth { jaw } => {
            if TARGETS[t] == "jawOpen" && jaw > 0.0 {
                rotate_about_hinge(p, JAW_ANGLE * jaw) - p + v3(0.0, -0.0025 * jaw, 0.0)
            } else {
                zero
            }
        }
        Kind::Cavity { jaw, rim } => {
            let skin = skin_displacement(t, p, side);
            let inner = if TARGETS[t] == "jawOpen" {
                rotate_about_hinge(p, JAW_ANGLE * jaw) - p + v3(0.0, -0.0025 * jaw, 0.0)
            } else {
                skin * gauss(lip_distance(p) / 0.006)
            };
            skin * rim + inner * (1.0 - rim)
        }
    }
}

fn skin_displacement(t: usize, p: V3, side: Side) -> V3 {
    let zero = v3(0.0, 0.0, 0.0);
    let lo = lowerness(p, side);
    let sx = if p.x < 0.0 { -1.0 } else { 1.0 };
    let t_lat = (p.x.abs() / MOUTH_CORNER.x).min(1.0);
    let d_lip = lip_distance(p);
    let lipw = gauss(d_lip / 0.012);
    let corner = |left: bool| v3(if left { MOUTH_CORNER.x } else { -MOUTH_CORNER.x }, MOUTH_CORNER.y, MOUTH_CORNER.z);
    let name = TARGETS[t];
    match name {
        "jawOpen" => {
            let w = skin_jaw_weight(p, side);
            if w == 0.0 {
                return zero;
            }
            rotate_about_hinge(p, JAW_ANGLE * w) - p + v3(0.0, -0.0025 * w, 0.0)
        }
        "mouthClose" => {
            // Lifts the lower lip against the jaw (meant to be used with jawOpen).
            let w = lo * (gauss(d_lip / 0.011) * 0.9 + 0.1 * gauss(d_lip / 0.03));
            rotate_about_hinge(p, -JAW_ANGLE * w) - p + v3(0.0, 0.0025 * w, 0.0)
        }
        "mouthFunnel" => {
            let open = (1.0 - t_lat * t_lat).max(0.0);
            let dy = open * (0.0055 * (1.0 - lo) - 0.0080 * lo);
            v3(-sx * 0.0034 * smoothstep(0.3, 1.0, t_lat), dy, 0.0085) * lipw
        }
        "mouthPucker" => {
            let open = (1.0 - t_lat * t_lat).max(0.0);
            let dy = open * (0.0016 * (1.0 - lo) - 0.0006 * lo);
            v3(-sx * 0.0046 * t_lat, dy, 0.0088) * lipw
        }
        "mouthSmile_L" | "mouthSmile_R" => {
            let s = if name.ends_with("_L") { 1.0 } else { -1.0 };
            let wc = gauss((p - corner(s > 0.0)).len() / 0.0135);
            let cheek = v3(s * 0.044, -0.022, 0.088);
            let wk = gauss((p - cheek).len() / 0.016);
            v3(s * 0.0071, 0.0105, -0.0091) * wc + v3(s * 0.0015, 0.0045, 0.0015) * wk
        }
        "mouthStretch_L" | "mouthStretch_R" => {
            let s = if name.ends_with("_L") { 1.0 } else { -1.0 };
            let wc = gauss((p - corner(s > 0.0)).len() / 0.0125);
            v3(s * 0.0066, -0.0031, -0.0070) * wc
        }
        "mouthLowerDown_L" | "mouthLowerDown_R" => {
            let s = if name.ends_with("_L") { 1.0 } else { -1.0 };
            let w = lo * lo * gauss(d_lip / 0.012) * gauss((p.x - s * 0.012) / 0.013);
            v3(s * 0.0008, -0.0046, -0.0011) * w
        }
        "mouthUpperUp_L" | "mouthUpperUp_R" => {
            let s = if name.ends_with("_L") { 1.0 } else { -1.0 };
            let w = (1.0 - lo) * (1.0 - lo) * gauss(d_lip / 0.010) * gauss((p.x - s * 0.012) / 0.013);
            v3(s * 0.0015, 0.0074, -0.0006) * w
        }
        _ => zero,
    }
}
