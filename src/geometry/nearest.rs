//! A small static k-d tree for nearest-vertex queries (marker snapping,
//! the cloud alignment's closest points, attaching teeth and eyes to the
//! skin). Built once, queried allocation-free.

/// A balanced k-d tree over 3D points, stored implicitly: the node of a
/// range `lo..hi` is its middle element, split on the axis of largest extent.
#[derive(Debug, Clone)]
pub(crate) struct KdTree {
    /// Points in tree order.
    pts: Vec<[f32; 3]>,
    /// Caller ids of `pts`.
    ids: Vec<u32>,
    /// Split axis of the node at each position.
    axis: Vec<u8>,
}

impl KdTree {
    /// A tree over `points[i]` for every `i` in `ids`.
    pub(crate) fn new(points: &[[f32; 3]], ids: impl IntoIterator<Item = u32>) -> KdTree {
        let mut order: Vec<u32> = ids.into_iter().filter(|&i| (i as usize) < points.len()).collect();
        let mut axis = vec![0u8; order.len()];
        build(points, &mut order, &mut axis);
        let pts = order.iter().map(|&i| points[i as usize]).collect();
        KdTree { pts, ids: order, axis }
    }

    /// The id of the point nearest to `p` and its squared distance; `None`
    /// when the tree is empty. Ties go to the point met first.
    pub(crate) fn nearest(&self, p: [f32; 3]) -> Option<(u32, f32)> {
        if self.pts.is_empty() {
            return None;
        }
        let mut best = (0usize, f32::INFINITY);
        self.search(p, 0, self.pts.len(), &mut best);
        Some((self.ids[best.0], best.1))
    }

    fn search(&self, p: [f32; 3], lo: usize, hi: usize, best: &mut (usize, f32)) {
        if lo >= hi {
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let q = self.pts[mid];
        let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
        if d2 < best.1 {
            *best = (mid, d2);
        }
        let a = self.axis[mid] as usize;
        let diff = p[a] - q[a];
        let (first, second) = if diff < 0.0 { ((lo, mid), (mid + 1, hi)) } else { ((mid + 1, hi), (lo, mid)) };
        self.search(p, first.0, first.1, best);
        if diff * diff < best.1 {
            self.search(p, second.0, second.1, best);
        }
    }
}

fn build(points: &[[f32; 3]], order: &mut [u32], axis: &mut [u8]) {
    if order.len() <= 1 {
        return;
    }
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for &i in order.iter() {
        let p = points[i as usize];
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let a = (0..3).max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y]))).unwrap_or(0);
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&x, &y| points[x as usize][a].total_cmp(&points[y as usize][a]));
    axis[mid] = a as u8;
    let (left, right) = order.split_at_mut(mid);
    let (laxis, raxis) = axis.split_at_mut(mid);
    build(points, left, laxis);
    build(points, &mut right[1..], &mut raxis[1..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force() {
        // A deterministic scatter.
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 33) as f32 / (1u64 << 31) as f32) - 0.5
        };
        let pts: Vec<[f32; 3]> = (0..2000).map(|_| [rnd(), rnd(), rnd()]).collect();
        let tree = KdTree::new(&pts, (0..pts.len() as u32).filter(|i| i % 3 != 0));
        for _ in 0..200 {
            let q = [rnd(), rnd(), rnd()];
            let (i, d2) = tree.nearest(q).unwrap();
            let brute = (0..pts.len())
                .filter(|i| i % 3 != 0)
                .map(|i| (i, (0..3).map(|k| (pts[i][k] - q[k]).powi(2)).sum::<f32>()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert_eq!(d2, brute.1);
            assert_eq!((0..3).map(|k| (pts[i as usize][k] - q[k]).powi(2)).sum::<f32>(), brute.1);
        }
        assert!(KdTree::new(&pts, []).nearest([0.0; 3]).is_none());
    }
}
