#!/usr/bin/env python3
"""Independent numpy reference of talkface's MFCC front end (src/features/mfcc.rs).

Written from the definition in the module docs, sharing no code with the Rust
implementation and using numpy only: numpy.hamming for the window,
numpy.fft.rfft for the zero-padded spectrum, numpy.interp for the triangular
filters and an explicit cosine matrix for the orthonormal DCT-II; HTK deltas
by numpy.pad(mode="edge").

usage: mfcc_reference.py IN.f32 OUT.csv [--fs 8040] [--frame-secs 0.05]
                         [--rate 60 | --times T1,T2,...] [--n-filters 24]
                         [--n-coeffs 13] [--low 0] [--high FS/2]
                         [--pre-emphasis 0] [--delta-window 2]
IN.f32 holds raw little-endian float32 samples already at --fs Hz.
OUT.csv gets time_s,c0..c{n-1},d0..d{n-1} (MFCCs, then their deltas).
"""
import argparse
import math

import numpy as np

FLOOR = 1e-10


def mel(f):
    return 2595.0 * np.log10(1.0 + np.asarray(f, dtype=np.float64) / 700.0)


def mel_inv(m):
    return 700.0 * (10.0 ** (np.asarray(m, dtype=np.float64) / 2595.0) - 1.0)


def round_half_away(v):
    return int(math.copysign(math.floor(abs(v) + 0.5), v))


def filterbank(n_filters, n_fft, fs, low, high):
    edges = mel_inv(np.linspace(mel(low), mel(high), n_filters + 2))
    freqs = np.arange(n_fft // 2 + 1) * fs / n_fft
    bank = np.zeros((n_filters, freqs.size))
    for j in range(n_filters):
        bank[j] = np.interp(freqs, edges[j:j + 3], [0.0, 1.0, 0.0], left=0.0, right=0.0)
    return bank


def dct_ortho(n_in, n_out):
    j = np.arange(n_in) + 0.5
    n = np.arange(n_out)[:, None]
    m = math.sqrt(2.0 / n_in) * np.cos(math.pi / n_in * n * j)
    m[0] /= math.sqrt(2.0)
    return m


def deltas(c, window):
    pad = np.pad(c, ((window, window), (0, 0)), mode="edge")
    t = np.arange(c.shape[0]) + window
    num = sum(th * (pad[t + th] - pad[t - th]) for th in range(1, window + 1))
    return num / (2.0 * sum(th * th for th in range(1, window + 1)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--fs", type=float, default=8040.0)
    ap.add_argument("--frame-secs", type=float, default=0.05)
    ap.add_argument("--rate", type=float, default=60.0)
    ap.add_argument("--times", default=None)
    ap.add_argument("--n-filters", type=int, default=24)
    ap.add_argument("--n-coeffs", type=int, default=13)
    ap.add_argument("--low", type=float, default=0.0)
    ap.add_argument("--high", type=float, default=None)
    ap.add_argument("--pre-emphasis", type=float, default=0.0)
    ap.add_argument("--delta-window", type=int, default=2)
    a = ap.parse_args()

    x = np.fromfile(a.input, dtype="<f4").astype(np.float64)
    fs = a.fs
    if a.pre_emphasis > 0:
        # The Rust side pre-emphasises in f64 and stores f32 samples.
        x = (x - a.pre_emphasis * np.concatenate([[0.0], x[:-1]])).astype(np.float32).astype(np.float64)
    if a.times is not None:
        times = [float(t) for t in a.times.split(",")]
    else:
        duration = x.size / fs
        times = []
        k = 0
        while k / a.rate < duration:
            times.append(k / a.rate)
            k += 1
    L = round_half_away(a.frame_secs * fs)
    n_fft = 1
    while n_fft < L:
        n_fft *= 2
    high = fs / 2.0 if a.high is None else a.high
    bank = filterbank(a.n_filters, n_fft, fs, a.low, high)
    dct = dct_ortho(a.n_filters, a.n_coeffs)
    window = np.hamming(L)
    rows = []
    for t in times:
        start = round_half_away(t * fs) - L // 2
        idx = np.arange(start, start + L)
        frame = np.zeros(L)
        ok = (idx >= 0) & (idx < x.size)
        frame[ok] = x[idx[ok]]
        spec = np.fft.rfft(frame * window, n=n_fft)
        power = spec.real ** 2 + spec.imag ** 2
        energies = bank @ power
        rows.append(dct @ np.log(np.maximum(energies, FLOOR)))
    c = np.array(rows).reshape(len(times), a.n_coeffs)
    d = deltas(c, a.delta_window) if len(times) else c
    with open(a.output, "w") as f:
        f.write(",".join(["time_s"] + [f"c{i}" for i in range(a.n_coeffs)] + [f"d{i}" for i in range(a.n_coeffs)]) + "\n")
        for t, cr, dr in zip(times, c, d):
            f.write(",".join(repr(float(v)) for v in [t, *cr, *dr]) + "\n")


if __name__ == "__main__":
    main()
