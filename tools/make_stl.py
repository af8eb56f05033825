#!/usr/bin/env python3
"""Generate the built-in STL geometries in resources/ (ASCII STL, metres).

hopper.stl: a conical hopper with an outlet, open at the top and at the outlet: a cone from the
  outlet (radius 6 mm at z = 0) to radius 40 mm at z = 50 mm, then a cylinder up to z = 90 mm;
  axis z, 48 segments around.
drum.stl: a closed drum with lifters: a cylinder of radius 50 mm along y from y = 0 to y = 30 mm,
  closed by its two end discs, with four lifters (closed boxes 6 mm high and 4 mm thick, along the
  whole length, standing on the inner wall at 0, 90, 180 and 270 degrees); 64 segments around.
  Every edge belongs to exactly two triangles (the scene declares it closed = true).

Run from the repository root: python3 tools/make_stl.py (it rewrites both files).
"""
import math
import os


def fmt(v):
    return " ".join("%.9g" % c for c in v)


def write(path, tris):
    with open(path, "w") as f:
        name = os.path.splitext(os.path.basename(path))[0]
        f.write("solid %s\n" % name)
        for a, b, c in tris:
            f.write("  facet normal 0 0 0\n    outer loop\n")
            for v in (a, b, c):
                f.write("      vertex %s\n" % fmt(v))
            f.write("    endloop\n  endfacet\n")
        f.write("endsolid %s\n" % name)


def ring(n, r, z):
    return [(r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n), z) for k in range(n)]


def band(lo, hi):
    """Triangles between two rings of the same size."""
    n = len(lo)
    t = []
    for k in range(n):
        j = (k + 1) % n
        t.append((lo[k], lo[j], hi[j]))
        t.append((lo[k], hi[j], hi[k]))
    return t


def hopper():
    n = 48
    outlet, top, cone_h, height = 0.006, 0.04, 0.05, 0.09
    r0, r1, r2 = ring(n, outlet, 0.0), ring(n, top, cone_h), ring(n, top, height)
    return band(r0, r1) + band(r1, r2)


def box(lo, hi):
    """A closed box as 12 triangles."""
    x = [lo[0], hi[0]]
    y = [lo[1], hi[1]]
    z = [lo[2], hi[2]]
    p = {(i, j, k): (x[i], y[j], z[k]) for i in (0, 1) for j in (0, 1) for k in (0, 1)}
    quads = [
        ((0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0)),
        ((0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)),
        ((0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)),
        ((0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 1, 0)),
        ((0, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 0)),
        ((1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)),
    ]
    t = []
    for a, b, c, d in quads:
        t.append((p[a], p[b], p[c]))
        t.append((p[a], p[c], p[d]))
    return t


def rotate_y(v, angle):
    """Rotate about the y axis (the drum's axis)."""
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])


def drum():
    n, radius, length = 64, 0.05, 0.03
    # Rings in the x-z plane at y = 0 and y = length.
    def ring_y(y):
        return [(radius * math.cos(2 * math.pi * k / n), y, radius * math.sin(2 * math.pi * k / n)) for k in range(n)]

    r0, r1 = ring_y(0.0), ring_y(length)
    t = band(r0, r1)
    c0, c1 = (0.0, 0.0, 0.0), (0.0, length, 0.0)
    for k in range(n):
        j = (k + 1) % n
        t.append((c0, r0[j], r0[k]))
        t.append((c1, r1[k], r1[j]))
    # Lifters: boxes along y whose outer face is 1 mm inside the drum wall's material (beyond
    # the wall), so that only their inner faces and sides meet the particles.
    height, thick = 0.006, 0.004
    for q in range(4):
        angle = q * math.pi / 2
        lo, hi = (radius - height, 0.0, -thick / 2), (radius + 0.001, length, thick / 2)
        corners = box(lo, hi)
        t += [tuple(rotate_y(v, angle) for v in tri) for tri in corners]
    return t


if __name__ == "__main__":
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "resources")
    write(os.path.join(root, "hopper.stl"), hopper())
    write(os.path.join(root, "drum.stl"), drum())
