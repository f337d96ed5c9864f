#!/usr/bin/env python3
"""An independent player of talkface's animated glTF: reads a .glb with
numpy alone (no talkface code), evaluates its morph-weight animation at a
time as glTF viewers do (LINEAR between keys), and draws the posed mesh
from the front (+Z towards the viewer, +Y up), flat-shaded with a z-buffer,
as a PNG.

usage: gltf_still.py FILE.glb TIME_S OUT.png [WIDTH HEIGHT]
prints one JSON line: {"time_s", "weights": [...], "vertices", "triangles"}
"""
import json
import struct
import sys
import zlib

import numpy as np

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


def read_glb(path):
    data = open(path, "rb").read()
    magic, _, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and length == len(data), "not a GLB"
    at, doc, bin_ = 12, None, b""
    while at < length:
        size, kind = struct.unpack_from("<II", data, at)
        chunk = data[at + 8 : at + 8 + size]
        if kind == 0x4E4F534A:
            doc = json.loads(chunk)
        elif kind == 0x004E4942:
            bin_ = chunk
        at += 8 + size
    return doc, bin_


def accessor(doc, bin_, index):
    a = doc["accessors"][index]
    n, comps, dtype = a["count"], COMPONENTS[a["type"]], DTYPES[a["componentType"]]
    if "bufferView" in a:
        v = doc["bufferViews"][a["bufferView"]]
        offset = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        out = np.frombuffer(bin_, dtype=dtype, count=n * comps, offset=offset).reshape(n, comps).astype(np.float64)
    else:
        out = np.zeros((n, comps))
    if "sparse" in a:
        s = a["sparse"]
        iv, vv = doc["bufferViews"][s["indices"]["bufferView"]], doc["bufferViews"][s["values"]["bufferView"]]
        idx = np.frombuffer(bin_, dtype=DTYPES[s["indices"]["componentType"]], count=s["count"],
                            offset=iv.get("byteOffset", 0) + s["indices"].get("byteOffset", 0))
        val = np.frombuffer(bin_, dtype=dtype, count=s["count"] * comps,
                            offset=vv.get("byteOffset", 0) + s["values"].get("byteOffset", 0)).reshape(-1, comps)
        out[idx.astype(np.int64)] = val
    return out


def weights_at(doc, bin_, t):
    anim = doc["animations"][0]
    ch = next(c for c in anim["channels"] if c["target"]["path"] == "weights")
    sm = anim["samplers"][ch["sampler"]]
    times = accessor(doc, bin_, sm["input"])[:, 0]
    w = accessor(doc, bin_, sm["output"])[:, 0].reshape(len(times), -1)
    k = np.searchsorted(times, t, side="right")
    if k == 0:
        return w[0]
    if k == len(times):
        return w[-1]
    a = (t - times[k - 1]) / (times[k] - times[k - 1])
    return w[k - 1] + a * (w[k] - w[k - 1])


def posed_triangles(doc, bin_, weights):
    tris = []
    for p in doc["meshes"][0]["primitives"]:
        pos = accessor(doc, bin_, p["attributes"]["POSITION"])
        for w, target in zip(weights, p.get("targets", [])):
            if w != 0.0:
                pos = pos + w * accessor(doc, bin_, target["POSITION"])
        idx = accessor(doc, bin_, p["indices"])[:, 0].astype(np.int64).reshape(-1, 3)
        tris.append(pos[idx])
    return np.concatenate(tris)


def draw(tris, width, height):
    lo, hi = tris.reshape(-1, 3).min(0), tris.reshape(-1, 3).max(0)
    scale = 0.9 * min(width / (hi[0] - lo[0]), height / (hi[1] - lo[1]))
    centre = (lo + hi) / 2
    xy = np.empty(tris.shape[:2] + (2,))
    xy[..., 0] = (tris[..., 0] - centre[0]) * scale + width / 2
    xy[..., 1] = height / 2 - (tris[..., 1] - centre[1]) * scale
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)
    shade = np.clip(n @ np.array([0.3, 0.4, 0.87]), 0.0, 1.0)
    img = np.full((height, width), 235.0)
    depth = np.full((height, width), -np.inf)
    for (a, b, c), z, s in zip(xy, tris[:, :, 2].mean(1), shade):
        x0, x1 = int(max(min(a[0], b[0], c[0]), 0)), int(min(max(a[0], b[0], c[0]) + 1, width))
        y0, y1 = int(max(min(a[1], b[1], c[1]), 0)), int(min(max(a[1], b[1], c[1]) + 1, height))
        if x0 >= x1 or y0 >= y1:
            continue
        px, py = np.meshgrid(np.arange(x0, x1) + 0.5, np.arange(y0, y1) + 0.5)
        d = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        if d == 0:
            continue
        l1 = ((px - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (py - a[1])) / d
        l2 = ((b[0] - a[0]) * (py - a[1]) - (px - a[0]) * (b[1] - a[1])) / d
        inside = (l1 >= 0) & (l2 >= 0) & (l1 + l2 <= 1)
        win = depth[y0:y1, x0:x1]
        front = inside & (z > win)
        win[front] = z
        img[y0:y1, x0:x1][front] = 40 + 200 * s
    return img.astype(np.uint8)


def write_png(path, grey):
    h, w = grey.shape
    raw = b"".join(b"\x00" + grey[r].tobytes() for r in range(h))
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    open(path, "wb").write(png)


def main():
    path, t, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    width, height = (int(sys.argv[4]), int(sys.argv[5])) if len(sys.argv) > 5 else (480, 540)
    doc, bin_ = read_glb(path)
    w = weights_at(doc, bin_, t)
    tris = posed_triangles(doc, bin_, w)
    write_png(out, draw(tris, width, height))
    print(json.dumps({"time_s": t, "weights": [round(float(x), 6) for x in w], "vertices": int(tris.shape[0] * 3), "triangles": int(tris.shape[0])}))


if __name__ == "__main__":
    main()
