#!/usr/bin/env python3
"""Independent reference of talkface's C3D reader (src/corpus/c3d.rs):
every .c3d file under a folder read with ezc3d and, as a second opinion,
py-c3d (`import c3d`).

usage: c3d_ref.py DIR
prints one JSON object: {"files": {RELATIVE_PATH: {"ezc3d": R, "py_c3d": R}}}
(and "py_c3d_lenient": R where py-c3d refuses the file: py-c3d with its
checks of the header against the parameters skipped, a third opinion on
files whose header and parameters disagree),
where R is {"error": MESSAGE} when that reader refuses the file, else
  frames, points, rate (Hz), labels (as the reader gives them),
  missing_points: how many (frame, point) pairs are missing, counted per
    point, not per coordinate, the way talkface counts them: a point whose
    residual is negative or whose x, y or z is not finite,
  samples: [[frame, point, x, y, z], ...] at a few fixed (frame, point)
    pairs (the first frame where point 0 is present, and the first, a
    middle and the last frame of the first, a middle and the last point),
    x, y, z null where the point is missing.
"""
import json
import logging
import math
import os
import sys
import warnings


def sample_pairs(frames, points, present):
    """The (frame, point) pairs to print: `present(f, p)` says whether the point is there."""
    pairs = []
    if frames == 0 or points == 0:
        return pairs
    first = next((f for f in range(frames) if present(f, 0)), None)
    if first is not None:
        pairs.append((first, 0))
    for p in sorted({0, points // 2, points - 1}):
        for f in sorted({0, frames // 2, frames - 1}):
            if (f, p) not in pairs:
                pairs.append((f, p))
    return pairs


def result(frames, points, rate, labels, xyz, missing):
    """`xyz(f, p)` -> (x, y, z); `missing(f, p)` -> bool."""
    n_missing = sum(1 for f in range(frames) for p in range(points) if missing(f, p))
    samples = []
    for f, p in sample_pairs(frames, points, lambda f, p: not missing(f, p)):
        v = [None, None, None] if missing(f, p) else [float(c) for c in xyz(f, p)]
        samples.append([f, p] + v)
    return {
        "frames": frames,
        "points": points,
        "rate": float(rate),
        "labels": [str(s) for s in labels],
        "missing_points": n_missing,
        "samples": samples,
    }


def read_ezc3d(path):
    import ezc3d
    import numpy as np

    c = ezc3d.c3d(path)
    pts = c["data"]["points"]  # 4 x points x frames
    res = c["data"]["meta_points"]["residuals"]  # 1 x points x frames
    points, frames = pts.shape[1], pts.shape[2]
    labels = []
    point = c["parameters"].get("POINT", {})
    if "LABELS" in point:
        labels = list(point["LABELS"]["value"])
    gone = (res[0] < 0) | ~np.all(np.isfinite(pts[:3]), axis=0)  # points x frames
    return result(frames, points, c["header"]["points"]["frame_rate"], labels,
                  lambda f, p: pts[:3, p, f], lambda f, p: bool(gone[p, f]))


def read_py_c3d(path, lenient=False):
    import c3d
    import numpy as np

    class Lenient(c3d.Reader):
        def _check_metadata(self):
            pass  # py-c3d's header-against-parameters assertions, skipped

    with open(path, "rb") as fh:
        r = (Lenient if lenient else c3d.Reader)(fh)
        try:
            labels = [s.strip() for s in r.point_labels]
        except AttributeError:  # no POINT:LABELS (py-c3d raises reading it)
            labels = []
        # check_nan=False: NaN coordinates stay NaN (and count as missing
        # below) instead of being replaced by 0 with a residual of -1;
        # analog_transform=False: the analog channels are not compared.
        frames = [p.copy() for _, p, _ in r.read_frames(check_nan=False, analog_transform=False)]
        rate = r.point_rate
    if not frames:
        return result(0, r.point_used, rate, labels, None, None)
    data = np.stack(frames)  # frames x points x 5
    gone = (data[:, :, 3] < 0) | ~np.all(np.isfinite(data[:, :, :3]), axis=2)
    return result(data.shape[0], data.shape[1], rate, labels,
                  lambda f, p: data[f, p, :3], lambda f, p: bool(gone[f, p]))


def one(reader, path):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return reader(path)
    except Exception as e:  # a refusal (or a crash) of that reader
        return {"error": f"{type(e).__name__}: {e}".splitlines()[0][:300]}


# ezc3d allocates whatever a corrupt count in a file asks for, and the
# kernel then spends about a minute zero-filling pages before ezc3d gives
# up (sample_18/bad_parameter_section.c3d: 1 s of user time against 58 s of
# system time). Under a cap on the address space that allocation fails at
# once, and the file is refused (std::bad_alloc) as it was before; no
# sample file needs more than a few hundred MiB to be read.
ADDRESS_SPACE_BYTES = 8 << 30


def main():
    logging.disable(logging.CRITICAL)
    try:
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_BYTES, ADDRESS_SPACE_BYTES))
    except (ImportError, ValueError, OSError):
        pass  # no cap where the platform has none: slower, same answers
    root = sys.argv[1]
    out = {}
    for dirpath, _, names in os.walk(root):
        for name in names:
            if name.lower().endswith(".c3d"):
                path = os.path.join(dirpath, name)
                rel = os.path.relpath(path, root).replace(os.sep, "/")
                out[rel] = {"ezc3d": one(read_ezc3d, path), "py_c3d": one(read_py_c3d, path)}
                if "error" in out[rel]["py_c3d"]:
                    lenient = one(lambda p: read_py_c3d(p, lenient=True), path)
                    out[rel]["py_c3d_lenient"] = lenient
    print(json.dumps({"files": dict(sorted(out.items()))}, allow_nan=False))


if __name__ == "__main__":
    main()
