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
    let cam = Camera::new(mesh, opts, w, h);
    let lights = cam.lights();
    let mut canvas = Canvas { w, h, color: vec![opts.background.map(srgb_to_linear); (w * h) as usize], depth: vec![f32::INFINITY; (w * h) as usize] };
    for p in &mesh.primitives {
        let n = p.positions_m.len();
        // Camera-space positions and screen coordinates.
        let scr: Vec<[f32; 3]> = p.positions_m.iter().map(|&q| cam.project(q)).collect();
        let shading = Shading::of(&p.material);
        for t in p.indices.chunks_exact(3) {
            let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
            if a >= n || b >= n || c >= n {
                continue;
            }
            let (sa, sb, sc) = (scr[a], scr[b], scr[c]);
            if sa[2] < cam.near || sb[2] < cam.near || sc[2] < cam.near {
                continue;
            }
            canvas.triangle(p, [a, b, c], [sa, sb, sc], &|nrm, pos, col| shading.shade(nrm, pos, col, cam.eye, &lights));
        }
    }
    canvas.resolve(ss)
}

/// The orbit camera of a preview, framing the mesh's bounding sphere.
struct Camera {
    eye: [f32; 3],
    fwd: [f32; 3],
    right: [f32; 3],
    up: [f32; 3],
    focal: f32,
    near: f32,
    w: u32,
    h: u32,
}

impl Camera {
    fn new(mesh: &CpuMesh, opts: &PreviewOptions, w: u32, h: u32) -> Camera {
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
        Camera { eye, fwd, right, up, focal: 0.5 * h as f32 / half, near: dist * 0.01, w, h }
    }

    /// Pixel x, y (y down) and camera depth of a mesh point.
    fn project(&self, q: [f32; 3]) -> [f32; 3] {
        let d = [q[0] - self.eye[0], q[1] - self.eye[1], q[2] - self.eye[2]];
        let (x, y, z) = (dot(d, self.right), dot(d, self.up), dot(d, self.fwd));
        [0.5 * self.w as f32 + self.focal * x / z, 0.5 * self.h as f32 - self.focal * y / z, z]
    }

    /// Lights fixed to the camera: key from upper left, fill from the right, rim from behind.
    fn lights(&self) -> [Light; 3] {
        let (right, up, fwd) = (self.right, self.up, self.fwd);
        let cam = |x: f32, y: f32, z: f32| norm([
            x * right[0] + y * up[0] - z * fwd[0],
            x * right[1] + y * up[1] - z * fwd[1],
            x * right[2] + y * up[2] - z * fwd[2],
        ]);
        [
            Light { dir: cam(-0.55, 0.6, 0.75), color: [1.0, 0.96, 0.9] },
            Light { dir: cam(0.8, 0.1, 0.5), color: [0.28, 0.31, 0.36] },
            Light { dir: cam(0.3, 0.5, -0.8), color: [0.25, 0.25, 0.25] },
        ]
    }
}

const AMBIENT: [f32; 3] = [0.16, 0.16, 0.18];

/// Blinn-Phong parameters of a material.
struct Shading {
    base: [f32; 4],
    shininess: f32,
    spec_strength: f32,
}

impl Shading {
    fn of(m: &crate::mesh::Material) -> Shading {
        let rough = m.roughness.clamp(0.05, 1.0);
        let shininess = (2.0 / (rough * rough * rough * rough) - 2.0).clamp(4.0, 400.0);
        Shading { base: m.base_color, shininess, spec_strength: 0.25 * (1.0 - rough).max(0.05) + 0.03 }
    }

    /// Linear RGB of a surface point (unit normal, position, vertex colour) seen from `eye`.
    fn shade(&self, nrm: [f32; 3], pos: [f32; 3], col: [f32; 3], eye: [f32; 3], lights: &[Light]) -> [f32; 3] {
        let mut nrm = nrm;
        let view = norm([eye[0] - pos[0], eye[1] - pos[1], eye[2] - pos[2]]);
        if dot(nrm, view) < 0.0 {
            // Seen from behind: light the face we see.
            nrm = [-nrm[0], -nrm[1], -nrm[2]];
        }
        let albedo = [0, 1, 2].map(|k| self.base[k] * col[k]);
        let mut rgb = [0, 1, 2].map(|k| albedo[k] * AMBIENT[k]);
        for l in lights {
            let ndl = dot(nrm, l.dir);
            if ndl <= 0.0 {
                continue;
            }
            let half_v = norm([l.dir[0] + view[0], l.dir[1] + view[1], l.dir[2] + view[2]]);
            let spec = self.spec_strength * dot(nrm, half_v).max(0.0).powf(self.shininess) * (self.shininess + 8.0) / 64.0;
            for k in 0..3 {
                rgb[k] += l.color[k] * (albedo[k] * ndl + spec * ndl.sqrt());
            }
        }
        rgb
    }
}

/// The supersampled linear colour and depth buffers.
struct Canvas {
    w: u32,
    h: u32,
    color: Vec<[f32; 3]>,
    depth: Vec<f32>,
}

/// Shades one pixel from its (unit normal, position, vertex colour).
type Shader<'a> = dyn Fn([f32; 3], [f32; 3], [f32; 3]) -> [f32; 3] + 'a;

