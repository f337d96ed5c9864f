#!/usr/bin/env python3
"""Independent reference of talkface's paired statistics (src/stats.rs):
scipy.stats.wilcoxon with its defaults and scipy.stats.bootstrap's
percentile interval of the mean paired difference.

usage: stats_ref.py CASES.json   (a list of {"a": [...], "b": [...]})
prints a list of {"p": P, "ci95": [LO, HI], "mean_diff": M}
"""
import json
import sys

import numpy as np
from scipy import stats


def main():
    cases = json.load(open(sys.argv[1]))
    out = []
    for c in cases:
        a, b = np.array(c["a"]), np.array(c["b"])
        d = a - b
        p = float(stats.wilcoxon(a, b).pvalue) if np.any(d != 0) else 1.0
        if len(d) > 1:
            res = stats.bootstrap((d,), np.mean, n_resamples=10000, method="percentile",
                                  confidence_level=0.95, rng=np.random.default_rng(1))
            ci = [float(res.confidence_interval.low), float(res.confidence_interval.high)]
        else:
            ci = [float(d[0]), float(d[0])]
        out.append({"p": p, "ci95": ci, "mean_diff": float(d.mean())})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
