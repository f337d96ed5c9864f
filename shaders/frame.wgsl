// The per-frame uniforms and the colour output shared by face.wgsl and
// markers.wgsl (prepended to both by src/render/pipelines.rs).

// Keep in sync with `FrameUniforms` in src/render/pipelines.rs.
struct Frame {
    view_proj: mat4x4<f32>,
    camera_pos: vec4<f32>,
    key_dir: vec4<f32>,      // towards the light, w unused
    key_color: vec4<f32>,
    fill_dir: vec4<f32>,
    fill_color: vec4<f32>,
    ambient: vec4<f32>,
    // x: line depth offset (clip space), y: marker depth pull (m),
    // z: 1 = encode sRGB here (a plain Rgba8Unorm target), 0 = the target does, w unused
    params: vec4<f32>,
    // The cut-away: x: 1 = on, y: the plane's x (m), z: the side removed
    // (+1: x > plane, -1: x < plane), w unused.
    cut: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;

// Linear light to the sRGB transfer curve (IEC 61966-2-1).
fn srgb_encode(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    let low = x * 12.92;
    let high = 1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - vec3<f32>(0.055);
    return select(high, low, x <= vec3<f32>(0.0031308));
}

// A fragment's colour from linear light, encoded where the target does not.
fn output(linear: vec3<f32>) -> vec4<f32> {
    if (frame.params.z > 0.5) {
        return vec4<f32>(srgb_encode(linear), 1.0);
    }
    return vec4<f32>(linear, 1.0);
}
