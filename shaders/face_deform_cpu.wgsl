// No GPU deformation (appended to face.wgsl where the adapter has no
// vertex-stage storage buffers, e.g. GLES 3): positions arrive deformed on
// the CPU.

fn deformed(v: VertexIn) -> vec3<f32> {
    return v.position;
}
