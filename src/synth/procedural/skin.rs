//! Meshing the skin field: meridians ("columns") at fixed azimuths around the
//! vertical axis are traced by casting rays from a centre inside the head
//! (outermost hit, adaptively refined), resampled by a vertex-spacing
//! function (fine at the lips and eyes, coarse at the back of the head), and
//! neighbouring columns are zipped into triangles. Every column is split at
//! the lip contact line; between the mouth corners the contact vertex is
//! doubled (upper lip / lower lip), which opens the mouth, and the lip edges
//! are rolled inwards.

use super::detmath::{atan2, gauss, sin_cos, smoothstep};
use super::sdf::{self, MOUTH_CORNER, V3, lip_line, v3};

/// Centre the rays start from: inside the head at about mouth height.
pub const RAY_CENTRE: V3 = v3(0.0, -0.052, 0.0);
/// Bottom of the neck.
pub const NECK_BOTTOM_Y: f64 = -0.19;

/// Which side of the mouth opening a vertex belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Above the lip contact line (upper lip, nose, ...).
    Upper,
    /// Below it (lower lip, chin, ...).
    Lower,
}

#[derive(Debug, Clone)]
pub struct SkinVertex {
    pub p: V3,
    pub side: Side,
    /// Signed arc length from the lip contact line along the column (m, + up);
    /// meaningful near the mouth.
    pub s_from_lips: f64,
    /// In a column between the mouth corners (the front of the face).
    pub mouth_column: bool,
}

pub struct Skin {
    pub verts: Vec<SkinVertex>,
    pub tris: Vec<[u32; 3]>,
    /// Per mouth column from the right corner to the left corner: (upper, lower) vertex.
    pub slit: Vec<(u32, u32)>,
}

/// Azimuths of the columns, radians, in (-pi, pi]; mirror symmetric, with
/// the mouth corners exactly on columns. Returns (angles, right corner
/// column, left corner column).
pub fn column_angles() -> (Vec<f64>, usize, usize) {
    let pi = std::f64::consts::PI;
    let deg = pi / 180.0;
    let corner = atan2(MOUTH_CORNER.x, MOUTH_CORNER.z);
    let n_mouth = 14; // columns from the centre to a corner
    let dm = corner / n_mouth as f64;
    let mut half: Vec<f64> = (0..=n_mouth).map(|i| dm * i as f64).collect();
    let mut t = corner;
    let mut beyond = Vec::new();
    while t < pi {
        let td = t / deg;
        // Finer over the ears (about 95 degrees), coarse at the back.
        let ear = 2.2 + 0.25 * (td - 95.0).abs();
        let step = if td < 30.0 { 1.0 } else { (1.0 + 0.09 * (td - 30.0)).min(7.0).min(ear) };
        t += step * deg;
        beyond.push(t);
    }
    // Scale the columns behind the corner so that the last one is at pi.
    let last = *beyond.last().unwrap_or(&pi);
    for a in &beyond {
        half.push(corner + (a - corner) * (pi - corner) / (last - corner));
    }
    let n = half.len();
    half[n - 1] = pi;
    let mut all: Vec<f64> = half[1..n - 1].iter().rev().map(|a| -a).collect();
    all.extend_from_slice(&half);
    let right = n - 2 - n_mouth;
    let left = n - 2 + n_mouth;
    debug_assert_eq!(all[left], corner);
    (all, right, left)
}

/// Vertex spacing wanted at p (metres).
fn spacing(p: V3) -> f64 {
    let face = 0.0032 + (0.0062 - 0.0032) * (1.0 - smoothstep(0.0, 0.07, p.z));
    let ax = p.x.abs();
    let (yl, zl) = lip_line(ax.min(MOUTH_CORNER.x));
    let dl = v3(ax - ax.min(MOUTH_CORNER.x), p.y - yl, p.z - zl).len();
    let lips = 0.0010 + 0.12 * (dl - 0.004).max(0.0);
    let de = (v3(ax, p.y, p.z) - sdf::EYE_CENTER).len();
    let eyes = 0.0012 + 0.15 * (de - 0.013).max(0.0);
    let dn = (p - v3(0.0, 0.0, 0.125)).len();
    let nose = 0.0016 + 0.10 * (dn - 0.018).max(0.0);
    let ear = 0.0022 + 0.10 * (v3(ax, p.y, p.z) - v3(0.078, 0.018, -0.005)).len().max(0.0);
    face.min(lips).min(eyes).min(nose).min(ear)
}

