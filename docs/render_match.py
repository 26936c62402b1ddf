#!/usr/bin/python3
"""Renders a dense match as the paper's Figure 8: two meshes side by side, coloured by correspondence.

    srd match SOURCE TARGET --dense --out MATCH.json
    /usr/bin/python3 docs/render_match.py SOURCE TARGET MATCH.json OUT.png [--title TEXT]

The target is coloured by a smooth function of its position (its coordinates in its own principal
frame, as red, green and blue), and every source vertex takes the colour of its image under the
dense map (`dense`: per source input vertex its target input vertex), so corresponding regions
share a colour. The extreme points' pairs are drawn as numbered markers. Meshes are OFF or PLY
(ascii or binary little-endian). Each face is shaded by its colour times a Lambert term under a
head light and drawn with matplotlib (Debian's python3-matplotlib), depth-sorted with back faces
culled (painter's algorithm: exact for closed outward-oriented meshes, close for the rest).
"""
import argparse
import json
import struct
import sys

import numpy as np
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

PLY_TYPES = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I",
             "float": "f", "double": "d", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
             "int32": "i", "uint32": "I", "float32": "f", "float64": "d"}


def read_ply(path):
    """Vertices (V x 3), faces (F x 3) and vertex colours (V x 3 in [0, 1], or None)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii").splitlines()
    fmt = "ascii"
    elements = []
    for line in header:
        words = line.split()
        if not words:
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            elements[-1][2].append(words[1:])
    if fmt == "ascii":
        return read_elements(AsciiReader(data[end:].decode("ascii").split()), elements)
    if fmt != "binary_little_endian":
        sys.exit(f"{path}: unsupported PLY format {fmt}")
    return read_elements(BinaryReader(data, end), elements)


class BinaryReader:
    def __init__(self, data, offset):
        self.data, self.offset = data, offset

    def scalar(self, kind):
        t = "<" + PLY_TYPES[kind]
        (value,) = struct.unpack_from(t, self.data, self.offset)
        self.offset += struct.calcsize(t)
        return value

    def values(self, kind, n):
        t = "<%d%s" % (n, PLY_TYPES[kind])
        out = struct.unpack_from(t, self.data, self.offset)
        self.offset += struct.calcsize(t)
        return out


class AsciiReader:
    def __init__(self, words):
        self.words, self.i = words, 0

    def scalar(self, kind):
        self.i += 1
        return float(self.words[self.i - 1])

    def values(self, kind, n):
        self.i += n
        return tuple(int(w) for w in self.words[self.i - n:self.i])


def read_elements(reader, elements):
    out = {}
    for name, count, props in elements:
        rows = []
        for _ in range(count):
            row = []
            for p in props:
                if p[0] == "list":
                    row.append(reader.values(p[2], int(reader.scalar(p[1]))))
                else:
                    row.append(reader.scalar(p[0]))
            rows.append(row)
        out[name] = (props, rows)
    return unpack(out)


def unpack(elements):
    vprops, vrows = elements["vertex"]
    names = [p[-1] for p in vprops]
    v = np.array(vrows, dtype=float)
    xyz = v[:, [names.index("x"), names.index("y"), names.index("z")]]
    colour = None
    if "red" in names:
        colour = v[:, [names.index("red"), names.index("green"), names.index("blue")]] / 255.0
    _, frows = elements["face"]
    faces = np.array([r[0][:3] for r in frows], dtype=int)
    return xyz, faces, colour


def read_off(path):
    words = open(path).read().split()
    if not words[0].endswith("OFF"):
        sys.exit(f"{path}: not an OFF file")
    nv, nf = int(words[1]), int(words[2])
    xyz = np.array(words[4:4 + 3 * nv], dtype=float).reshape(nv, 3)
    faces, i = [], 4 + 3 * nv
    for _ in range(nf):
        n = int(words[i])
        poly = [int(w) for w in words[i + 1:i + 1 + n]]
        faces += [(poly[0], poly[j], poly[j + 1]) for j in range(1, n - 1)]
        i += 1 + n
    return xyz, np.array(faces, dtype=int), None


def read_mesh(path):
    return read_ply(path) if path.lower().endswith(".ply") else read_off(path)


def principal_frame(xyz):
    """Coordinates in the principal axes, largest first, signs fixed by the third moment."""
    centred = xyz - xyz.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    p = centred @ axes.T
    return p * np.where((p ** 3).sum(axis=0) < 0, -1.0, 1.0)


def position_colour(xyz):
    p = principal_frame(xyz)
    lo, hi = p.min(axis=0), p.max(axis=0)
    return 0.15 + 0.8 * (p - lo) / np.maximum(hi - lo, 1e-12)


def view_matrix(elev, azim):
    """Rows: screen x, screen y, towards the viewer."""
    e, a = np.radians(elev), np.radians(azim)
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(up, toward)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(toward, right), toward])


def draw(ax, xyz, faces, colour, rotation, offset_x):
    p = (xyz - xyz.mean(axis=0)) @ rotation.T
    tri = p[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    front = normal[:, 2] > 0
    shade = 0.25 + 0.75 * np.clip(normal[:, 2], 0, 1)
    base = colour[faces].mean(axis=1) if colour is not None else np.full((len(faces), 3), 0.7)
    rgb = np.clip(base * shade[:, None], 0, 1)
    order = np.argsort(tri[:, :, 2].mean(axis=1))
    order = order[front[order]]
    polys = tri[order][:, :, :2] + np.array([offset_x, 0.0])
    ax.add_collection(PolyCollection(polys, facecolors=rgb[order], edgecolors="none", antialiased=False))
    return polys.reshape(-1, 2)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source")
    parser.add_argument("target")
    parser.add_argument("match", help="the JSON of `srd match SOURCE TARGET --dense`")
    parser.add_argument("out")
    parser.add_argument("--title", default="")
    parser.add_argument("--elev", type=float, default=10.0)
    parser.add_argument("--azim", type=float, default=-70.0)
    parser.add_argument("--up", choices=["x", "y", "z"], default="y", help="the meshes' up axis")
    args = parser.parse_args()
    match = json.load(open(args.match))
    if not match.get("dense"):
        sys.exit(f"{args.match}: no dense map (run srd match with --dense)")
    swap = {"x": [1, 2, 0], "y": [2, 0, 1], "z": [0, 1, 2]}[args.up]
    xyz_s, faces_s, _ = read_mesh(args.source)
    xyz_t, faces_t, _ = read_mesh(args.target)
    colour_t = position_colour(xyz_t)
    dense = np.array(match["dense"], dtype=int)
    if len(dense) != len(xyz_s):
        sys.exit(f"{args.match}: {len(dense)} dense entries for {len(xyz_s)} source vertices")
    colour_s = np.where((dense >= 0)[:, None], colour_t[np.maximum(dense, 0)], 0.5)
    rotation = view_matrix(args.elev, args.azim)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    placed, offset = [], 0.0
    for xyz, faces, colour in ((xyz_s, faces_s, colour_s), (xyz_t, faces_t, colour_t)):
        xyz = xyz[:, swap]
        local = (xyz - xyz.mean(axis=0)) @ rotation.T
        shift = offset - local[:, 0].min()
        pts = draw(ax, xyz, faces, colour, rotation, shift)
        placed.append((xyz, shift))
        offset = local[:, 0].max() + shift + 0.3 * (local[:, 0].max() - local[:, 0].min())
    for number, (s, t) in enumerate(match.get("extreme", []), start=1):
        for (xyz, shift), v in zip(placed, (s, t)):
            q = (xyz[v] - xyz.mean(axis=0)) @ rotation.T
            ax.plot(q[0] + shift, q[1], "o", ms=9, mfc="white", mec="black", mew=0.8)
            ax.text(q[0] + shift, q[1], str(number), ha="center", va="center", fontsize=6)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.axis("off")
    if args.title:
        ax.set_title(args.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, facecolor="white")


if __name__ == "__main__":
    main()
