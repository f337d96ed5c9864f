// GPU deformation (appended to face.wgsl where the adapter has vertex-stage
// storage buffers): the neutral position plus a weighted sum of marker
// displacements. Per vertex: `influences` (marker, weight) pairs; per pane
// and marker: a displacement (m).

@group(1) @binding(1) var<storage, read> influence: array<vec2<f32>>;
@group(1) @binding(2) var<storage, read> displacement: array<vec4<f32>>;

fn deformed(v: VertexIn) -> vec3<f32> {
    var p = v.position;
    if (material.params.w > 0.5) {
        let n = material.deform.y;
        let base = material.deform.z * material.deform.x;
        for (var i = 0u; i < n; i = i + 1u) {
            let iw = influence[v.index * n + i];
            p = p + iw.y * displacement[base + u32(iw.x)].xyz;
        }
    }
    return p;
}
