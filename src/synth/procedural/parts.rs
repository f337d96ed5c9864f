//! The parts of the head other than the skin: eyeballs, the mouth cavity
//! behind the lips and the teeth.

use super::detmath::{gauss, sin_cos, smoothstep};
use super::sdf::{EYE_CENTER, EYE_RADIUS, MOUTH_CORNER, V3, catmull_rom, v3};
use super::skin::Side;

/// A part mesh with per-vertex colours and the data the morphs need.
#[derive(Debug, Clone, Default)]
pub struct Part {
    pub positions: Vec<V3>,
    pub colors: Vec<[f32; 4]>,
    pub tris: Vec<[u32; 3]>,
    /// Jaw weight (1 = moves rigidly with the jaw).
    pub jaw: Vec<f64>,
    /// Side of the mouth (for the cavity: palate above, floor below).
    pub side: Vec<Side>,
    /// Cavity only: 1 on the lip edge, 0 inside.
    pub rim: Vec<f64>,
}

impl Part {
    fn push(&mut self, p: V3, c: [f32; 4], jaw: f64, side: Side) -> u32 {
        self.positions.push(p);
        self.colors.push(c);
        self.jaw.push(jaw);
        self.side.push(side);
        self.rim.push(0.0);
        (self.positions.len() - 1) as u32
    }
    fn append(&mut self, o: Part) {
        let base = self.positions.len() as u32;
        self.positions.extend(o.positions);
        self.colors.extend(o.colors);
        self.jaw.extend(o.jaw);
        self.side.extend(o.side);
        self.rim.extend(o.rim);
        self.tris.extend(o.tris.into_iter().map(|t| t.map(|i| i + base)));
    }
}

fn rgb(r: f64, g: f64, b: f64) -> [f32; 4] {
    [r as f32, g as f32, b as f32, 1.0]
}

/// Both eyeballs: white sclera, brown iris with a darker rim, black pupil;
/// a slight corneal bulge; gaze straight ahead, diverging 2 degrees.
pub fn eyes() -> Part {
    let mut out = Part::default();
    for sign in [-1.0, 1.0] {
        let c = v3(sign * EYE_CENTER.x, EYE_CENTER.y, EYE_CENTER.z);
        let (s, co) = sin_cos(sign * 2.0f64.to_radians());
        let gaze = v3(s, 0.0, co);
        out.append(eyeball(c, gaze));
    }
    out
}

fn eyeball(c: V3, gaze: V3) -> Part {
    let mut p = Part::default();
    let up = v3(0.0, 1.0, 0.0);
    let e1 = up.cross(gaze).norm();
    let e2 = gaze.cross(e1);
    let deg = std::f64::consts::PI / 180.0;
    // Polar angles from the gaze axis: fine over the cornea and iris.
    let mut rings: Vec<f64> = Vec::new();
    let mut a = 0.0;
    while a < 180.0 * deg {
        rings.push(a);
        let step = if a < 34.0 * deg { 2.4 * deg } else { 12.0 * deg };
        a += step;
    }
    rings.push(180.0 * deg);
    let segs = 36;
    let iris = 29.0 * deg;
    let pupil = 10.5 * deg;
    let color = |alpha: f64, phi: f64| -> [f32; 4] {
        if alpha < pupil {
            rgb(0.015, 0.012, 0.01)
        } else if alpha < iris {
            // Brown iris with radial streaks, darker towards its rim.
            let t = (alpha - pupil) / (iris - pupil);
            let streak = 0.85 + 0.15 * sin_cos(phi * 13.0).0 * sin_cos(phi * 5.0 + 1.0).1;
            let k = (1.0 - 0.55 * smoothstep(0.6, 1.0, t)) * streak * (0.75 + 0.35 * smoothstep(0.0, 0.3, t));
            rgb(0.16 * k, 0.085 * k, 0.04 * k)
        } else {
            // Sclera, a touch warmer away from the cornea.
            let w = smoothstep(iris, iris + 4.0 * deg, alpha);
            let s = [0.80, 0.76, 0.70];
            let r = [0.05, 0.03, 0.02];
            rgb(r[0] + (s[0] - r[0]) * w, r[1] + (s[1] - r[1]) * w, r[2] + (s[2] - r[2]) * w)
        }
    };
    let point = |alpha: f64, phi: f64| -> V3 {
        let (sa, ca) = sin_cos(alpha);
        let (sp, cp) = sin_cos(phi);
        let bulge = 0.0008 * smoothstep(36.0 * deg, 0.0, alpha).powi(2);
        let r = EYE_RADIUS + bulge;
        c + (gaze * ca + e1 * (sa * cp) + e2 * (sa * sp)) * r
    };
    let front = p.push(point(0.0, 0.0), color(0.0, 0.0), 0.0, Side::Upper);
    let mut prev: Vec<u32> = Vec::new();
    for (ri, &alpha) in rings.iter().enumerate().skip(1) {
        if ri == rings.len() - 1 {
            let back = p.push(point(alpha, 0.0), color(alpha, 0.0), 0.0, Side::Upper);
            for k in 0..segs {
                p.tris.push([prev[k], back, prev[(k + 1) % segs]]);
            }
            break;
        }
        let ring: Vec<u32> = (0..segs)
            .map(|k| {
                let phi = 2.0 * std::f64::consts::PI * k as f64 / segs as f64;
                p.push(point(alpha, phi), color(alpha, phi), 0.0, Side::Upper)
            })
            .collect();
        for k in 0..segs {
            let k1 = (k + 1) % segs;
            if prev.is_empty() {
                p.tris.push([front, ring[k], ring[k1]]);
            } else {
                p.tris.push([prev[k], ring[k], ring[k1]]);
                p.tris.push([prev[k], ring[k1], prev[k1]]);
            }
        }
        prev = ring;
    }
    // The winding above is clockwise seen from outside when e1 x e2 = gaze
    // points inward; make it counter-clockwise.
    let t0 = p.tris[0];
    let (a, b, cc) = (p.positions[t0[0] as usize], p.positions[t0[1] as usize], p.positions[t0[2] as usize]);
    if (b - a).cross(cc - a).dot(a - c) < 0.0 {
        for t in &mut p.tris {
            t.swap(1, 2);
        }
    }
    p
}

