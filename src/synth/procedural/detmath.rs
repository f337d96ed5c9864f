//! Transcendental functions built from `+ - * /` and `sqrt` only, so that the
//! procedural head is bit-identical on every platform (libm's `sin`, `exp`
//! and friends may differ in the last bit between systems; IEEE 754
//! guarantees the basic operations and `sqrt`). Accuracy is a few ulp,
//! far more than a mesh needs.

use std::f64::consts::{FRAC_PI_2, LN_2, PI};

/// 2^k for |k| < 1000 (exact, built from the bit pattern).
fn pow2(k: i64) -> f64 {
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// e^x.
pub fn exp(x: f64) -> f64 {
    if x < -700.0 {
        return 0.0;
    }
    if x > 700.0 {
        return f64::INFINITY;
    }
    // x = k ln2 + r, |r| <= ln2 / 2; ln2 split in two parts for exact reduction.
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let k = round(x / LN_2);
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Taylor series to r^14 / 14!: error < 1e-17 for |r| < 0.35.
    let mut term = 1.0;
    let mut sum = 1.0;
    for n in 1..=14 {
        term = term * r / n as f64;
        sum += term;
    }
    sum * pow2(k as i64)
}

/// Natural logarithm (x > 0; NaN otherwise).
pub fn ln(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x.is_infinite() {
        return x;
    }
    // x = m 2^e with m in [sqrt(1/2), sqrt(2)).
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if e == -1023 {
        // Subnormal: normalise first.
        let y = x * pow2(60);
        return ln(y) - 60.0 * LN_2;
    }
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // ln m = 2 atanh(s), s = (m - 1) / (m + 1), |s| < 0.172.
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut term = s;
    let mut sum = 0.0;
    let mut n = 1.0;
    while n < 40.0 {
        sum += term / n;
        term *= s2;
        n += 2.0;
    }
    2.0 * sum + e as f64 * LN_2
}

/// x^y for x > 0 (0^y = 0 for y > 0).
pub fn powf(x: f64, y: f64) -> f64 {
    if x == 0.0 {
        return if y > 0.0 { 0.0 } else { f64::INFINITY };
    }
    exp(y * ln(x))
}

/// Round half away from zero.
pub fn round(x: f64) -> f64 {
    let t = x.trunc();
    if (x - t).abs() >= 0.5 { t + x.signum() } else { t }
}

fn sin_kernel(r: f64) -> f64 {
    // |r| <= pi/4; Taylor to r^19.
    let r2 = r * r;
    let mut term = r;
    let mut sum = r;
    let mut n = 1.0;
    for _ in 0..9 {
        term = -term * r2 / ((n + 1.0) * (n + 2.0));
        sum += term;
        n += 2.0;
    }
    sum
}

fn cos_kernel(r: f64) -> f64 {
    let r2 = r * r;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut n = 0.0;
    for _ in 0..10 {
        term = -term * r2 / ((n + 1.0) * (n + 2.0));
        sum += term;
        n += 2.0;
    }
    sum
}

/// (sin x, cos x) for |x| < 1e6.
pub fn sin_cos(x: f64) -> (f64, f64) {
    // x = k pi/2 + r with pi/2 in two parts.
    const PIO2_HI: f64 = 1.570_796_326_734_125_6;
    const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
    let k = round(x / FRAC_PI_2);
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let (s, c) = (sin_kernel(r), cos_kernel(r));
    match (k as i64).rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// Arctangent.
pub fn atan(x: f64) -> f64 {
    if x.is_nan() {
        return x;
    }
    if x < 0.0 {
        return -atan(-x);
    }
    if x > 1.0 {
        return FRAC_PI_2 - atan(1.0 / x);
    }
    // x in [0, 1]: shift by pi/6 when above tan(pi/12).
    const TAN_PI_12: f64 = 0.267_949_192_431_122_7;
    const INV_SQRT3: f64 = 0.577_350_269_189_625_8;
    let (base, t) = if x > TAN_PI_12 { (PI / 6.0, (x - INV_SQRT3) / (1.0 + x * INV_SQRT3)) } else { (0.0, x) };
    // |t| <= 0.268: series to t^31.
    let t2 = t * t;
    let mut term = t;
    let mut sum = 0.0;
    let mut n = 1.0;
    let mut sign = 1.0;
    while n < 32.0 {
        sum += sign * term / n;
        term *= t2;
        sign = -sign;
        n += 2.0;
    }
    base + sum
}

/// Four-quadrant arctangent of y / x.
pub fn atan2(y: f64, x: f64) -> f64 {
    if x > 0.0 {
        atan(y / x)
    } else if x < 0.0 {
        if y >= 0.0 { atan(y / x) + PI } else { atan(y / x) - PI }
    } else if y > 0.0 {
        FRAC_PI_2
    } else if y < 0.0 {
        -FRAC_PI_2
    } else {
        0.0
    }
}

/// Hermite smoothstep of x between e0 and e1 (either order).
pub fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// exp(-x^2 / 2).
pub fn gauss(x: f64) -> f64 {
    exp(-0.5 * x * x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_std() {
        let mut x = -20.0;
        while x < 20.0 {
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() < 1e-14, "sin {x}");
            assert!((c - x.cos()).abs() < 1e-14, "cos {x}");
            assert!((atan(x) - x.atan()).abs() < 1e-14, "atan {x}");
            assert!((atan2(x, 1.3 - x * 0.2) - x.atan2(1.3 - x * 0.2)).abs() < 1e-14, "atan2 {x}");
            assert!(((exp(x) - x.exp()) / x.exp()).abs() < 1e-14, "exp {x}");
            let y = x.abs() + 1e-3;
            assert!((ln(y) - y.ln()).abs() < 1e-14, "ln {y}");
            x += 0.0137;
        }
        assert_eq!(round(2.5), 3.0);
        assert_eq!(round(-2.5), -3.0);
        assert!((powf(2.0, 0.5) - std::f64::consts::SQRT_2).abs() < 1e-15);
    }
}
