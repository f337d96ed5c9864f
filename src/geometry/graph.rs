//! The surface graph of one primitive: welded vertices (UV-seam duplicates
//! at bit-identical positions become one node) joined by the triangle edges,
//! weighted by edge length, and truncated Dijkstra over it (graph geodesics).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::geometry::weld_representatives;

/// Welded vertices and their edge adjacency (CSR).
#[derive(Debug, Clone)]
pub(crate) struct SurfaceGraph {
    /// Node of each vertex.
    pub node_of: Vec<u32>,
    /// Number of nodes.
    pub nodes: usize,
    /// Neutral position of each node.
    pub node_pos: Vec<[f64; 3]>,
    adj_start: Vec<u32>,
    adj: Vec<(u32, f64)>,
}

impl SurfaceGraph {
    /// The graph of a triangle list (indices out of range are skipped).
    pub(crate) fn new(positions: &[[f32; 3]], indices: &[u32]) -> SurfaceGraph {
        let reps = weld_representatives(positions);
        let mut node_of = vec![0u32; positions.len()];
        let mut node_pos = Vec::new();
        let mut rep_node = vec![u32::MAX; positions.len()];
        for (v, &r) in reps.iter().enumerate() {
            if rep_node[r] == u32::MAX {
                rep_node[r] = node_pos.len() as u32;
                node_pos.push(positions[r].map(f64::from));
            }
            node_of[v] = rep_node[r];
        }
        let nodes = node_pos.len();
        let n = positions.len();
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(indices.len() * 2);
        for t in indices.chunks_exact(3) {
            if t.iter().any(|&i| i as usize >= n) {
                continue;
            }
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (a, b) = (node_of[a as usize], node_of[b as usize]);
                if a != b {
                    edges.push((a, b));
                    edges.push((b, a));
                }
            }
        }
        edges.sort_unstable();
        edges.dedup();
        let mut adj_start = vec![0u32; nodes + 1];
        for &(a, _) in &edges {
            adj_start[a as usize + 1] += 1;
        }
        for i in 0..nodes {
            adj_start[i + 1] += adj_start[i];
        }
        let adj = edges
            .iter()
            .map(|&(a, b)| {
                let (p, q) = (node_pos[a as usize], node_pos[b as usize]);
                (b, ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
            })
            .collect();
        SurfaceGraph { node_of, nodes, node_pos, adj_start, adj }
    }

    fn neighbours(&self, node: u32) -> &[(u32, f64)] {
        &self.adj[self.adj_start[node as usize] as usize..self.adj_start[node as usize + 1] as usize]
    }

    /// Graph distances from `source` to every node closer than `radius`,
    /// as (node, distance) in order of distance.
    pub(crate) fn within(&self, source: u32, radius: f64) -> Vec<(u32, f64)> {
        let mut dist = vec![f64::INFINITY; self.nodes];
        let mut done = vec![false; self.nodes];
        let mut heap = BinaryHeap::new();
        let mut out = Vec::new();
        dist[source as usize] = 0.0;
        heap.push(Item(0.0, source));
        while let Some(Item(d, v)) = heap.pop() {
            if done[v as usize] {
                continue;
            }
            done[v as usize] = true;
            out.push((v, d));
            for &(u, len) in self.neighbours(v) {
                let nd = d + len;
                if nd < radius && nd < dist[u as usize] {
                    dist[u as usize] = nd;
                    heap.push(Item(nd, u));
                }
            }
        }
        out
    }
}

/// A min-heap entry (distance, node).
#[derive(PartialEq)]
struct Item(f64, u32);

impl Eq for Item {}

impl PartialOrd for Item {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Item {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then_with(|| other.1.cmp(&self.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welds_and_measures() {
        // Two triangles of a unit square, the diagonal's ends duplicated (a seam).
        let pos = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let g = SurfaceGraph::new(&pos, &[0, 1, 2, 3, 4, 5]);
        assert_eq!(g.nodes, 4);
        assert_eq!(g.node_of[3], g.node_of[0]);
        let d = g.within(g.node_of[1], 10.0);
        let far = d.iter().find(|(n, _)| *n == g.node_of[5]).unwrap().1;
        // 1 -> 0 -> 5 or 1 -> 2 -> 5 (the diagonal does not join 1 and 5).
        assert!((far - 2.0).abs() < 1e-12);
        assert_eq!(g.within(g.node_of[1], 1.5).len(), 3);
    }
}