impl Canvas {
    /// Rasterises triangle `v` of `p` (screen corners `s`) with a depth
    /// test and perspective-correct attributes.
    fn triangle(&mut self, p: &crate::mesh::Primitive, v: [usize; 3], s: [[f32; 3]; 3], shade: &Shader) {
        let (w, h) = (self.w, self.h);
        let [sa, sb, sc] = s;
        let area = (sb[0] - sa[0]) * (sc[1] - sa[1]) - (sb[1] - sa[1]) * (sc[0] - sa[0]);
        if area.abs() < 1e-12 {
            return;
        }
        let minx = sa[0].min(sb[0]).min(sc[0]).floor().max(0.0) as i64;
        let maxx = sa[0].max(sb[0]).max(sc[0]).ceil().min(w as f32 - 1.0) as i64;
        let miny = sa[1].min(sb[1]).min(sc[1]).floor().max(0.0) as i64;
        let maxy = sa[1].max(sb[1]).max(sc[1]).ceil().min(h as f32 - 1.0) as i64;
        if minx > maxx || miny > maxy {
            return;
        }
        let inv = [1.0 / sa[2], 1.0 / sb[2], 1.0 / sc[2]];
        let nv = v.map(|i| p.normals.get(i).copied().unwrap_or([0.0, 0.0, 1.0]));
        let cv = v.map(|i| p.colors.as_ref().map_or([1.0f32; 4], |cs| cs[i]));
        let pv = v.map(|i| p.positions_m[i]);
        let mix = |b: [f32; 3], a: [[f32; 3]; 3]| [0, 1, 2].map(|k| b[0] * a[0][k] + b[1] * a[1][k] + b[2] * a[2][k]);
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
                if z >= self.depth[idx] {
                    continue;
                }
                self.depth[idx] = z;
                let b = [w0 * inv[0] * z, w1 * inv[1] * z, w2 * inv[2] * z];
                let col = [0, 1, 2].map(|k| b[0] * cv[0][k] + b[1] * cv[1][k] + b[2] * cv[2][k]);
                self.color[idx] = shade(norm(mix(b, nv)), mix(b, pv), col);
            }
        }
    }

    /// Box-filters the `ss`² supersamples and encodes as sRGB.
    fn resolve(&self, ss: u32) -> Image {
        let (w, ow, oh) = (self.w, self.w / ss, self.h / ss);
        let mut rgb = Vec::with_capacity((ow * oh * 3) as usize);
        let inv = 1.0 / (ss * ss) as f32;
        for y in 0..oh {
            for x in 0..ow {
                let mut acc = [0.0f32; 3];
                for sy in 0..ss {
                    for sx in 0..ss {
                        let c = self.color[((y * ss + sy) * w + x * ss + sx) as usize];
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The orbit target lands at the image centre at the camera distance;
    /// a point right of it (from the front) lands right of the centre.
    #[test]
    fn the_camera_looks_at_its_target() {
        let opts = PreviewOptions { target_m: Some([0.1, 0.2, 0.3]), distance_m: Some(0.5), ..Default::default() };
        let cam = Camera::new(&CpuMesh::default(), &opts, 200, 100);
        let c = cam.project([0.1, 0.2, 0.3]);
        assert!((c[0] - 100.0).abs() < 1e-4 && (c[1] - 50.0).abs() < 1e-4 && (c[2] - 0.5).abs() < 1e-6, "{c:?}");
        let r = cam.project([0.2, 0.25, 0.3]);
        assert!(r[0] > 100.0 && r[1] < 50.0, "{r:?}");
        assert!((cam.near - 0.005).abs() < 1e-9);
    }

    /// A uniform linear colour resolves to the same sRGB byte everywhere;
    /// zero light is black whatever the supersampling.
    #[test]
    fn resolve_box_filters_and_encodes() {
        let canvas = Canvas { w: 4, h: 2, color: vec![[0.0, 0.5, 1.0]; 8], depth: vec![0.0; 8] };
        let img = canvas.resolve(2);
        assert_eq!((img.width, img.height), (2, 1));
        let want = |c: f32| (linear_to_srgb(c / (1.0 + 0.15 * c) * 1.15) * 255.0 + 0.5) as u8;
        assert_eq!(img.rgba, vec![0, want(0.5), want(1.0), 255, 0, want(0.5), want(1.0), 255]);
    }

    /// Lambert: a surface facing the key light straight on, seen from the
    /// light, gets more than the ambient; one seen from behind is lit as its front.
    #[test]
    fn shading_lights_the_side_seen() {
        let s = Shading::of(&crate::mesh::Material { roughness: 1.0, base_color: [1.0; 4], ..Default::default() });
        let lights = [Light { dir: [0.0, 0.0, 1.0], color: [1.0; 3] }];
        let front = s.shade([0.0, 0.0, 1.0], [0.0; 3], [1.0; 3], [0.0, 0.0, 1.0], &lights);
        let back = s.shade([0.0, 0.0, -1.0], [0.0; 3], [1.0; 3], [0.0, 0.0, 1.0], &lights);
        assert_eq!(front, back);
        assert!(front[0] > AMBIENT[0] + 0.99, "{front:?}");
    }
}
