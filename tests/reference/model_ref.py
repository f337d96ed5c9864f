#!/usr/bin/env python3
"""Independent numpy reference of talkface's estimators, for benchmarks and
cross-checks: PCA by numpy.linalg.eigh, the affine map by numpy.linalg.lstsq,
and K one-hidden-layer tanh nets trained by Levenberg-Marquardt with the
MATLAB trainlm schedule (mu 1e-3, x0.1 / x10, mu_max 1e10), a fixed number of
epochs and no validation (so that it does the same amount of work as
`talkface bench model`'s matched run).

usage: model_ref.py DATA.csv K EPOCHS [--hidden 10] [--repeat N] [--out COEF.json]
       model_ref.py predict AUDIO.wav [--k 7] [--hidden 10] [--repeat N]
DATA.csv: header, then rows of P feature columns followed by the target
columns; the number of feature columns is given by the header names starting
with "f". Prints {"train_secs": S, "k": K, "variance_explained": V} as JSON.
"""
import argparse
import json
import time

import numpy as np


def mapminmax(x):
    lo = x.min(axis=0)
    hi = x.max(axis=0)
    gain = np.where(hi > lo, 2.0 / np.where(hi > lo, hi - lo, 1.0), 0.0)
    return lo, gain


def apply(x, lo, gain):
    return np.where(gain > 0, gain * (x - lo) - 1.0, 0.0)


def train_net(f, t, hidden, epochs, rng):
    n, d = f.shape
    q = hidden
    mag = 2.0 * 0.7 * q ** (1.0 / d)
    w = rng.uniform(-1, 1, size=(q, d))
    w = mag * w / np.linalg.norm(w, axis=1, keepdims=True)
    b = mag * np.linspace(-1, 1, q) * np.sign(w[:, 0])
    x = np.concatenate([w.ravel(), b, rng.uniform(-1, 1, size=q + 1)])

    def forward(x):
        w1 = x[: q * d].reshape(q, d)
        b1 = x[q * d: q * d + q]
        w2 = x[q * d + q: q * d + 2 * q]
        b2 = x[-1]
        h = np.tanh(f @ w1.T + b1)
        return h, h @ w2 + b2

    mu = 1e-3
    h, y = forward(x)
    perf = np.mean((y - t) ** 2)
    for _ in range(epochs):
        w2 = x[q * d + q: q * d + 2 * q]
        gate = w2 * (1 - h * h)
        jac = np.concatenate([(gate[:, :, None] * f[:, None, :]).reshape(n, q * d), gate, h, np.ones((n, 1))], axis=1)
        r = y - t
        g = jac.T @ r
        jj = jac.T @ jac
        while mu <= 1e10:
            step = np.linalg.solve(jj + mu * np.eye(len(x)), g)
            x2 = x - step
            h2, y2 = forward(x2)
            perf2 = np.mean((y2 - t) ** 2)
            if perf2 < perf:
                x, h, y, perf = x2, h2, y2, perf2
                mu = max(mu * 0.1, 1e-20)
                break
            mu *= 10
        if mu > 1e10:
            break
    return x


def train(feats, targets, k, epochs, hidden, seed=1):
    mean = targets.mean(axis=0)
    cov = np.cov(targets - mean, rowvar=False)
    vals, vecs = np.linalg.eigh(cov)
    order = np.argsort(vals)[::-1]
    vals, vecs = vals[order], vecs[:, order]
    u = vecs[:, :k]
    p = (targets - mean) @ u
    a = np.concatenate([feats, np.ones((len(feats), 1))], axis=1)
    lin, *_ = np.linalg.lstsq(a, p, rcond=None)
    flo, fgain = mapminmax(feats)
    plo, pgain = mapminmax(p)
    fs = apply(feats, flo, fgain)
    ps = apply(p, plo, pgain)
    rng = np.random.default_rng(seed)
    nets = [train_net(fs, ps[:, j], hidden, epochs, rng) for j in range(k)]
    return {"variance_explained": float(vals[:k].sum() / vals.sum()), "linear": lin, "nets": nets, "eigenvalues": vals, "mean": mean, "components": u}


def predict_bench(wav, k, hidden, repeat):
    """Features (features_ref.analyse), K nets and 8 Hz sosfiltfilt smoothing
    of 60 s of audio; weights are random (the time does not depend on them)."""
    import os
    import sys
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import features_ref
    from scipy.signal import butter, sosfiltfilt
    x, rate = features_ref.read_wav(wav)
    rng = np.random.default_rng(0)
    d = 10
    nets = [(rng.normal(size=(hidden, d)), rng.normal(size=hidden), rng.normal(size=hidden), rng.normal()) for _ in range(k)]
    u = rng.normal(size=(k, 3 * 12))
    mean = rng.normal(size=3 * 12)
    sos = butter(4, 8.0, fs=60.0, output="sos")
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        _, lsp = features_ref.analyse(x, rate, 8040, 10, 60.0, 0.05)
        p = np.stack([np.tanh(lsp @ w1.T + b1) @ w2 + b2 for (w1, b1, w2, b2) in nets], axis=1)
        traj = p @ u + mean
        traj = sosfiltfilt(sos, traj, axis=0)
        best = min(best, time.perf_counter() - t0)
    print(json.dumps({"predict_secs": best, "frames": len(traj)}))


def main():
    import sys
    if len(sys.argv) > 1 and sys.argv[1] == "predict":
        ap = argparse.ArgumentParser()
        ap.add_argument("mode")
        ap.add_argument("wav")
        ap.add_argument("--k", type=int, default=7)
        ap.add_argument("--hidden", type=int, default=10)
        ap.add_argument("--repeat", type=int, default=3)
        a = ap.parse_args()
        predict_bench(a.wav, a.k, a.hidden, a.repeat)
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("k", type=int)
    ap.add_argument("epochs", type=int)
    ap.add_argument("--hidden", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--out")
    args = ap.parse_args()
    with open(args.data) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(args.data, delimiter=",", skiprows=1, ndmin=2)
    nf = sum(1 for h in header if h.startswith("f"))
    feats, targets = data[:, :nf], data[:, nf:]
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        model = train(feats, targets, args.k, args.epochs, args.hidden)
        best = min(best, time.perf_counter() - t0)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({
                "eigenvalues": model["eigenvalues"].tolist(),
                "mean": model["mean"].tolist(),
                "components": model["components"].T.tolist(),
                "linear": model["linear"].tolist(),
            }, fh)
    print(json.dumps({"train_secs": best, "k": args.k, "variance_explained": model["variance_explained"]}))


if __name__ == "__main__":
    main()