/// Loop control points of the mouth cavity in (dy, dz) from the midpoint of
/// the lip edges, for the centre column: from the upper lip edge, over the
/// palate, down the throat, along the tongue, to the lower lip edge.
const CAVITY: [(f64, f64); 11] = [
    (0.0000, 0.000),
    (0.0030, -0.0055),
    (0.0100, -0.0070),
    (0.0160, -0.0130),
    (0.0200, -0.0320),
    (0.0150, -0.0580),
    (-0.0020, -0.0700),
    (-0.0180, -0.0580),
    (-0.0110, -0.0380),
    (-0.0080, -0.0150),
    (-0.0100, -0.0075),
];

/// Loop parameter at which the cavity turns from palate (upper) to floor (lower).
pub const CAVITY_SPLIT: f64 = 0.55;

/// The mouth cavity: one loop per mouth column joining the upper and the
/// lower lip edge (`slit`: (upper, lower) skin vertex positions from the right
/// corner to the left one; the corner loops are single points).
pub fn cavity(slit: &[(V3, V3)]) -> Part {
    let mut p = Part::default();
    let k = 24usize; // segments per loop
    let n = CAVITY.len();
    let mut loops: Vec<Vec<u32>> = Vec::new();
    for (ci, &(u, l)) in slit.iter().enumerate() {
        let corner = ci == 0 || ci + 1 == slit.len();
        let t = (u.x.abs() / MOUTH_CORNER.x).min(1.0);
        let f = (1.0 - t * t).max(0.0);
        let depth = f.sqrt() * (0.35 + 0.65 * f);
        let height = f.sqrt();
        let mid = u.lerp(l, 0.5);
        let mut ids = Vec::with_capacity(k + 1);
        for s in 0..=k {
            let uu = s as f64 / k as f64;
            if corner && s > 0 {
                ids.push(ids[0]);
                continue;
            }
            let pos = if s == 0 {
                u
            } else if s == k {
                l
            } else {
                // Catmull-Rom through [upper edge, loop points, lower edge] by parameter.
                let mut ys: Vec<(f64, f64)> = vec![(0.0, u.y - mid.y)];
                let mut zs: Vec<(f64, f64)> = vec![(0.0, u.z - mid.z)];
                for (i, c) in CAVITY.iter().enumerate().skip(1) {
                    ys.push((i as f64, c.0 * height));
                    zs.push((i as f64, c.1 * depth));
                }
                ys.push((n as f64, l.y - mid.y));
                zs.push((n as f64, l.z - mid.z));
                let x = uu * n as f64;
                let dy = catmull_rom(&ys, x);
                let dz = catmull_rom(&zs, x);
                let widen = 1.0 + 0.28 * smoothstep(0.0, -0.05, dz);
                v3(mid.x * widen, mid.y + dy, mid.z + dz)
            };
            // The corner vertex is the skin's corner, which belongs to the lower rows.
            let side = if uu < CAVITY_SPLIT && !corner { Side::Upper } else { Side::Lower };
            // Dark red, darker with depth; the tongue pinker.
            let dz = (pos.z - mid.z).min(0.0);
            let ao = 0.25 + 0.75 * gauss(dz / 0.018);
            let tongue = smoothstep(0.6, 0.7, uu) * smoothstep(0.98, 0.9, uu);
            let base = [0.42 + 0.16 * tongue, 0.08 + 0.06 * tongue, 0.09 + 0.05 * tongue];
            let c = rgb(base[0] * ao, base[1] * ao, base[2] * ao);
            let jaw = smoothstep(CAVITY_SPLIT - 0.08, CAVITY_SPLIT + 0.06, uu);
            ids.push(p.push(pos, c, jaw, side));
            if let Some(r) = p.rim.last_mut() {
                *r = smoothstep(0.16, 0.0, uu) + smoothstep(0.84, 1.0, uu);
            }
        }
        loops.push(ids);
    }
    for c in 0..loops.len().saturating_sub(1) {
        let (a, b) = (&loops[c], &loops[c + 1]);
        for s in 0..k {
            // Seen from inside the mouth (the visible side), a runs right to left... keep
            // the winding facing into the cavity: the material is double-sided anyway.
            let quad = [a[s], b[s], b[s + 1], a[s + 1]];
            for t in [[quad[0], quad[2], quad[1]], [quad[0], quad[3], quad[2]]] {
                if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                    p.tris.push(t);
                }
            }
        }
    }
    p
}

