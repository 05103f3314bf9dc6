#!/usr/bin/env python3
"""Checks recon::OuterSamples (the scan benches' measure of a true mesh's outer surface) by exact
ray casting, sharing no code with it.

scan_shapes_bench writes, per shape, <shape>_outer.ply (the truth's samples it counts as outer),
<shape>_inner.ply (the rest) and <shape>.glb (the truth), all in the part's frame. For a random
300 of each set, rays leave each sample in the same 200 directions (a Fibonacci sphere) and are
cast through every triangle of the truth (Moller-Trumbore, numpy): a sample is outer when one of
them hits nothing.

  /usr/bin/python3 tests/check_outer_samples.py out/scan_shapes motor

Needs numpy and Open3D (to read the files; Debian's python3-open3d). About 2 minutes a shape of
13 000 triangles.
"""
import sys

import numpy as np
import open3d as o3d


def directions(n=200):
    d = np.arange(n) + 0.5
    z = 1 - 2 * d / n
    r = np.sqrt(1 - z * z)
    a = np.arange(n) * 2.39996323
    return np.stack([r * np.cos(a), r * np.sin(a), z], 1)


def free_rays(points, mesh, dirs):
    v = np.asarray(mesh.vertices)
    t = np.asarray(mesh.triangles)
    a = v[t[:, 0]]
    e1 = v[t[:, 1]] - a
    e2 = v[t[:, 2]] - a
    free = np.zeros(len(points), int)
    for i, q in enumerate(points):
        o = q[None, :] + dirs * 5e-5  # off its own face
        h = np.cross(dirs[:, None, :], e2[None, :, :])
        det = np.einsum("ijk,jk->ij", h, e1)
        ok = np.abs(det) > 1e-12
        inv = 1 / np.where(ok, det, 1)
        s = o[:, None, :] - a[None, :, :]
        u = np.einsum("ijk,ijk->ij", s, h) * inv
        qv = np.cross(s, e1[None, :, :])
        w = np.einsum("ik,ijk->ij", dirs, qv) * inv
        dist = np.einsum("jk,ijk->ij", e2, qv) * inv
        hit = (ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (dist > 1e-6)).any(1)
        free[i] = (~hit).sum()
    return free


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    folder, shape = sys.argv[1], sys.argv[2]
    mesh = o3d.io.read_triangle_mesh(f"{folder}/{shape}.glb")
    dirs = directions()
    rng = np.random.default_rng(0)
    for label in ("outer", "inner"):
        p = np.asarray(o3d.io.read_point_cloud(f"{folder}/{shape}_{label}.ply").points)
        if len(p) == 0:
            print(f"{shape} {label}: no samples")
            continue
        p = p[rng.choice(len(p), min(300, len(p)), replace=False)]
        free = free_rays(p, mesh, dirs)
        print(f"{shape} {label}: of {len(p)} samples, {(free > 0).sum()} have a free ray, {(free == 0).sum()} none")


if __name__ == "__main__":
    main()
