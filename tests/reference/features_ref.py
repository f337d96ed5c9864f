#!/usr/bin/env python3
"""Independent numpy/scipy reference of talkface's LSP front end.

Written from the paper and the framing convention in the README, sharing no
code with the Rust implementation: scipy.signal.resample_poly for the
band-limited resampling, scipy.signal.get_window for the Hamming window,
scipy.linalg.solve_toeplitz for the normal equations (instead of a
Levinson-Durbin recursion) and numpy.roots on the sum and difference
polynomials (instead of a Chebyshev-series search).

usage: features_ref.py IN.wav OUT.csv [--fs 8040] [--order 10] [--rate 60]
                       [--frame-secs 0.05] [--times TRACKS.csv] [--repeat N]
With --repeat N it runs the whole analysis N times and prints the best wall
time of one run in seconds on stdout as JSON: {"secs": S, "frames": F}.
"""
import argparse
import json
import math
import sys
import time
import wave

import numpy as np
from scipy.linalg import solve_toeplitz
from scipy.signal import get_window, resample_poly


def read_wav(path):
    """Mono float samples of a 16-bit PCM or 32-bit float WAV."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise SystemExit(f"{path}: not a WAV file")
    pos = 12
    fmt = None
    while pos + 8 <= len(data):
        cid = data[pos:pos + 4]
        size = int.from_bytes(data[pos + 4:pos + 8], "little")
        body = data[pos + 8:pos + 8 + size]
        if cid == b"fmt ":
            tag = int.from_bytes(body[0:2], "little")
            channels = int.from_bytes(body[2:4], "little")
            rate = int.from_bytes(body[4:8], "little")
            bits = int.from_bytes(body[14:16], "little")
            if tag == 0xFFFE:  # WAVE_FORMAT_EXTENSIBLE: the sub-format GUID starts with the tag
                tag = int.from_bytes(body[24:26], "little")
            fmt = (tag, channels, rate, bits)
        elif cid == b"data":
            tag, channels, rate, bits = fmt
            if tag == 3 and bits == 32:
                x = np.frombuffer(body, dtype="<f4").astype(np.float64)
            elif tag == 1 and bits == 16:
                x = np.frombuffer(body, dtype="<i2").astype(np.float64) / 32768.0
            else:
                raise SystemExit(f"{path}: unsupported format tag {tag}, {bits} bits")
            return x[::channels], rate
        pos += 8 + size + (size & 1)
    raise SystemExit(f"{path}: no data chunk")


def lpc_to_lsp(a):
    """LSPs (radians, increasing) of A(z) = a[0] + a[1] z^-1 + ... by numpy.roots."""
    p = len(a) - 1
    ext = np.concatenate([a, [0.0]])
    rev = ext[::-1]
    P = ext + rev
    Q = ext - rev
    # Remove the trivial roots.
    if p % 2 == 0:
        P, _ = np.polydiv(P, [1.0, 1.0])
        Q, _ = np.polydiv(Q, [1.0, -1.0])
    else:
        Q, _ = np.polydiv(Q, [1.0, 0.0, -1.0])
    angles = np.concatenate([np.angle(np.roots(P)), np.angle(np.roots(Q))])
    w = np.sort(angles[angles > 0])
    return w


def analyse(x, rate, fs, order, frame_rate, frame_secs, times=None):
    duration = len(x) / rate
    if rate != fs:
        g = math.gcd(int(rate), int(fs))
        y = resample_poly(x, fs // g, rate // g)
    else:
        y = x
    L = int(math.floor(frame_secs * fs + 0.5))
    win = get_window("hamming", L, fftbins=False)
    if times is None:
        times = []
        k = 0
        while k / frame_rate < duration:
            times.append(k / frame_rate)
            k += 1
    times = np.asarray(times, dtype=np.float64)
    starts = np.floor(times * fs + 0.5).astype(np.int64) - L // 2
    pad = L + 1
    padded = np.concatenate([np.zeros(pad), y, np.zeros(pad + L)])
    idx = starts[:, None] + np.arange(L)[None, :] + pad
    frames = padded[idx] * win[None, :]
    # Autocorrelation at lags 0..order for every frame at once.
    r = np.stack([np.sum(frames[:, : L - k] * frames[:, k:], axis=1) for k in range(order + 1)], axis=1)
    out = np.empty((len(times), order))
    for i in range(len(times)):
        if r[i, 0] <= 0.0:
            out[i] = np.pi * np.arange(1, order + 1) / (order + 1)
            continue
        coef = solve_toeplitz(r[i, :order], -r[i, 1:order + 1])
        out[i] = lpc_to_lsp(np.concatenate([[1.0], coef]))
    return times, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("wav")
    ap.add_argument("out")
    ap.add_argument("--fs", type=int, default=8040)
    ap.add_argument("--order", type=int, default=10)
    ap.add_argument("--rate", type=float, default=60.0)
    ap.add_argument("--frame-secs", type=float, default=0.050)
    ap.add_argument("--repeat", type=int, default=0)
    ap.add_argument("--times", help="tracks CSV whose time_s column gives the frame centres")
    args = ap.parse_args()
    x, rate = read_wav(args.wav)
    given = None
    if args.times:
        with open(args.times) as f:
            next(f)
            given = [float(line.split(",")[0]) for line in f if line.strip()]
    if args.repeat > 0:
        best = float("inf")
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            times, lsp = analyse(x, rate, args.fs, args.order, args.rate, args.frame_secs)
            best = min(best, time.perf_counter() - t0)
        print(json.dumps({"secs": best, "frames": len(times)}))
    else:
        times, lsp = analyse(x, rate, args.fs, args.order, args.rate, args.frame_secs, given)
    if args.out != "-":
        with open(args.out, "w") as f:
            f.write("time_s," + ",".join(f"lsp{k + 1}" for k in range(args.order)) + "\n")
            for t, row in zip(times, lsp):
                f.write(repr(float(t)) + "," + ",".join(repr(float(v)) for v in row) + "\n")


if __name__ == "__main__":
    sys.exit(main())
