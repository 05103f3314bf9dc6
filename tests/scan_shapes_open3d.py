#!/usr/bin/python3
"""The peer of tests/scan_shapes_bench.cc: Open3D's (Debian's python3-open3d) screened Poisson on
the scanner's fused points, trimmed by density, as Open3D's surface-reconstruction tutorial does.

Usage: scan_shapes_open3d.py POINTS.ply OUT.ply
Settings (written beside the figures in docs/scanning.md): depth 8 (ours: 8), the normals as
given (the fused field's gradient), default scale 1.1 and linear_fit off; vertices whose density is
under the 5 % quantile removed. Prints 'key value' lines: poisson_s, trim_s, triangles, watertight.
"""
import sys
import time

import numpy as np
import open3d as o3d

points = o3d.io.read_point_cloud(sys.argv[1])
t0 = time.perf_counter()
mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(points, depth=8, n_threads=2)
poisson_s = time.perf_counter() - t0
t0 = time.perf_counter()
densities = np.asarray(densities)
mesh.remove_vertices_by_mask(densities < np.quantile(densities, 0.05))
trim_s = time.perf_counter() - t0
o3d.io.write_triangle_mesh(sys.argv[2], mesh)
print("open3d_version", o3d.__version__)
print("poisson_s", poisson_s)
print("trim_s", trim_s)
print("triangles", len(mesh.triangles))
print("watertight", int(mesh.is_watertight()))
