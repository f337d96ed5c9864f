//! A small CPU preview renderer: z-buffered triangles, a perspective camera
//! orbiting the mesh, a warm key light, a cool fill, a rim light and soft
//! Blinn-Phong specular, per-primitive base colour times vertex colour,
//! supersampled and written as an 8-bit sRGB PNG. It needs no GPU, so tests
//! and the CLI can look at meshes anywhere.

use crate::image::Image;
use crate::mesh::CpuMesh;

/// Camera and image settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewOptions {
    pub width: u32,
    pub height: u32,
    /// Camera azimuth in degrees about +Y: 0 looks at the face from +Z;
    /// positive moves the camera towards the subject's left (+X).
    pub yaw_deg: f32,
    /// Camera elevation in degrees (positive looks down from above).
    pub pitch_deg: f32,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f32,
    /// Point looked at (mesh frame, metres); default: the centre of the bounds.
    pub target_m: Option<[f32; 3]>,
    /// Camera distance from the target; default: fits the bounding sphere.
    pub distance_m: Option<f32>,
    /// Background colour, sRGB in [0, 1].
    pub background: [f32; 3],
    /// Samples per pixel along each axis (1 = no anti-aliasing).
    pub supersample: u32,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        PreviewOptions {
            width: 512,
            height: 512,
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            fov_y_deg: 25.0,
            target_m: None,
            distance_m: None,
            background: [0.93, 0.93, 0.92],
            supersample: 2,
        }
    }
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn norm(a: [f32; 3]) -> [f32; 3] {
    crate::mesh::normalize_or(a, [0.0, 0.0, 1.0])
}
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}
fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 { c * 12.92 } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

struct Light {
    dir: [f32; 3],
    color: [f32; 3],
}