/// Upper and lower teeth as two arches of blades with scalloped edges,
/// just behind the lips. `lips_mid` is the midpoint of the lip edges at the centre.
pub fn teeth(lips_mid: V3) -> Part {
    let mut out = Part::default();
    out.append(arch(lips_mid, true));
    out.append(arch(lips_mid, false));
    out
}

fn arch(m: V3, upper: bool) -> Part {
    let mut p = Part::default();
    // Arch in the xz plane: x = a * half_width, z = front - depth * a^2.
    let half_width = 0.0245;
    let depth = 0.020;
    let front = if upper { m.z - 0.0040 } else { m.z - 0.0058 };
    let n = 56usize;
    // Tooth widths from the middle outwards (incisors, lateral incisors, canines, premolars).
    let widths = [0.0086, 0.0066, 0.0076, 0.0070, 0.0070, 0.0090];
    let total: f64 = widths.iter().sum();
    let sign = if upper { 1.0 } else { -1.0 };
    // Upper incisors reach just below the upper lip edge (a slight overbite).
    let edge_y = if upper { m.y - 0.0015 } else { m.y - 0.0004 };
    let root_y = m.y + sign * (if upper { 0.0110 } else { 0.0095 });
    // Cross-section from the root in front, over the edge, to the root behind:
    // (offset along the outward normal, height fraction from root 0 to edge 1).
    let section: [(f64, f64); 7] =
        [(0.0, 0.0), (0.0006, 0.45), (0.0002, 0.88), (-0.0008, 1.0), (-0.0025, 0.92), (-0.0045, 0.5), (-0.0060, 0.0)];
    let mut rows: Vec<Vec<u32>> = Vec::new();
    for i in 0..=n {
        let a = -1.0 + 2.0 * i as f64 / n as f64;
        let x = a * half_width;
        let z = front - depth * a * a * (1.0 + 0.8 * a * a) * 0.55;
        // Outward normal of the arch in xz.
        let dxda = half_width;
        let dzda = -depth * (2.0 * a + 3.2 * a * a * a) * 0.55;
        let nrm = v3(-dzda, 0.0, dxda).norm();
        let nrm = if nrm.z < 0.0 { -nrm } else { nrm };
        // Position along the teeth (arc length from the middle, approximately |x| scaled).
        let s = (x.abs() / half_width) * total;
        let mut acc = 0.0;
        let mut phase = 0.0;
        for w in widths {
            if s <= acc + w {
                phase = (s - acc) / w;
                break;
            }
            acc += w;
            phase = 1.0;
        }
        // Gaps between teeth: the edge rises and the front dips.
        let gap = gauss((phase.min(1.0 - phase)) / 0.09);
        let canine = gauss((s - 0.0152 - 0.0038) / 0.003);
        let mut ids = Vec::new();
        for &(off, h) in &section {
            let y = root_y + (edge_y - root_y) * h - sign * gap * 0.0012 * h * h + sign * canine * 0.0006 * h;
            let pos = v3(x, y, z) + nrm * (off - 0.0004 * gap * (1.0 - (off / 0.006).abs()));
            let gum = smoothstep(0.22, 0.12, h);
            let shade = 0.92 - 0.25 * gap - 0.12 * a * a;
            let tooth = [0.80 * shade, 0.76 * shade, 0.64 * shade];
            let gumc = [0.55, 0.18, 0.18];
            let c = rgb(
                tooth[0] + (gumc[0] - tooth[0]) * gum,
                tooth[1] + (gumc[1] - tooth[1]) * gum,
                tooth[2] + (gumc[2] - tooth[2]) * gum,
            );
            ids.push(p.push(pos, c, if upper { 0.0 } else { 1.0 }, if upper { Side::Upper } else { Side::Lower }));
        }
        rows.push(ids);
    }
    for i in 0..n {
        for k in 0..section.len() - 1 {
            let (a0, a1, b0, b1) = (rows[i][k], rows[i][k + 1], rows[i + 1][k], rows[i + 1][k + 1]);
            if upper {
                p.tris.push([a0, b0, b1]);
                p.tris.push([a0, b1, a1]);
            } else {
                p.tris.push([a0, b1, b0]);
                p.tris.push([a0, a1, b1]);
            }
        }
    }
    p
}