/// Outermost intersection of the ray c + t d (t from `t_far` down to 0) with the skin.
fn cast(c: V3, d: V3, t_far: f64) -> V3 {
    let mut t = t_far;
    let mut prev = t;
    let mut f = sdf::skin(c + d * t);
    let mut steps = 0;
    while f > 0.0 && t > 0.0 && steps < 4000 {
        prev = t;
        t -= (f * 0.6).max(4e-5);
        f = sdf::skin(c + d * t);
        steps += 1;
    }
    if t <= 0.0 {
        return c;
    }
    // Bisection between prev (outside) and t (inside or on).
    let (mut lo, mut hi) = (t, prev);
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        if sdf::skin(c + d * mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    c + d * (0.5 * (lo + hi))
}

fn dir(theta: f64, phi: f64) -> V3 {
    let (st, ct) = sin_cos(theta);
    let (sp, cp) = sin_cos(phi);
    v3(st * cp, sp, ct * cp)
}

/// A column traced from the bottom of the neck to the crown: (elevation, point).
fn trace_column(theta: f64, phi_anchor: f64) -> (Vec<V3>, usize) {
    let deg = std::f64::consts::PI / 180.0;
    let phi0 = -89.0 * deg;
    let phi1 = 89.5 * deg;
    let n0 = 120;
    let mut samples: Vec<(f64, V3)> = (0..=n0)
        .map(|i| {
            let phi = phi0 + (phi1 - phi0) * i as f64 / n0 as f64;
            (phi, cast(RAY_CENTRE, dir(theta, phi), 0.35))
        })
        .collect();
    samples.push((phi_anchor, cast(RAY_CENTRE, dir(theta, phi_anchor), 0.35)));
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    samples.dedup_by(|a, b| a.0 == b.0);
    // Refine where neighbouring hits are far apart.
    for _ in 0..7 {
        let mut out = Vec::with_capacity(samples.len() * 2);
        let mut added = false;
        for w in samples.windows(2) {
            out.push(w[0]);
            if (w[1].1 - w[0].1).len() > 0.0009 && (w[1].0 - w[0].0) > 1e-5 {
                let phi = 0.5 * (w[0].0 + w[1].0);
                out.push((phi, cast(RAY_CENTRE, dir(theta, phi), 0.35)));
                added = true;
            }
        }
        out.push(*samples.last().expect("samples"));
        samples = out;
        if !added {
            break;
        }
    }
    // Start at the rim of the neck bottom: the last hit on the flat cap.
    let start = samples.iter().rposition(|(_, p)| p.y <= NECK_BOTTOM_Y + 1e-7).unwrap_or(0);
    let anchor = samples.iter().position(|(phi, _)| *phi == phi_anchor).unwrap_or(start + 1);
    let pts: Vec<V3> = samples[start..].iter().map(|s| s.1).collect();
    (pts, anchor.saturating_sub(start))
}

/// Resamples the polyline pts[a..=b] into n+1 points (ends kept) evenly in
/// integral of 1/spacing.
fn resample(pts: &[V3], a: usize, b: usize, n_for: &dyn Fn(f64) -> usize) -> Vec<V3> {
    let seg = &pts[a..=b];
    let mut w = vec![0.0];
    for s in seg.windows(2) {
        let mid = s[0].lerp(s[1], 0.5);
        w.push(w.last().copied().unwrap_or(0.0) + (s[1] - s[0]).len() / spacing(mid));
    }
    let total = *w.last().unwrap_or(&0.0);
    let n = n_for(total).max(1);
    let mut out = Vec::with_capacity(n + 1);
    let mut k = 0;
    for i in 0..=n {
        let target = total * i as f64 / n as f64;
        while k + 2 < w.len() && w[k + 1] < target {
            k += 1;
        }
        if i == n {
            out.push(seg[seg.len() - 1]);
            break;
        }
        let span = (w[k + 1] - w[k]).max(1e-30);
        let t = ((target - w[k]) / span).clamp(0.0, 1.0);
        out.push(seg[k].lerp(seg[k + 1], t));
    }
    out
}

/// The lip contact point for a column at azimuth theta inside the mouth.
fn lip_point_for(theta: f64) -> V3 {
    // Solve atan2(x, z(x)) = |theta| for x in [0, corner].
    let target = theta.abs();
    let (mut lo, mut hi) = (0.0, MOUTH_CORNER.x);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let (_, z) = lip_line(mid);
        if atan2(mid, z) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let x = 0.5 * (lo + hi);
    let (y, z) = lip_line(x);
    v3(if theta < 0.0 { -x } else { x }, y, z)
}

fn anchor_elevation(theta: f64, corner: f64) -> f64 {
    let t = theta.abs().min(corner);
    let p = lip_point_for(if theta < 0.0 { -t } else { t });
    atan2(p.y - RAY_CENTRE.y, (p.x * p.x + p.z * p.z).sqrt())
}

/// Zips two columns a (left in the strip) and b into triangles; `ua`, `ub`
/// are increasing parameters of their vertices. Winding: (a_i, b_k, ...) is
/// counter-clockwise seen from outside when b lies at larger azimuth.
fn zip(a: &[u32], ua: &[f64], b: &[u32], ub: &[f64], pos: &[V3], tris: &mut Vec<[u32; 3]>) {
    let (mut i, mut k) = (0, 0);
    while i + 1 < a.len() || k + 1 < b.len() {
        let adv_a = if i + 1 >= a.len() {
            false
        } else if k + 1 >= b.len() {
            true
        } else {
            // Shorter diagonal, tie broken by parameter.
            let da = (pos[a[i + 1] as usize] - pos[b[k] as usize]).len();
            let db = (pos[b[k + 1] as usize] - pos[a[i] as usize]).len();
            if (da - db).abs() > 1e-12 { da < db } else { ua[i + 1] <= ub[k + 1] }
        };
        if adv_a {
            tris.push([a[i], b[k], a[i + 1]]);
            i += 1;
        } else {
            tris.push([a[i], b[k], b[k + 1]]);
            k += 1;
        }
    }
}

/// One traced column of the skin, split at its anchor (the lip line).
struct Col {
    below: Vec<V3>,
    above: Vec<V3>,
}

/// The traced, resampled columns and the indices of the right and left lip corners.
fn columns() -> (Vec<Col>, usize, usize) {
    let (cols, rc, lc) = column_angles();
    let corner = cols[lc];
    // Trace every column, split at the anchor.
    let traced: Vec<(Vec<V3>, usize)> = cols.iter().map(|&t| trace_column(t, anchor_elevation(t, corner))).collect();
    // Row counts: per column from its own length and spacing.
    let per_m = |total: f64| -> usize { crate::synth::procedural::detmath::round(total).max(2.0) as usize };
    let columns = traced
        .iter()
        .map(|(pts, anchor)| {
            let a = (*anchor).clamp(1, pts.len() - 2);
            Col { below: resample(pts, 0, a, &per_m), above: resample(pts, a, pts.len() - 1, &per_m) }
        })
        .collect();
    (columns, rc, lc)
}

/// Cumulative arc length along a polyline, from 0.
fn arc_lengths(pts: &[V3]) -> Vec<f64> {
    let mut s = vec![0.0];
    for w in pts.windows(2) {
        s.push(s.last().copied().unwrap_or(0.0) + (w[1] - w[0]).len());
    }
    s
}

fn push_vertex(verts: &mut Vec<SkinVertex>, p: V3, side: Side, s: f64, mouth_column: bool) -> u32 {
    verts.push(SkinVertex { p, side, s_from_lips: s, mouth_column });
    (verts.len() - 1) as u32
}

/// One column's vertex ids and arc parameters (0..1), below and above the slit.
struct Laid {
    below_ids: Vec<u32>,
    above_ids: Vec<u32>,
    below_u: Vec<f64>,
    above_u: Vec<f64>,
}

/// Adds a column's vertices: below the lips, then above (a mouth column
/// gets its own upper-lip vertex, recorded in `slit`; others share the
/// lowest one), its top being the crown.
fn lay_column(verts: &mut Vec<SkinVertex>, c: &Col, in_mouth: bool, crown_id: u32, slit: &mut Vec<(u32, u32)>) -> Laid {
    let sb = arc_lengths(&c.below);
    let sa = arc_lengths(&c.above);
    let lb = *sb.last().unwrap_or(&1.0);
    let la = *sa.last().unwrap_or(&1.0);
    let mut bid = Vec::new();
    for (i, p) in c.below.iter().enumerate() {
        let s = sb[i] - lb; // negative below the lips
        bid.push(push_vertex(verts, *p, Side::Lower, s, in_mouth));
    }
    let mut aid = Vec::new();
    for (i, p) in c.above.iter().enumerate() {
        if i == 0 {
            if in_mouth {
                aid.push(push_vertex(verts, *p, Side::Upper, 0.0, true));
                slit.push((aid[0], *bid.last().expect("below")));
            } else {
                aid.push(*bid.last().expect("below"));
            }
            continue;
        }
        if i + 1 == c.above.len() {
            aid.push(crown_id);
            continue;
        }
        aid.push(push_vertex(verts, *p, Side::Upper, sa[i], in_mouth));
    }
    Laid {
        below_u: sb.iter().map(|s| s / lb.max(1e-12)).collect(),
        above_u: sa.iter().map(|s| s / la.max(1e-12)).collect(),
        below_ids: bid,
        above_ids: aid,
    }
}

/// Builds the skin mesh.
pub fn build() -> Skin {
    let (columns, rc, lc) = columns();
    let nc = columns.len();
    let mut verts: Vec<SkinVertex> = Vec::new();
    // The crown: one vertex for all columns.
    let crown = columns.iter().map(|c| *c.above.last().expect("column")).fold(v3(0.0, 0.0, 0.0), |a, b| a + b) * (1.0 / nc as f64);
    let crown_id = push_vertex(&mut verts, v3(0.0, crown.y, crown.z), Side::Upper, 1.0, false);
    // Per column: vertex ids and parameters of the part below and above the slit.
    let mut slit = Vec::new();
    let laid: Vec<Laid> = columns.iter().enumerate().map(|(j, c)| lay_column(&mut verts, c, j > rc && j < lc, crown_id, &mut slit)).collect();
    // The corners bound the slit: record them as (same, same) at both ends.
    let rid = *laid[rc].below_ids.last().expect("corner");
    let lid = *laid[lc].below_ids.last().expect("corner");
    slit.insert(0, (rid, rid));
    slit.push((lid, lid));

    let pos: Vec<V3> = verts.iter().map(|v| v.p).collect();
    let mut tris = Vec::new();
    for j in 0..nc {
        let (a, b) = (&laid[j], &laid[(j + 1) % nc]);
        zip(&a.below_ids, &a.below_u, &b.below_ids, &b.below_u, &pos, &mut tris);
        zip(&a.above_ids, &a.above_u, &b.above_ids, &b.above_u, &pos, &mut tris);
    }
    tris.retain(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);

    let mut skin = Skin { verts, tris, slit };
    roll_lips(&mut skin);
    skin
}

/// Rolls the lip edges into the mouth and parts the lips slightly.
fn roll_lips(skin: &mut Skin) {
    for v in &mut skin.verts {
        if !v.mouth_column {
            continue;
        }
        let ax = v.p.x.abs();
        let t = (ax / MOUTH_CORNER.x).min(1.0);
        let open = (1.0 - t * t).max(0.0);
        if ax > MOUTH_CORNER.x * 1.3 {
            continue;
        }
        let s = v.s_from_lips;
        if s.abs() > 0.006 {
            continue;
        }
        // Inward push, largest at the contact line, over about 3 mm.
        let depth = 0.0030 * open.sqrt() * gauss(s / 0.0016);
        // Part the lips: 0.8 mm at the centre.
        let gap = 0.0004 * open * gauss(s / 0.0012);
        let sign = if v.side == Side::Upper { 1.0 } else { -1.0 };
        v.p = v.p + v3(0.0, sign * gap, -depth);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Arc length along a right angle of unit legs: 0, 1, 2.
    #[test]
    fn arc_lengths_add_up() {
        let pts = [v3(0.0, 0.0, 0.0), v3(1.0, 0.0, 0.0), v3(1.0, 1.0, 0.0)];
        assert_eq!(arc_lengths(&pts), vec![0.0, 1.0, 2.0]);
        assert_eq!(arc_lengths(&pts[..1]), vec![0.0]);
    }

    /// A mouth column gets its own upper-lip vertex and a slit pair; any
    /// column ends at the crown, and its parameters run from 0 to 1.
    #[test]
    fn a_mouth_column_opens_the_slit() {
        let col = Col { below: vec![v3(0.0, -2.0, 0.0), v3(0.0, -1.0, 0.0), v3(0.0, 0.0, 0.0)], above: vec![v3(0.0, 0.0, 0.0), v3(0.0, 1.0, 0.0), v3(0.0, 2.0, 0.0)] };
        let mut verts = Vec::new();
        let crown = push_vertex(&mut verts, v3(0.0, 2.0, 0.0), Side::Upper, 1.0, false);
        let mut slit = Vec::new();
        let open = lay_column(&mut verts, &col, true, crown, &mut slit);
        assert_eq!(open.below_ids, vec![1, 2, 3]);
        assert_eq!(open.above_ids, vec![4, 5, crown]);
        assert_eq!(slit, vec![(4, 3)]);
        assert_eq!(open.below_u, vec![0.0, 0.5, 1.0]);
        assert_eq!(verts[1].s_from_lips, -2.0);
        let closed = lay_column(&mut verts, &col, false, crown, &mut slit);
        assert_eq!(closed.above_ids[0], *closed.below_ids.last().unwrap());
        assert_eq!(slit.len(), 1);
    }
}
