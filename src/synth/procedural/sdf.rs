//! The sculpt: the head's skin as a signed distance field (metres, +Y up,
//! facing +Z, origin inside the head at about eye height), made of smooth
//! unions of ellipsoids and capsules (skull, jaw, neck, ears) and a height
//! field for the front of the face (forehead, nose, lips, chin), with
//! eyelids wrapped round the eyeballs and a crease where the lips meet.

use super::detmath::{gauss, powf, smoothstep};

/// A point or vector in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

pub const fn v3(x: f64, y: f64, z: f64) -> V3 {
    V3 { x, y, z }
}

impl V3 {
    pub fn dot(self, o: V3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    pub fn len(self) -> f64 {
        self.dot(self).sqrt()
    }
    pub fn norm(self) -> V3 {
        let l = self.len();
        if l > 0.0 { self * (1.0 / l) } else { v3(0.0, 0.0, 1.0) }
    }
    pub fn cross(self, o: V3) -> V3 {
        v3(self.y * o.z - self.z * o.y, self.z * o.x - self.x * o.z, self.x * o.y - self.y * o.x)
    }
    /// Component-wise product.
    pub fn mul_elem(self, o: V3) -> V3 {
        v3(self.x * o.x, self.y * o.y, self.z * o.z)
    }
    /// Component-wise quotient.
    pub fn div_elem(self, o: V3) -> V3 {
        v3(self.x / o.x, self.y / o.y, self.z / o.z)
    }
    pub fn to_f32(self) -> [f32; 3] {
        [self.x as f32, self.y as f32, self.z as f32]
    }
    pub fn lerp(self, o: V3, t: f64) -> V3 {
        self + (o - self) * t
    }
}

impl std::ops::Add for V3 {
    type Output = V3;
    fn add(self, o: V3) -> V3 {
        v3(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl std::ops::Sub for V3 {
    type Output = V3;
    fn sub(self, o: V3) -> V3 {
        v3(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl std::ops::Mul<f64> for V3 {
    type Output = V3;
    fn mul(self, s: f64) -> V3 {
        v3(self.x * s, self.y * s, self.z * s)
    }
}
impl std::ops::Neg for V3 {
    type Output = V3;
    fn neg(self) -> V3 {
        v3(-self.x, -self.y, -self.z)
    }
}

/// Approximate distance to an ellipsoid (centre c, radii r).
pub fn ellipsoid(p: V3, c: V3, r: V3) -> f64 {
    let q = p - c;
    let k0 = q.div_elem(r).len();
    let k1 = q.div_elem(r.mul_elem(r)).len();
    if k1 == 0.0 { -r.x.min(r.y).min(r.z) } else { k0 * (k0 - 1.0) / k1 }
}

/// Distance to a capsule from a to b with radius r.
pub fn capsule(p: V3, a: V3, b: V3, r: f64) -> f64 {
    let pa = p - a;
    let ba = b - a;
    let h = (pa.dot(ba) / ba.dot(ba)).clamp(0.0, 1.0);
    (pa - ba * h).len() - r
}

/// Polynomial smooth minimum (union) with blend radius k.
pub fn smin(a: f64, b: f64, k: f64) -> f64 {
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// Smooth maximum (intersection / subtraction) with blend radius k.
pub fn smax(a: f64, b: f64, k: f64) -> f64 {
    -smin(-a, -b, k)
}

// ---- Landmark geometry shared with the mesher and the morphs ----

/// Mouth corner (subject's left, +X); the right one mirrors it.
pub const MOUTH_CORNER: V3 = v3(0.0254, -0.0352, 0.1019);
/// Height of the lip contact line at the centre.
const LIP_Y0: f64 = -0.0336;
/// Depth of the contact line at the centre.
const LIP_Z0: f64 = 0.1127;

/// The lip contact line: (y, z) at lateral position x (|x| <= corner x;
/// continued flat beyond).
pub fn lip_line(x: f64) -> (f64, f64) {
    let t = (x / MOUTH_CORNER.x).abs().min(1.25);
    let t2 = t * t;
    (LIP_Y0 + (MOUTH_CORNER.y - LIP_Y0) * t2, LIP_Z0 + (MOUTH_CORNER.z - LIP_Z0) * t2 * (1.0 + 0.15 * (t2 - 1.0)))
}

/// Eyeball centre (subject's left) and radius.
pub const EYE_CENTER: V3 = v3(0.0318, 0.0352, 0.0838);
pub const EYE_RADIUS: f64 = 0.0122;

/// Hinge of the jaw (a line along X through this point).
pub const JAW_HINGE: V3 = v3(0.0, 0.015, 0.0);

/// The almond of the eye opening in the frontal plane (subject's left eye,
/// x > 0): positive inside the opening, metres (approximately).
pub fn eye_opening(x: f64, y: f64) -> f64 {
    let (xi, yi) = (0.0186, 0.0327); // inner corner
    let (xo, yo) = (0.0444, 0.0345); // outer corner
    let a = (x - xi) / (xo - xi);
    let y0 = yi + (yo - yi) * a;
    let s = (4.0 * a * (1.0 - a)).max(0.0);
    // Upper lid: peak towards the inner third; lower lid: flatter, peak outer half.
    let up = y0 + 0.0066 * powf(s, 0.7) * (1.0 + 0.25 * (0.5 - a));
    let lo = y0 - 0.0040 * powf(s, 0.85) * (1.0 - 0.2 * (0.5 - a));
    let w = xo - xi;
    (up - y).min(y - lo).min(a * w * 0.3).min((1.0 - a) * w * 0.3)
}

/// Height (z) of the front of the face at (x, y), before the lips crease.
pub fn face_height(x: f64, y: f64) -> f64 {
    let ax = x.abs();
    let x2 = ax * ax;
    // Midline of the face without nose and lips.
    let mid = midline_base(y);
    // Lateral fall-off: gentle over the cheeks, stronger at the temples and jaw.
    const C2: [(f64, f64); 8] =
        [(-0.09, 22.0), (-0.07, 17.0), (-0.05, 11.5), (-0.02, 9.5), (0.0, 7.5), (0.03, 5.0), (0.06, 3.5), (0.10, 4.5)];
    const C4: [(f64, f64); 8] =
        [(-0.09, 3500.0), (-0.07, 3000.0), (-0.05, 1600.0), (-0.03, 1100.0), (0.0, 800.0), (0.03, 700.0), (0.06, 1000.0), (0.10, 2200.0)];
    let c2 = catmull_rom(&C2, y);
    let c4 = catmull_rom(&C4, y);
    let mut z = mid - c2 * x2 - c4 * x2 * x2;
    // Cheekbones.
    z += 0.003 * gauss((ax - 0.050) / 0.012) * gauss((y - 0.015) / 0.012);
    // Cheeks beside the mouth.
    z += 0.0015 * gauss((ax - 0.038) / 0.012) * gauss((y + 0.025) / 0.016);
    // Nasolabial fold: a soft groove from the nose wing to beside the mouth corner.
    let fold_x = 0.021 + 0.35 * (-0.008 - y).max(0.0);
    z -= 0.0018 * gauss((ax - fold_x) / 0.003) * smoothstep(0.0, -0.012, y) * smoothstep(-0.05, -0.036, y);
    // Eye sockets: a hollow round the eyeball, deeper under the brow.
    let ex = ax - EYE_CENTER.x;
    let ey = y - EYE_CENTER.y;
    z -= 0.010 * gauss(ex / 0.014) * gauss(ey / 0.011);
    // Deeper at the inner corner, beside the bridge of the nose.
    z -= 0.004 * gauss((ax - 0.017) / 0.005) * gauss((y - 0.036) / 0.006);
    // Brow ridge.
    z += 0.0045 * gauss((y - 0.058 - 0.00 * ax) / 0.008) * gauss((ax - 0.028) / 0.024);
    z += nose(ax, y) + lips(ax, y) + chin(ax, y);
    z
}

/// The face's midline profile without nose and lips.
fn midline_base(y: f64) -> f64 {
    // Cubic through (y, z) knots, Catmull-Rom.
    const K: [(f64, f64); 15] = [
        (-0.110, 0.030),
        (-0.094, 0.050),
        (-0.088, 0.086),
        (-0.076, 0.1035),
        (-0.066, 0.1075),
        (-0.056, 0.1055),
        (-0.044, 0.1095),
        (-0.032, 0.1105),
        (-0.020, 0.1135),
        (-0.010, 0.1110),
        (0.010, 0.1035),
        (0.030, 0.1025),
        (0.050, 0.1060),
        (0.080, 0.1000),
        (0.110, 0.0800),
    ];
    catmull_rom(&K, y)
}

/// Catmull-Rom spline through knots sorted by the first coordinate (clamped ends).
pub fn catmull_rom(k: &[(f64, f64)], x: f64) -> f64 {
    let n = k.len();
    if x <= k[0].0 {
        let s = (k[1].1 - k[0].1) / (k[1].0 - k[0].0);
        return k[0].1 + s * (x - k[0].0);
    }
    if x >= k[n - 1].0 {
        let s = (k[n - 1].1 - k[n - 2].1) / (k[n - 1].0 - k[n - 2].0);
        return k[n - 1].1 + s * (x - k[n - 1].0);
    }
    let mut i = 0;
    while i + 2 < n && x > k[i + 1].0 {
        i += 1;
    }
    let (x0, y0) = k[i];
    let (x1, y1) = k[i + 1];
    let m = |j: usize| -> f64 {
        if j == 0 {
            (k[1].1 - k[0].1) / (k[1].0 - k[0].0)
        } else if j == n - 1 {
            (k[n - 1].1 - k[n - 2].1) / (k[n - 1].0 - k[n - 2].0)
        } else {
            (k[j + 1].1 - k[j - 1].1) / (k[j + 1].0 - k[j - 1].0)
        }
    };
    let h = x1 - x0;
    let t = (x - x0) / h;
    let (t2, t3) = (t * t, t * t * t);
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + t) * h * m(i) + (-2.0 * t3 + 3.0 * t2) * y1 + (t3 - t2) * h * m(i + 1)
}

/// The nose as a height added to the face.
fn nose(ax: f64, y: f64) -> f64 {
    // Profile of the dorsum above the base, by height.
    const P: [(f64, f64); 9] = [
        (-0.016, 0.000),
        (-0.0125, 0.004),
        (-0.008, 0.012),
        (-0.002, 0.0205),
        (0.004, 0.0245),
        (0.012, 0.0185),
        (0.022, 0.0110),
        (0.032, 0.0045),
        (0.042, 0.0000),
    ];
    let h = catmull_rom(&P, y).max(0.0);
    if h <= 0.0 || !(-0.016..=0.042).contains(&y) {
        return 0.0;
    }
    // Half-width of the nose by height: narrow bridge, wide wings.
    let wings = 0.0180 * gauss((y + 0.006) / 0.0080);
    let bridge = 0.0120 + 0.0030 * smoothstep(0.03, 0.0, y);
    let w = bridge.max(wings);
    // Cross-section: rounded top, sides falling to the face.
    let u = ax / w;
    let tipness = gauss((y - 0.002) / 0.009);
    let pw = 1.3 - 0.75 * tipness;
    let mut z = h * powf((1.0 - u * u).max(0.0), pw);
    // Wings (alae): a bulge at the sides of the tip region.
    let ala = 0.0085 * gauss((ax - 0.0115) / 0.0052) * gauss((y + 0.0060) / 0.0048);
    z = z.max(ala + h * 0.25 * gauss(ax / 0.012));
    // Tip: rounder.
    z += 0.0022 * gauss(ax / 0.0075) * gauss((y - 0.001) / 0.0055);
    z
}

/// The lips as a height added to the face (the crease is added in `skin`).
fn lips(ax: f64, y: f64) -> f64 {
    let t = ax / MOUTH_CORNER.x;
    let (yl, _) = lip_line(ax);
    let v = y - yl;
    let fade = (1.0 - smoothstep(0.5, 1.0, t)).max(0.0);
    // Upper lip: rises to the vermilion border, leaning forward.
    let up_h = 0.0095 * (1.0 - 0.35 * t * t);
    let upper = if v > 0.0 {
        let s = v / up_h;
        // Cupid's bow: the border rises towards the peaks either side of the philtrum.
        let bow = 1.0 + 0.18 * gauss((ax - 0.0070) / 0.0040) - 0.10 * gauss(ax / 0.0025);
        let s = s / bow;
        0.0048 * powf((1.0 - (s - 0.7).abs() / 0.9).max(0.0), 0.5) + 0.0012 * smoothstep(2.0, 0.8, s)
    } else {
        0.0
    };
    // Lower lip: fuller.
    let lo_h = 0.0105 * (1.0 - 0.3 * t * t);
    let lower = if v <= 0.0 {
        let s = -v / lo_h;
        0.0082 * gauss((s - 0.6) / 0.42) * (1.0 + 0.15 * gauss(ax / 0.010))
            - 0.0016 * gauss((s - 1.55) / 0.3) * (1.0 - t * t).max(0.0).sqrt()
    } else {
        0.0
    };
    // Philtrum: a shallow groove with ridges.
    let phil = if v > 0.007 && y < -0.012 {
        let k = smoothstep(0.007, 0.011, v) * smoothstep(-0.012, -0.016, y);
        k * (0.0006 * gauss((ax - 0.0052) / 0.0018) - 0.0005 * gauss(ax / 0.0025))
    } else {
        0.0
    };
    (upper + lower) * fade + phil
}

/// The chin: a rounded boss below the lower lip.
fn chin(ax: f64, y: f64) -> f64 {
    0.0042 * gauss(ax / 0.013) * gauss((y + 0.068) / 0.009)
}

/// The crease where the lips meet: depth to subtract at (x, y).
fn lip_crease(ax: f64, y: f64) -> f64 {
    let t = ax / MOUTH_CORNER.x;
    let (yl, _) = lip_line(ax);
    let v = (y - yl).abs();
    let depth = 0.0014 * (1.0 - smoothstep(0.75, 1.02, t));
    let width = 0.0016 * (1.0 - 0.4 * t * t).max(0.4);
    let k = (1.0 - v / width).max(0.0);
    depth * k * k * (3.0 - 2.0 * k)
}

/// Height field of the face including the lip crease.
fn face_surface(x: f64, y: f64) -> f64 {
    face_height(x, y) - lip_crease(x.abs(), y)
}

/// Signed distance from the face height field (negative behind it).
fn face_sdf(p: V3) -> f64 {
    let z0 = face_surface(p.x, p.y);
    let e = 1e-4;
    let gx = (face_surface(p.x + e, p.y) - face_surface(p.x - e, p.y)) / (2.0 * e);
    let gy = (face_surface(p.x, p.y + e) - face_surface(p.x, p.y - e)) / (2.0 * e);
    (p.z - z0) / (1.0 + gx * gx + gy * gy).sqrt()
}

/// The eyelids: a shell round the eyeball, open in the almond of the eye.
fn eyelids(q: V3) -> f64 {
    let s = eye_opening(q.x, q.y);
    let open = smoothstep(-0.0006, 0.0008, s);
    let thick = 0.0013 - 0.0040 * open;
    (q - EYE_CENTER).len() - (EYE_RADIUS + thick)
}

/// Ears: a flattened shell with a bowl.
fn ear(q: V3) -> f64 {
    let c = v3(0.077, 0.009, -0.004);
    let d = q - c;
    // Tilt the ear back by about 15 degrees and turn it to face forwards a little.
    let (s, co) = (0.26, 0.966);
    let d = v3(d.x, co * d.y - s * d.z, s * d.y + co * d.z);
    let (s2, c2) = (0.34, 0.94);
    let dl = v3(c2 * d.x + s2 * d.z, d.y, -s2 * d.x + c2 * d.z);
    let outer = ellipsoid(dl, v3(0.006, 0.0, 0.0), v3(0.0085, 0.031, 0.0185));
    let bowl = ellipsoid(dl, v3(0.0125, -0.002, 0.001), v3(0.0065, 0.020, 0.0115));
    let lobe = ellipsoid(dl, v3(0.005, -0.025, 0.003), v3(0.006, 0.0085, 0.0085));
    smax(smin(outer, lobe, 0.004), -bowl, 0.0025)
}

/// Signed distance to the skin (negative inside the head).
pub fn skin(p: V3) -> f64 {
    let q = v3(p.x.abs(), p.y, p.z);
    // Cranium, widest behind the ears.
    let mut d = ellipsoid(q, v3(0.0, 0.053, -0.008), v3(0.077, 0.094, 0.088));
    d = smin(d, ellipsoid(q, v3(0.0, 0.064, 0.016), v3(0.069, 0.078, 0.086)), 0.02);
    // Lower face: maxilla and jaw.
    d = smin(d, ellipsoid(q, v3(0.0, -0.022, 0.024), v3(0.055, 0.052, 0.074)), 0.02);
    // Jaw line from the chin back to the angle of the jaw and up the ramus.
    let jaw = capsule(q, v3(0.012, -0.070, 0.080), v3(0.046, -0.051, 0.036), 0.009);
    let ramus = capsule(q, v3(0.046, -0.051, 0.036), v3(0.055, -0.002, 0.025), 0.010);
    d = smin(d, smin(jaw, ramus, 0.018), 0.025);
    // Cheekbones and the cheek below them.
    d = smin(d, ellipsoid(q, v3(0.050, 0.012, 0.055), v3(0.021, 0.016, 0.028)), 0.02);
    d = smin(d, ellipsoid(q, v3(0.044, -0.012, 0.052), v3(0.016, 0.028, 0.030)), 0.022);
    // Neck, leaning forward a little, flaring into the shoulders at the bottom.
    let nz = -0.006 + 0.5 * (p.y + 0.1).min(0.0);
    let rx = 0.049 * (1.0 - 0.10 * smoothstep(0.0, 0.055, p.z - nz));
    let neck = (v3(q.x / rx, 0.0, (p.z - nz) / 0.059).len() - 1.0) * rx;
    let neck = smax(neck, p.y - 0.0, 0.03);
    d = smin(d, neck, 0.022);
    // Trapezius sloping to the shoulders.
    let traps = capsule(q, v3(0.026, -0.100, -0.040), v3(0.112, -0.184, -0.030), 0.020);
    d = smin(d, traps, 0.04);
    // The face.
    let mask = ellipsoid(q, v3(0.0, -0.012, 0.050), v3(0.074, 0.102, 0.090));
    if mask < d + 0.012 {
        let face = smax(face_sdf(p), mask, 0.01);
        d = smin(d, face, 0.012);
    }
    // Eyelids over the eyeballs.
    d = smin(d, eyelids(q), 0.0035);
    // Nostrils.
    let nostril = ellipsoid(q, v3(0.0060, -0.0108, 0.1095), v3(0.0032, 0.0020, 0.0045));
    d = smax(d, -nostril, 0.0015);
    // Ears.
    if (q - v3(0.077, 0.009, -0.004)).len() < 0.05 {
        d = smin(d, ear(q), 0.004);
    }
    // Flat bottom of the neck.
    d.max(-0.19 - p.y)
}
