#!/usr/bin/env python3
"""Writes the byte-level fuzz seeds into fuzz/seeds/<target>/ (standard
library only, every file made here by code): WAV files of each sample
format, manifests, track CSVs, C3D files (float and integer, Intel and
big-endian, with and without analog samples), OBJ and glTF text.

The model and GLB seeds come from the talkface CLI: see make_seeds.sh,
which runs this script first.
"""

import base64
import json
import math
import os
import struct
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "seeds")


def out(target, name, data):
    d = os.path.join(ROOT, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


# ---------------------------------------------------------------- WAV

def tone(n, rate=8000.0, freq=440.0):
    return [0.5 * math.sin(2 * math.pi * freq * i / rate) for i in range(n)]


def wav(fmt_tag, channels, rate, bits, frames, extensible=False, extra_chunk=False):
    """A RIFF/WAVE file; `frames` is a list of per-channel tuples of floats in [-1, 1]."""
    data = bytearray()
    for fr in frames:
        for v in fr:
            if fmt_tag == 3:
                data += struct.pack("<f", v)
            elif bits == 8:
                data += struct.pack("<B", int(round(v * 127)) + 128)
            elif bits == 16:
                data += struct.pack("<h", int(round(v * 32767)))
            elif bits == 24:
                data += struct.pack("<i", int(round(v * 8388607)))[:3]
            elif bits == 32:
                data += struct.pack("<i", int(round(v * 2147483647)))
    block = channels * bits // 8
    if extensible:
        guid_tail = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
        sub = struct.pack("<H", fmt_tag) + guid_tail
        fmt = struct.pack("<HHIIHH", 0xFFFE, channels, rate, rate * block, block, bits)
        fmt += struct.pack("<HHI", 22, bits, (1 << channels) - 1) + sub
    else:
        fmt = struct.pack("<HHIIHH", fmt_tag, channels, rate, rate * block, block, bits)
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt
    if extra_chunk:
        info = b"INFOISFT" + struct.pack("<I", 6) + b"seeds\x00"
        body += b"LIST" + struct.pack("<I", len(info)) + info
    body += b"data" + struct.pack("<I", len(data)) + bytes(data)
    if len(data) % 2:
        body += b"\x00"
    return b"RIFF" + struct.pack("<I", len(body)) + body


def wav_seeds():
    mono = [(v,) for v in tone(160)]
    stereo = [(v, -v) for v in tone(120)]
    out("wav", "pcm8_mono.wav", wav(1, 1, 8000, 8, mono))
    out("wav", "pcm16_mono.wav", wav(1, 1, 16000, 16, mono))
    out("wav", "pcm16_stereo_list.wav", wav(1, 2, 44100, 16, stereo, extra_chunk=True))
    out("wav", "pcm24_mono.wav", wav(1, 1, 48000, 24, mono))
    out("wav", "pcm32_mono.wav", wav(1, 1, 22050, 32, mono))
    out("wav", "float32_mono.wav", wav(3, 1, 8040, 32, mono))
    out("wav", "float32_stereo_extensible.wav", wav(3, 2, 16000, 32, stereo, extensible=True))
    out("wav", "pcm24_stereo_extensible.wav", wav(1, 2, 96000, 24, stereo[:40], extensible=True))


# ---------------------------------------------------------------- corpus manifest and CSV

MANIFEST = """name = "seed"
description = "a tiny corpus for the fuzzer"
frame_rate_hz = 100.0
units = "mm"
axes = "x: anterior, y: left, z: up"

[regions]
upper_lip = ["UL"]
chin = ["JAW", "jaw_open"]

[[utterance]]
id = "S1_s01_t1"
speaker = "S1"
sentence = "s01"
take = 1
text = "The birch canoe slid on the smooth planks."

[[utterance]]
id = "S1_s01_t2"
speaker = "S1"
sentence = "s01"
take = 2

[[utterance]]
id = "S2_s01_t1"
speaker = "S2"
sentence = "s01"
take = 1
"""

MANIFEST_SPLIT = """name = "split"
frame_rate_hz = 60
units = "weight"

[[utterance]]
id = "a.1"
speaker = "A"
sentence = "x"
take = 1
split = "train"

[[utterance]]
id = "a-2@b+c_d"
speaker = "A"
sentence = "y"
take = 7
split = "test"
"""


def manifest_seeds():
    out("manifest", "corpus.toml", MANIFEST)
    out("manifest", "split.toml", MANIFEST_SPLIT)
    out("manifest", "minimal.toml", 'name="m"\nframe_rate_hz=1e2\nunits="mm"\n[[utterance]]\nid="u"\nspeaker="s"\nsentence="t"\ntake=1\n')


def csv_seeds():
    rows = ["time_s,UL_x,UL_y,UL_z,JAW_x,JAW_y,JAW_z,jaw_open"]
    for i in range(12):
        t = 0.005 + i / 100
        ul = "" if i == 4 else f"{1.5 + 0.1 * i:.3f}"
        rows.append(f"{t:.3f},{ul},{-2.25 + 0.01 * i:.4f},{3.0:.1f},{10 - i},nan,{0.5 * i:.2f},{i / 11:.5f}")
    out("tracks_csv", "markers.csv", "\n".join(rows) + "\n")
    out("tracks_csv", "channels_crlf.csv", "time_s, jawOpen ,mouthClose\r\n0,0.1,0.2\r\n0.0166667,0.15,NaN\r\n0.0333333,,0.3\r\n")
    out("tracks_csv", "one_frame.csv", "time_s,a_x,a_z,a_y\n-0.5,1e3,-2E-3,+4\n")


# ---------------------------------------------------------------- C3D

class C3dWriter:
    """C3D by the specification (c3d.org): header block, parameter blocks,
    3D point (and analog) frames. `endian` '<' = Intel (0x54), '>' = SGI MIPS (0x56)."""

    def __init__(self, endian="<"):
        self.e = endian
        self.proc = 0x54 if endian == "<" else 0x56

    def i16(self, v):
        return struct.pack(self.e + "h", v)

    def u16(self, v):
        return struct.pack(self.e + "H", v)

    def f32(self, v):
        return struct.pack(self.e + "f", v)

    def group(self, gid, name, desc=b""):
        v = bytes([len(name), (-gid) & 0xFF]) + name.encode()
        v += self.i16(3 + len(desc)) + bytes([len(desc)]) + desc
        return v

    def param(self, gid, name, kind, dims, data, last=False):
        body = bytes([kind & 0xFF, len(dims)]) + bytes(dims) + data + b"\x00"
        offset = 0 if last else 2 + len(body)
        return bytes([len(name), gid]) + name.encode() + self.i16(offset) + body

    def file(self, labels, frames, rate, point, integer=False, scale=0.1, analog_per_frame=0, units="mm"):
        n = len(labels)
        label_len = max(4, max(len(l) for l in labels))
        e = self
        scale_f = scale if integer else -1.0
        params = bytearray([0x01, 0x50, 0, self.proc])
        params += e.group(1, "POINT", b"3D points")
        params += e.param(1, "USED", 2, [], e.i16(n))
        params += e.param(1, "FRAMES", 2, [], e.i16(frames))
        params += e.param(1, "SCALE", 4, [], e.f32(scale_f))
        params += e.param(1, "RATE", 4, [], e.f32(rate))
        chars = b"".join(l.encode().ljust(label_len) for l in labels)
        params += e.param(1, "LABELS", -1, [label_len, n], chars)
        params += e.param(1, "UNITS", -1, [len(units)], units.encode())
        params += e.group(2, "ANALOG")
        params += e.param(2, "USED", 2, [], e.i16(analog_per_frame))
        params += e.param(2, "RATE", 4, [], e.f32(rate), last=True)
        blocks = (len(params) + 511) // 512
        params[2] = blocks
        params += bytes(blocks * 512 - len(params))
        data_start = 2 + blocks

        header = bytearray(512)
        header[0] = 2
        header[1] = 0x50
        header[2:4] = e.u16(n)
        header[4:6] = e.u16(analog_per_frame)
        header[6:8] = e.u16(1)
        header[8:10] = e.u16(frames)
        header[10:12] = e.u16(10)
        header[12:16] = e.f32(scale_f)
        header[16:18] = e.u16(data_start)
        header[18:20] = e.u16(1 if analog_per_frame else 0)
        header[20:24] = e.f32(rate)

        data = bytearray()
        for f in range(frames):
            for m in range(n):
                p = point(f, m)
                if integer:
                    if p is None:
                        data += e.i16(0) * 3 + e.i16(-1)
                    else:
                        data += b"".join(e.i16(int(round(c / scale))) for c in p) + e.i16(2)
                else:
                    if p is None:
                        data += e.f32(0) * 3 + e.f32(-1.0)
                    else:
                        data += b"".join(e.f32(c) for c in p) + e.f32(0.0)
            for a in range(analog_per_frame):
                data += e.i16(a * 10 - f) if integer else e.f32(0.25 * a - f)
        data += bytes((-len(data)) % 512)
        return bytes(header) + bytes(params) + bytes(data)


def c3d_seeds():
    def pos(f, m):
        if m == 1 and f in (3, 4):
            return None
        t = f / 100.0
        return (m * 10.0 + t, -m + 2 * t, 0.5 * m - t)

    out("c3d", "float_intel.c3d", C3dWriter("<").file(["UL", "LL", "JAW"], 8, 100.0, pos))
    out("c3d", "int_intel_analog.c3d", C3dWriter("<").file(["UL", "LL"], 6, 120.0, pos, integer=True, analog_per_frame=2))
    out("c3d", "float_mips_analog.c3d", C3dWriter(">").file(["chin_lower", "M2"], 5, 60.0, pos, analog_per_frame=1, units="m"))


# ---------------------------------------------------------------- OBJ and glTF text

CUBE_OBJ = """# a unit cube, quads, with uvs and normals
mtllib cube.mtl
o cube
v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 0.5 -0.5
v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 0.5
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 -1
vn 0 0 1
vn 0 -1 0
vn 0 1 0
vn -1 0 0
vn 1 0 0
usemtl skin
f 1/1/1 4/4/1 3/3/1 2/2/1
f 5/1/2 6/2/2 7/3/2 8/4/2
f 1/1/3 2/2/3 6/3/3 5/4/3
usemtl lips
f 4/1/4 8/2/4 7/3/4 3/4/4
f -8/1/5 -4/2/5 -1/3/5 -5/4/5
s off
f 2//6 3//6 7//6 6//6
"""


def cube_shape(dy):
    lines = []
    for line in CUBE_OBJ.splitlines():
        if line.startswith("v "):
            x, y, z = (float(w) for w in line.split()[1:4])
            if y > 0:
                y += dy
            lines.append(f"v {x} {y} {z}")
        else:
            lines.append(line)
    return "\n".join(lines) + "\n"


def obj_seeds():
    out("obj", "cube.obj", CUBE_OBJ)
    out("obj", "colored_triangles.obj", "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nv 1 1 0 1 1 1\nf 1 2 3\nf 2 4 3\nl 1 2\np 1\ng g1\n")


def gltf_seeds():
    # One triangle with a morph target, buffers as a base64 data: URI.
    pos = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
    dpos = struct.pack("<9f", 0, 0, 0, 0, 0, 0, 0, 0.5, 0)
    idx = struct.pack("<3H", 0, 1, 2) + b"\x00\x00"
    buf = pos + dpos + idx
    doc = {
        "asset": {"version": "2.0", "generator": "make_seeds.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": [0, 0.1, 0], "rotation": [0, 0, 0, 1], "scale": [1, 1, -1]}],
        "meshes": [{
            "name": "tri",
            "primitives": [{"attributes": {"POSITION": 0}, "indices": 2, "material": 0, "targets": [{"POSITION": 1}]}],
            "weights": [0.25],
            "extras": {"targetNames": ["jawOpen"]},
        }],
        "materials": [{"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.5, 1], "roughnessFactor": 0.6, "metallicFactor": 0}}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 36},
            {"buffer": 0, "byteOffset": 72, "byteLength": 6},
        ],
        "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}],
    }
    out("gltf", "triangle_data_uri.gltf", json.dumps(doc, indent=1))
    # The same as GLB, with a sparse morph target and no scene (root nodes are used).
    sparse_idx = struct.pack("<H", 2) + b"\x00\x00"
    sparse_val = struct.pack("<3f", 0, 0.5, 0)
    bin_ = pos + idx + sparse_idx + sparse_val
    doc2 = {
        "asset": {"version": "2.0"},
        "nodes": [{"children": [1]}, {"mesh": 0, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4, "targets": [{"POSITION": 2}]}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {"componentType": 5126, "count": 3, "type": "VEC3",
             "sparse": {"count": 1, "indices": {"bufferView": 2, "componentType": 5123}, "values": {"bufferView": 3}}},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 6},
            {"buffer": 0, "byteOffset": 44, "byteLength": 2},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12},
        ],
        "buffers": [{"byteLength": len(bin_)}],
    }
    j = json.dumps(doc2, separators=(",", ":")).encode()
    j += b" " * ((-len(j)) % 4)
    b = bin_ + b"\x00" * ((-len(bin_)) % 4)
    glb = b"glTF" + struct.pack("<II", 2, 12 + 8 + len(j) + 8 + len(b))
    glb += struct.pack("<I", len(j)) + b"JSON" + j + struct.pack("<I", len(b)) + b"BIN\x00" + b
    out("gltf", "triangle_sparse.glb", glb)


def main():
    wav_seeds()
    manifest_seeds()
    csv_seeds()
    c3d_seeds()
    obj_seeds()
    gltf_seeds()
    # The morph-target OBJ pair that make_seeds.sh imports into a GLB (not seeds themselves).
    if len(sys.argv) > 1:
        os.makedirs(sys.argv[1], exist_ok=True)
        with open(os.path.join(sys.argv[1], "cube.obj"), "w") as f:
            f.write(CUBE_OBJ)
        with open(os.path.join(sys.argv[1], "cube_open.obj"), "w") as f:
            f.write(cube_shape(0.25))


if __name__ == "__main__":
    main()
