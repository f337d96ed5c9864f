#!/usr/bin/env python3
"""One noisy speech-like sound at six sample rates, for tests/rate_invariance.rs.

A 96 kHz master (3 s) is synthesised here with numpy: a voiced part
(harmonics of a wandering F0 through three moving resonances, up to 12 kHz)
and noise bursts (fricative-like: white Gaussian noise through two
resonances near 2.6 and 5.5 kHz plus a flat floor, so that they hold energy
across and well above the 4 kHz analysis band), with syllable-rate
amplitude modulation and 0.1 s raised-cosine fades. The master is written as is at 96 kHz and taken to
16, 22.05, 32, 44.1 and 48 kHz with scipy.signal.resample_poly (by default
with its own Kaiser window, beta 5), so the six files hold the same sound
below 8 kHz, up to resample_poly's aliases, and the analysis at 8040 Hz
keeps what lies below 4 kHz. Shares no code with talkface.

usage: rate_invariance_ref.py OUT_DIR [BETA]
writes OUT_DIR/noisy_<rate>.wav (32-bit float, mono) for each rate. BETA
(default 5, resample_poly's own) is the Kaiser window's beta; a larger one
(12) aliases less, leaving less that differs between the rates below 4 kHz.
"""
import math
import struct
import sys
from fractions import Fraction

import numpy as np
from scipy.signal import lfilter, resample_poly

MASTER = 96_000
RATES = [16_000, 22_050, 32_000, 44_100, 48_000, 96_000]
SECS = 3.0


def write_f32_wav(path, x, rate):
    data = np.asarray(x, dtype="<f4").tobytes()
    fmt = struct.pack("<HHIIHH", 3, 1, rate, rate * 4, 4, 32)
    with open(path, "wb") as f:
        f.write(b"RIFF" + struct.pack("<I", 4 + 8 + len(fmt) + 8 + len(data)) + b"WAVE")
        f.write(b"fmt " + struct.pack("<I", len(fmt)) + fmt)
        f.write(b"data" + struct.pack("<I", len(data)) + data)


def resonator(x, f, bw, fs):
    """Two-pole resonance at f (Hz), bandwidth bw, unity gain at f roughly."""
    r = math.exp(-math.pi * bw / fs)
    c = 2 * r * math.cos(2 * math.pi * f / fs)
    return lfilter([1 - r], [1, -c, r * r], x)


def master():
    fs = MASTER
    n = int(SECS * fs)
    t = np.arange(n) / fs
    rng = np.random.default_rng(20240613)
    # Voiced: harmonics of F0(t) = 110 + 20 sin(2 pi 0.8 t) up to 12 kHz.
    phase = 2 * np.pi * (110 * t - 20 / (2 * np.pi * 0.8) * (np.cos(2 * np.pi * 0.8 * t) - 1))
    f0 = 110 + 20 * np.sin(2 * np.pi * 0.8 * t)
    formants = [
        (650 + 200 * np.sin(2 * np.pi * 1.1 * t), 90.0),
        (1600 + 400 * np.sin(2 * np.pi * 0.7 * t + 1), 120.0),
        (2700 + 250 * np.sin(2 * np.pi * 0.4 * t + 2), 180.0),
    ]
    voiced = np.zeros(n)
    for k in range(1, 120):
        f = k * f0
        env = sum(1.0 / (1.0 + ((f - fc) / bw) ** 2) for fc, bw in formants) * (1000.0 / (1000.0 + f))
        env = np.where(f < 12_000, env, 0.0)
        voiced += env * np.sin(k * phase + 0.3 * k * k)
    # Noise bursts: 160 ms, raised-cosine edges, 2.5 per second.
    noise = rng.standard_normal(n)
    fric = resonator(noise, 2600, 500, fs) + 0.7 * resonator(noise, 5500, 1500, fs) + 0.05 * noise
    gate = np.zeros(n)
    for start in np.arange(0.1, SECS - 0.2, 0.4):
        i0, i1 = int(start * fs), int((start + 0.16) * fs)
        ramp = int(0.02 * fs)
        g = np.ones(i1 - i0)
        g[:ramp] = 0.5 - 0.5 * np.cos(np.pi * np.arange(ramp) / ramp)
        g[-ramp:] = g[:ramp][::-1]
        gate[i0:i1] = g
    am = 0.6 + 0.4 * np.sin(2 * np.pi * 3.1 * t)
    # 0.1 s raised-cosine fades, as in the Rust test's voiced sound.
    fade = np.minimum(1.0, np.minimum(t, SECS - t) / 0.1)
    fade = 0.5 - 0.5 * np.cos(np.pi * fade)
    x = fade * am * (voiced / np.abs(voiced).max() * (1 - 0.7 * gate) + fric / np.abs(fric).max() * gate)
    return 0.5 * x / np.abs(x).max()


def main():
    if len(sys.argv) not in (2, 3):
        raise SystemExit(__doc__)
    out = sys.argv[1]
    beta = float(sys.argv[2]) if len(sys.argv) == 3 else 5.0
    x = master()
    for rate in RATES:
        if rate == MASTER:
            y = x
        else:
            q = Fraction(rate, MASTER)
            y = resample_poly(x, q.numerator, q.denominator, window=("kaiser", beta))
        write_f32_wav(f"{out}/noisy_{rate}.wav", y, rate)


if __name__ == "__main__":
    main()
