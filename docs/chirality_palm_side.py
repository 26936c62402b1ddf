#!/usr/bin/env python3
"""Which side of each SHREC'07 hand its labels call the palm, checked without the palm's normal.

docs/chirality.md, "Ground truth": the junction frame reads handedness with the outward normal at
the labelled palm centre (label 12 of corrs/c10.info), so a palm label on the back of a hand would
flip it. The thumb opposes toward the palm, so its tip (label 11) lies on the palm side of the
plane fitted through the ends, junctions and valleys (labels 0-2, 4, 6, 8, 10, 13-16). Per hand:
the offsets along that plane's normal, turned to the labelled palm's side (the 2-ring normal at
label 12), of the palm centre, the thumb tip and the four finger tips, in units of the fitted
labels' RMS spread. Reads the data in place (its licence forbids copies).
  python3 docs/chirality_palm_side.py ../shared/data/shrec07
"""
import sys

import numpy as np


def read_off(path):
    tokens = open(path).read().split()
    i = 1 if tokens[0] == "OFF" else 0
    nv, nf = int(tokens[i]), int(tokens[i + 1])
    i += 3
    vertices = np.array(tokens[i:i + 3 * nv], float).reshape(nv, 3)
    i += 3 * nv
    faces = np.array(tokens[i:i + 4 * nf], int).reshape(nf, 4)[:, 1:]
    return vertices, faces


def outward_normal(vertices, faces, vertex, rings=2):
    """The area-weighted normal of the faces within `rings` rings of `vertex` (faces wound outward)."""
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    ring = {vertex}
    for _ in range(rings):
        ring |= set(faces[np.isin(faces, list(ring)).any(axis=1)].ravel())
    n = normals[np.isin(faces, list(ring)).any(axis=1)].sum(axis=0)
    return n / np.linalg.norm(n)


def main():
    data = sys.argv[1]
    print("hand | palm centre | thumb tip | little, ring, middle, fore tips")
    for hand in range(181, 201):
        vertices, faces = read_off(f"{data}/meshes/{hand}.off")
        ids = [int(line.split()[0]) for line in open(f"{data}/corrs/{hand}.vts") if line.strip()]
        p = vertices[ids]
        n = outward_normal(vertices, faces, ids[12])
        fitted = p[[0, 1, 2, 4, 6, 8, 10, 13, 14, 15, 16]]
        centre = fitted.mean(axis=0)
        _, s, vt = np.linalg.svd(fitted - centre)
        normal = vt[2] if vt[2] @ n > 0 else -vt[2]
        spread = s[0] / np.sqrt(len(fitted))
        offset = lambda label: (p[label] - centre) @ normal / spread
        tips = " ".join(f"{offset(label):+.2f}" for label in (3, 5, 7, 9))
        print(f"{hand} | {offset(12):+.2f} | {offset(11):+.2f} | {tips}")


if __name__ == "__main__":
    main()
