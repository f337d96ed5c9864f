#!/usr/bin/env python3
"""Independent numpy/scipy version of the paper's whole experiment on a
FORMAT.md corpus, for `talkface bench experiment`: per speaker, the largest
take of each sentence with two or more takes is held out; the others train.

Front end: features_ref.analyse (scipy resample_poly, Hamming frames,
solve_toeplitz, numpy.roots) at --rate frames/s (default: the corpus rate);
tracks linearly interpolated to the frame times. PCA over the training
frames by numpy.linalg.eigh, K for 99% of the variance; the affine map by
numpy.linalg.lstsq; K tanh nets of 10 hidden units trained by
Levenberg-Marquardt (model_ref.train_net: MATLAB's trainlm schedule) for
exactly the epochs given (no validation: --epochs N for every net, or
--epochs-per-net JSON, a list per speaker of each net's epochs, e.g. those
talkface's early-stopped nets ran, so that both do the same work);
recovery, the 8 Hz zero-phase Butterworth (sosfiltfilt) and Pearson r per
coordinate, averaged globally.

usage: experiment_ref.py CORPUS_DIR [--rate HZ] [--epochs N | --epochs-per-net JSON]
prints JSON: {"secs": {"features", "train", "score", "total"},
              "speakers": [{"speaker", "k", "train_frames", "neural", "linear"}]}
(neural and linear: mean global r over the held-out takes)
"""
import argparse
import json
import os
import sys
import time
import tomllib

import numpy as np
from scipy.signal import butter, sosfiltfilt

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import features_ref  # noqa: E402
import model_ref  # noqa: E402


def read_track(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header[1:], data[:, 0], data[:, 1:]


def interp(times, t, x):
    out = np.empty((len(times), x.shape[1]))
    for c in range(x.shape[1]):
        out[:, c] = np.interp(times, t, x[:, c], left=np.nan, right=np.nan)
    return out


def pearson_global(measured, estimated):
    rs = []
    for c in range(measured.shape[1]):
        ok = np.isfinite(measured[:, c])
        a, b = measured[ok, c], estimated[ok, c]
        if len(a) >= 3 and a.std() > 0 and b.std() > 0:
            rs.append(np.corrcoef(a, b)[0, 1])
    return float(np.mean(rs)) if rs else float("nan")


def train(feats, targets, k, epochs):
    """model_ref.train with each net's own epoch count."""
    mean = targets.mean(axis=0)
    vals, vecs = np.linalg.eigh(np.cov(targets - mean, rowvar=False))
    u = vecs[:, np.argsort(vals)[::-1]][:, :k]
    p = (targets - mean) @ u
    a = np.concatenate([feats, np.ones((len(feats), 1))], axis=1)
    lin, *_ = np.linalg.lstsq(a, p, rcond=None)
    flo, fgain = model_ref.mapminmax(feats)
    plo, pgain = model_ref.mapminmax(p)
    fs = model_ref.apply(feats, flo, fgain)
    ps = model_ref.apply(p, plo, pgain)
    rng = np.random.default_rng(1)
    nets = [model_ref.train_net(fs, ps[:, j], 10, epochs[j], rng) for j in range(k)]
    return {"linear": lin, "nets": nets, "components": u}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("corpus")
    ap.add_argument("--rate", type=float)
    ap.add_argument("--epochs", type=int, default=100)
    ap.add_argument("--epochs-per-net")
    args = ap.parse_args()
    per_net = json.loads(args.epochs_per_net) if args.epochs_per_net else None
    with open(os.path.join(args.corpus, "corpus.toml"), "rb") as f:
        manifest = tomllib.load(f)
    rate = args.rate or manifest["frame_rate_hz"]
    utts = manifest["utterance"]
    takes = {}
    for u in utts:
        takes.setdefault((u["speaker"], u["sentence"]), []).append(u["take"])
    secs = {"features": 0.0, "train": 0.0, "score": 0.0}
    t_all = time.perf_counter()
    speakers = []
    for u in utts:
        if u["speaker"] not in speakers:
            speakers.append(u["speaker"])
    out = []
    sos = butter(4, 8.0, fs=rate, output="sos")
    for si, sp in enumerate(speakers):
        t0 = time.perf_counter()
        data = []
        for u in (u for u in utts if u["speaker"] == sp):
            x, wav_rate = features_ref.read_wav(os.path.join(args.corpus, "audio", u["id"] + ".wav"))
            times, lsp = features_ref.analyse(x, wav_rate, 8040, 10, rate, 0.05)
            _, t, tr = read_track(os.path.join(args.corpus, "tracks", u["id"] + ".csv"))
            ts = takes[(sp, u["sentence"])]
            test = len(ts) >= 2 and u["take"] == max(ts)
            data.append((test, lsp, interp(times, t, tr)))
        secs["features"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        rows = [(f, y) for test, f, y in data if not test]
        feats = np.concatenate([f for f, _ in rows])
        targets = np.concatenate([y for _, y in rows])
        ok = np.all(np.isfinite(targets), axis=1)
        feats, targets = feats[ok], targets[ok]
        # Columns constant in training are dropped, as talkface does.
        keep = targets.std(axis=0) > 0
        targets = targets[:, keep]
        mean = targets.mean(axis=0)
        vals, vecs = np.linalg.eigh(np.cov(targets - mean, rowvar=False))
        order = np.argsort(vals)[::-1]
        vals, vecs = vals[order], vecs[:, order]
        k = int(np.searchsorted(np.cumsum(vals) / vals.sum(), 0.99) + 1)
        epochs = per_net[si] if per_net else [args.epochs] * k
        if len(epochs) != k:
            raise SystemExit(f"speaker {sp}: {len(epochs)} epoch counts for K = {k} nets")
        model = train(feats, targets, k, epochs)
        secs["train"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        u_k = model["components"]
        flo, fgain = model_ref.mapminmax(feats)
        p = (targets - mean) @ u_k
        plo, pgain = model_ref.mapminmax(p)
        scores = {"neural": [], "linear": []}
        for test, f, y in data:
            if not test:
                continue
            y = y[:, keep]
            lin = np.concatenate([f, np.ones((len(f), 1))], axis=1) @ model["linear"]
            fs = model_ref.apply(f, flo, fgain)
            q = 10
            d = f.shape[1]
            nets = []
            for x in model["nets"]:
                w1 = x[: q * d].reshape(q, d)
                b1 = x[q * d: q * d + q]
                w2 = x[q * d + q: q * d + 2 * q]
                nets.append(np.tanh(fs @ w1.T + b1) @ w2 + x[-1])
            ps = np.stack(nets, axis=1)
            neural = np.where(pgain > 0, (ps + 1.0) / np.where(pgain > 0, pgain, 1.0) + plo, plo)
            for name, coef in (("neural", neural), ("linear", lin)):
                est = sosfiltfilt(sos, coef @ u_k.T + mean, axis=0)
                scores[name].append(pearson_global(y, est))
        secs["score"] += time.perf_counter() - t0
        out.append({"speaker": sp, "k": k, "train_frames": int(len(feats)),
                    "neural": float(np.mean(scores["neural"])), "linear": float(np.mean(scores["linear"]))})
    secs["total"] = time.perf_counter() - t_all
    print(json.dumps({"secs": secs, "speakers": out}))


if __name__ == "__main__":
    main()
