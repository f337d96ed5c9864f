// The lit face: key and fill lights, ambient, a soft Blinn-Phong specular.
// Positions and normals come per vertex (deformed on the CPU) or, with GPU
// deformation, the neutral ones plus a weighted sum of marker displacements
// read from storage buffers. The module is frame.wgsl + this file + one of
// face_deform_gpu.wgsl (adapters with vertex-stage storage buffers) or
// face_deform_cpu.wgsl (the others, GLES 3 among them), which define
// `deformed()` and the material's storage bindings; src/render/pipelines.rs
// puts them together.

// Keep in sync with `MaterialUniforms` in src/render/pipelines.rs.
struct Material {
    base_color: vec4<f32>,
    // x: roughness, y: specular strength, z: 1 if vertex colours are used, w: 1 if deform on GPU
    params: vec4<f32>,
    // x: markers (displacement rows per pane), y: influences per vertex, z: pane index
    deform: vec4<u32>,
};

@group(1) @binding(0) var<uniform> material: Material;

struct VertexIn {
    @builtin(vertex_index) index: u32,
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let p = deformed(v);
    out.clip = frame.view_proj * vec4<f32>(p, 1.0);
    out.world = p;
    out.normal = v.normal;
    out.color = v.color;
    return out;
}

fn light(n: vec3<f32>, view: vec3<f32>, dir: vec3<f32>, color: vec3<f32>, rough: f32, spec: f32) -> vec3<f32> {
    let l = normalize(dir);
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + view);
    let shininess = mix(64.0, 4.0, rough);
    let s = spec * pow(max(dot(n, h), 0.0), shininess) * step(0.0, dot(n, l));
    return color * diffuse + color * s;
}

// The cut-away view: every part of the head loses the half beyond the
// midsagittal plane on the camera's side, so the mouth is seen in section.
fn cut_away(world: vec3<f32>) {
    if (frame.cut.x > 0.5 && (world.x - frame.cut.y) * frame.cut.z > 0.0) {
        discard;
    }
}

// The whole face. No `discard` in this entry point: a shader that may
// discard makes a software rasteriser (llvmpipe, lavapipe) test depth only
// after shading, so every hidden fragment (the teeth, the gums, the back of
// the head) would be shaded; `fs_cut` is the cut-away's.
@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return shade(in, front);
}

@fragment
fn fs_cut(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    cut_away(in.world);
    return shade(in, front);
}

fn shade(in: VertexOut, front: bool) -> vec4<f32> {
    var n = normalize(in.normal);
    if (!front) {
        n = -n;
    }
    let view = normalize(frame.camera_pos.xyz - in.world);
    var albedo = material.base_color.rgb;
    if (material.params.z > 0.5) {
        albedo = albedo * in.color.rgb;
    }
    // In the cut-away, the inside of the far half (back faces) is shaded
    // darker, so that it does not read as the outside of a whole head.
    if (frame.cut.x > 0.5 && !front) {
        albedo = albedo * 0.62;
    }
    let rough = material.params.x;
    let spec = material.params.y;
    let lit = frame.ambient.rgb
        + light(n, view, frame.key_dir.xyz, frame.key_color.rgb, rough, spec)
        + light(n, view, frame.fill_dir.xyz, frame.fill_color.rgb, rough, spec * 0.5);
    return output(albedo * lit);
}

// Wireframe: the same vertices drawn as lines, pulled slightly towards the
// camera so they win the depth test against their own triangles.
@vertex
fn vs_lines(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let p = deformed(v);
    var clip = frame.view_proj * vec4<f32>(p, 1.0);
    clip.z = clip.z - frame.params.x * clip.w;
    out.clip = clip;
    out.world = p;
    out.normal = v.normal;
    out.color = v.color;
    return out;
}

@fragment
fn fs_lines(in: VertexOut) -> @location(0) vec4<f32> {
    return output(vec3<f32>(0.30, 0.25, 0.24));
}

@fragment
fn fs_lines_cut(in: VertexOut) -> @location(0) vec4<f32> {
    cut_away(in.world);
    return output(vec3<f32>(0.30, 0.25, 0.24));
}