/// Linear RGBA of the skin at p: lips, brows, cheeks, lash line, nostrils,
/// as factors on the material's base colour.
pub fn skin_color(p: V3, lip_s: f64, in_mouth_column: bool) -> [f32; 4] {
    let ax = p.x.abs();
    let (yl, _) = super::sdf::lip_line(ax.min(MOUTH_CORNER.x));
    let t = ax / MOUTH_CORNER.x;
    let mut c = [1.0f64, 1.0, 1.0];
    let mix = |c: &mut [f64; 3], to: [f64; 3], w: f64| {
        for k in 0..3 {
            c[k] += (to[k] - c[k]) * w.clamp(0.0, 1.0);
        }
    };
    // Lips: vermilion between the borders, soft at the corners.
    let v = p.y - yl;
    let up_h = 0.0093 * (1.0 - 0.45 * t * t);
    let lo_h = 0.0100 * (1.0 - 0.4 * t * t);
    let inside = if v >= 0.0 { smoothstep(up_h + 0.0006, up_h - 0.0006, v) } else { smoothstep(-lo_h - 0.0012, -lo_h + 0.0008, v) };
    let lip_w = inside * smoothstep(1.15, 0.9, t) * smoothstep(0.085, 0.095, p.z);
    mix(&mut c, [0.90, 0.66, 0.64], lip_w);
    // Wet inner lip.
    if in_mouth_column && lip_s.abs() < 0.004 {
        mix(&mut c, [0.70, 0.36, 0.37], smoothstep(0.004, 0.0015, lip_s.abs()));
    }
    // Cheeks: a little rosy.
    let ch = gauss((ax - 0.040) / 0.014) * gauss((p.y + 0.005) / 0.014) * smoothstep(0.04, 0.08, p.z);
    mix(&mut c, [1.0, 0.90, 0.88], 0.5 * ch);
    // Eyebrows: an arc over each eye, thicker at the inner end.
    let bx = ax - 0.0185;
    let brow_y = 0.0525 + 0.0085 * (1.0 - ((bx - 0.015) / 0.027).powi(2)).max(0.0) - 0.004 * smoothstep(0.02, 0.04, bx);
    let thick = 0.0046 - 0.0020 * smoothstep(0.0, 0.04, bx);
    let brow = smoothstep(thick, thick * 0.55, (p.y - brow_y).abs())
        * smoothstep(-0.004, 0.002, bx)
        * smoothstep(0.045, 0.036, bx)
        * smoothstep(0.06, 0.085, p.z);
    mix(&mut c, [0.48, 0.38, 0.34], 0.6 * brow);
    // Lash line along the upper lid.
    let e = super::sdf::eye_opening(ax, p.y);
    let near_eye = (v3(ax, p.y, p.z) - EYE_CENTER).len() < EYE_RADIUS + 0.004;
    if near_eye && p.y > EYE_CENTER.y - 0.001 {
        mix(&mut c, [0.18, 0.14, 0.13], smoothstep(-0.0016, -0.0002, e) * smoothstep(0.0012, 0.0, e));
    }
    if near_eye && p.y <= EYE_CENTER.y - 0.001 {
        mix(&mut c, [0.55, 0.42, 0.40], smoothstep(-0.0010, -0.0002, e) * smoothstep(0.0008, 0.0, e));
    }
    // Nostrils.
    let nos = gauss((ax - 0.0060) / 0.0026) * gauss((p.y + 0.0108) / 0.0016) * smoothstep(0.102, 0.108, p.z);
    mix(&mut c, [0.55, 0.40, 0.37], nos);
    [c[0] as f32, c[1] as f32, c[2] as f32, 1.0]
}
