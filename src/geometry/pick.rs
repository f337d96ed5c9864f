//! Picking on a mesh: the nearest triangle a ray hits (Möller & Trumbore
//! 1997, both faces), and the vertex of that triangle nearest the hit, which
//! is where the viewer drops a dragged marker.

/// Where a ray hits a triangle list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Triangle index (its corners are `indices[3 t..3 t + 3]`).
    pub triangle: usize,
    /// Distance along the (unit) ray, metres.
    pub distance_m: f32,
    /// The hit point.
    pub point_m: [f32; 3],
    /// The corner of the hit triangle nearest the hit point.
    pub nearest_vertex: usize,
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The ray parameter where `origin + t dir` crosses triangle (a, b, c), with
/// the barycentric (u, v) of b and c; `None` when it misses or lies behind.
pub fn ray_triangle(origin: [f32; 3], dir: [f32; 3], a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> Option<(f32, f32, f32)> {
    let (e1, e2) = (sub(b, a), sub(c, a));
    let p = cross(dir, e2);
    let det = dot(e1, p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub(origin, a);
    let u = dot(s, p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = cross(s, e1);
    let v = dot(dir, q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = dot(e2, q) * inv;
    (t > 0.0).then_some((t, u, v))
}

/// The nearest triangle of `positions`/`indices` (a triangle list) that the
/// ray from `origin` along unit `dir` hits, and its corner nearest the hit.
pub fn ray_mesh(positions: &[[f32; 3]], indices: &[u32], origin: [f32; 3], dir: [f32; 3]) -> Option<RayHit> {
    let mut best: Option<(usize, f32)> = None;
    for (t, tri) in indices.chunks_exact(3).enumerate() {
        let [a, b, c] = [0, 1, 2].map(|k| positions.get(tri[k] as usize).copied());
        let (Some(a), Some(b), Some(c)) = (a, b, c) else { continue };
        if let Some((d, _, _)) = ray_triangle(origin, dir, a, b, c) {
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((t, d));
            }
        }
    }
    let (triangle, distance_m) = best?;
    let point_m = [0, 1, 2].map(|k| origin[k] + distance_m * dir[k]);
    let corners = &indices[3 * triangle..3 * triangle + 3];
    let nearest_vertex = corners
        .iter()
        .map(|&v| v as usize)
        .min_by(|&x, &y| {
            let (dx, dy) = (sub(positions[x], point_m), sub(positions[y], point_m));
            dot(dx, dx).total_cmp(&dot(dy, dy))
        })
        .expect("three corners");
    Some(RayHit { triangle, distance_m, point_m, nearest_vertex })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_hits_the_nearer_of_two_triangles_and_snaps_to_its_nearest_corner() {
        // Two unit right triangles facing +Z at z = 0 and z = -1.
        let pos = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0]];
        let idx = [3, 4, 5, 0, 1, 2];
        let hit = ray_mesh(&pos, &idx, [0.2, 0.1, 5.0], [0.0, 0.0, -1.0]).unwrap();
        assert_eq!(hit.triangle, 1);
        assert!((hit.distance_m - 5.0).abs() < 1e-6);
        assert_eq!(hit.nearest_vertex, 0);
        assert_eq!(ray_mesh(&pos, &idx, [0.1, 0.8, 5.0], [0.0, 0.0, -1.0]).unwrap().nearest_vertex, 2);
        // Outside both; pointing away.
        assert!(ray_mesh(&pos, &idx, [0.8, 0.8, 5.0], [0.0, 0.0, -1.0]).is_none());
        assert!(ray_mesh(&pos, &idx, [0.2, 0.1, 5.0], [0.0, 0.0, 1.0]).is_none());
        // From behind, the back face is hit too (the nearer one first).
        let back = ray_mesh(&pos, &idx, [0.2, 0.1, -5.0], [0.0, 0.0, 1.0]).unwrap();
        assert_eq!((back.triangle, back.nearest_vertex), (0, 3));
        assert!((back.distance_m - 4.0).abs() < 1e-6);
    }
}
