//! Geometry shared by the rig, the deformation and the viewer: a k-d tree
//! for nearest points ([`nearest`]), the surface graph of a mesh and its
//! geodesic distances ([`graph`]), welding of coincident vertices
//! ([`weld_representatives`]) and ray picking ([`pick`]). Plain arrays in,
//! plain arrays out: this module imports nothing of the crate.

pub mod graph;
pub mod nearest;
pub mod pick;

use std::collections::HashMap;

/// For each vertex, the first vertex at the bit-identical position (the
/// welding of UV-seam duplicates; `-0.0` and `0.0` count as one).
pub fn weld_representatives(positions: &[[f32; 3]]) -> Vec<usize> {
    let mut first: HashMap<[u32; 3], usize> = HashMap::with_capacity(positions.len());
    positions.iter().enumerate().map(|(i, p)| *first.entry(p.map(|x| if x == 0.0 { 0 } else { x.to_bits() })).or_insert(i)).collect()
}
