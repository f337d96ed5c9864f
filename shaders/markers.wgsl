// Marker clouds as instanced camera-facing billboards: a shaded sphere
// (filled) or a thick ring, coloured by source. Prepended with frame.wgsl.

struct Instance {
    @location(0) center: vec3<f32>,
    @location(1) radius: f32,
    @location(2) color: vec4<f32>,
    // x: 0 filled sphere, 1 ring
    @location(3) style: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) color: vec4<f32>,
    @location(2) style: vec4<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) index: u32, inst: Instance) -> VertexOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let c = corners[index];
    let to_cam = normalize(frame.camera_pos.xyz - inst.center);
    let right = normalize(cross(vec3<f32>(0.0, 1.0, 0.0), to_cam));
    let up = cross(to_cam, right);
    // Pulled towards the camera so that a marker on the skin is not hidden by it.
    let center = inst.center + to_cam * (frame.params.y + inst.radius);
    let p = center + (right * c.x + up * c.y) * inst.radius;
    var out: VertexOut;
    out.clip = frame.view_proj * vec4<f32>(p, 1.0);
    out.uv = c;
    out.color = inst.color;
    out.style = inst.style;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let r2 = dot(in.uv, in.uv);
    if (r2 > 1.0) {
        discard;
    }
    if (in.style.x > 0.5) {
        // Ring: the outer 40% of the radius.
        if (r2 < 0.36) {
            discard;
        }
        return output(in.color.rgb);
    }
    // Sphere shading from the key light's side.
    let n = vec3<f32>(in.uv.x, in.uv.y, sqrt(1.0 - r2));
    let shade = 0.55 + 0.45 * max(dot(n, normalize(vec3<f32>(-0.4, 0.5, 0.8))), 0.0);
    return output(in.color.rgb * shade + vec3<f32>(0.12) * pow(max(n.z, 0.0), 8.0));
}