/// Renders the mesh (its neutral shape; morph first with
/// [`CpuMesh::apply_morph_weights`]) into an image.
pub fn render(mesh: &CpuMesh, opts: &PreviewOptions) -> Image {
    let ss = opts.supersample.clamp(1, 4);
    let (w, h) = (opts.width.max(1) * ss, opts.height.max(1) * ss);
    let bounds = mesh.bounds();
    let target = opts.target_m.or(bounds.map(|b| b.center())).unwrap_or([0.0; 3]);
    let radius = bounds.map(|b| 0.5 * dot(b.size(), b.size()).sqrt()).unwrap_or(1.0).max(1e-6);
    let fov = opts.fov_y_deg.clamp(1.0, 150.0).to_radians();
    let aspect = w as f32 / h as f32;
    let half = (fov * 0.5).tan();
    let fit = radius / (half * aspect.min(1.0)).atan().sin() * 1.02;
    let dist = opts.distance_m.unwrap_or(fit);
    let (yaw, pitch) = (opts.yaw_deg.to_radians(), opts.pitch_deg.to_radians());
    let eye_dir = [yaw.sin() * pitch.cos(), pitch.sin(), yaw.cos() * pitch.cos()];
    let eye = [target[0] + dist * eye_dir[0], target[1] + dist * eye_dir[1], target[2] + dist * eye_dir[2]];
    let fwd = norm([-eye_dir[0], -eye_dir[1], -eye_dir[2]]);
    let right = norm(cross(fwd, [0.0, 1.0, 0.0]));
    let up = cross(right, fwd);
    let focal = 0.5 * h as f32 / half;
    let near = dist * 0.01;

    // Lights fixed to the camera: key from upper left, fill from the right, rim from behind.
    let cam = |x: f32, y: f32, z: f32| norm([
        x * right[0] + y * up[0] - z * fwd[0],
        x * right[1] + y * up[1] - z * fwd[1],
        x * right[2] + y * up[2] - z * fwd[2],
    ]);
    let lights = [
        Light { dir: cam(-0.55, 0.6, 0.75), color: [1.0, 0.96, 0.9] },
        Light { dir: cam(0.8, 0.1, 0.5), color: [0.28, 0.31, 0.36] },
        Light { dir: cam(0.3, 0.5, -0.8), color: [0.25, 0.25, 0.25] },
    ];
    let ambient = [0.16, 0.16, 0.18];

    let bg = opts.background.map(srgb_to_linear);
    let mut color = vec![bg; (w * h) as usize];
    let mut depth = vec![f32::INFINITY; (w * h) as usize];

    for p in &mesh.primitives {
        let n = p.positions_m.len();
        // Camera-space positions and screen coordinates.
        let mut scr = Vec::with_capacity(n);
        for q in &p.positions_m {
            let d = [q[0] - eye[0], q[1] - eye[1], q[2] - eye[2]];
            let (x, y, z) = (dot(d, right), dot(d, up), dot(d, fwd));
            scr.push([0.5 * w as f32 + focal * x / z, 0.5 * h as f32 - focal * y / z, z]);
        }
        let base = p.material.base_color;
        let rough = p.material.roughness.clamp(0.05, 1.0);
        let shininess = (2.0 / (rough * rough * rough * rough) - 2.0).clamp(4.0, 400.0);
        let spec_strength = 0.25 * (1.0 - rough).max(0.05) + 0.03;
        for t in p.indices.chunks_exact(3) {
            let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
            if a >= n || b >= n || c >= n {
                continue;
            }
            let (sa, sb, sc) = (scr[a], scr[b], scr[c]);
            if sa[2] < near || sb[2] < near || sc[2] < near {
                continue;
            }
            let area = (sb[0] - sa[0]) * (sc[1] - sa[1]) - (sb[1] - sa[1]) * (sc[0] - sa[0]);
            if area.abs() < 1e-12 {
                continue;
            }
            let minx = sa[0].min(sb[0]).min(sc[0]).floor().max(0.0) as i64;
            let maxx = sa[0].max(sb[0]).max(sc[0]).ceil().min(w as f32 - 1.0) as i64;
            let miny = sa[1].min(sb[1]).min(sc[1]).floor().max(0.0) as i64;
            let maxy = sa[1].max(sb[1]).max(sc[1]).ceil().min(h as f32 - 1.0) as i64;
            if minx > maxx || miny > maxy {
                continue;
            }
            let inv = [1.0 / sa[2], 1.0 / sb[2], 1.0 / sc[2]];
            let na = p.normals.get(a).copied().unwrap_or([0.0, 0.0, 1.0]);
            let nb = p.normals.get(b).copied().unwrap_or([0.0, 0.0, 1.0]);
            let nc = p.normals.get(c).copied().unwrap_or([0.0, 0.0, 1.0]);
            let white = [1.0f32; 4];
            let (ca, cb, cc) = match &p.colors {
                Some(cs) => (cs[a], cs[b], cs[c]),
                None => (white, white, white),
            };
            for py in miny..=maxy {
                for px in minx..=maxx {
                    let (fx, fy) = (px as f32 + 0.5, py as f32 + 0.5);
                    let w0 = ((sb[0] - fx) * (sc[1] - fy) - (sb[1] - fy) * (sc[0] - fx)) / area;
                    let w1 = ((sc[0] - fx) * (sa[1] - fy) - (sc[1] - fy) * (sa[0] - fx)) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < -1e-6 || w1 < -1e-6 || w2 < -1e-6 {
                        continue;
                    }
                    // Perspective-correct weights.
                    let iz = w0 * inv[0] + w1 * inv[1] + w2 * inv[2];
                    let z = 1.0 / iz;
                    let idx = (py as u32 * w + px as u32) as usize;
                    if z >= depth[idx] {
                        continue;
                    }
                    depth[idx] = z;
                    let (b0, b1, b2) = (w0 * inv[0] * z, w1 * inv[1] * z, w2 * inv[2] * z);
                    let mut nrm = norm([
                        b0 * na[0] + b1 * nb[0] + b2 * nc[0],
                        b0 * na[1] + b1 * nb[1] + b2 * nc[1],
                        b0 * na[2] + b1 * nb[2] + b2 * nc[2],
                    ]);
                    let pos = [
                        b0 * p.positions_m[a][0] + b1 * p.positions_m[b][0] + b2 * p.positions_m[c][0],
                        b0 * p.positions_m[a][1] + b1 * p.positions_m[b][1] + b2 * p.positions_m[c][1],
                        b0 * p.positions_m[a][2] + b1 * p.positions_m[b][2] + b2 * p.positions_m[c][2],
                    ];
                    let view = norm([eye[0] - pos[0], eye[1] - pos[1], eye[2] - pos[2]]);
                    if dot(nrm, view) < 0.0 {
                        // Seen from behind: light the face we see.
                        nrm = [-nrm[0], -nrm[1], -nrm[2]];
                    }
                    let albedo = [0, 1, 2].map(|k| base[k] * (b0 * ca[k] + b1 * cb[k] + b2 * cc[k]));
                    let mut rgb = [0, 1, 2].map(|k| albedo[k] * ambient[k]);
                    for l in &lights {
                        let ndl = dot(nrm, l.dir);
                        if ndl <= 0.0 {
                            continue;
                        }
                        let half_v = norm([l.dir[0] + view[0], l.dir[1] + view[1], l.dir[2] + view[2]]);
                        let spec = spec_strength * dot(nrm, half_v).max(0.0).powf(shininess) * (shininess + 8.0) / 64.0;
                        for k in 0..3 {
                            rgb[k] += l.color[k] * (albedo[k] * ndl + spec * ndl.sqrt());
                        }
                    }
                    color[idx] = rgb;
                }
            }
        }
    }

    // Box-filter the supersamples and encode as sRGB.
    let (ow, oh) = (w / ss, h / ss);
    let mut rgb = Vec::with_capacity((ow * oh * 3) as usize);
    let inv = 1.0 / (ss * ss) as f32;
    for y in 0..oh {
        for x in 0..ow {
            let mut acc = [0.0f32; 3];
            for sy in 0..ss {
                for sx in 0..ss {
                    let c = color[((y * ss + sy) * w + x * ss + sx) as usize];
                    for k in 0..3 {
                        // Soft shoulder so that highlights do not clip hard.
                        acc[k] += c[k] / (1.0 + 0.15 * c[k]);
                    }
                }
            }
            for a in acc {
                rgb.push((linear_to_srgb(a * inv * 1.15) * 255.0 + 0.5) as u8);
            }
        }
    }
    Image::from_rgb(ow, oh, &rgb)
}
