#!/usr/bin/python3
"""The peer of tests/scan_bench.cc: Open3D (Debian's python3-open3d) on the same depth frames.

Reads FOLDER/frames.txt (intrinsics, then one line per frame: depth PNG path and the 4x4
depth_from_object matrix, row-major), integrates every frame into a ScalableTSDFVolume (the same
voxel and truncation), extracts its marching-cubes mesh, and runs Open3D's Poisson on
FOLDER/surface.ply (our fused points) at the same depth as ours. Writes FOLDER/open3d_mc.ply and
FOLDER/open3d_poisson.ply and prints one 'key value' line per figure (seconds).
"""
import sys
import time

import numpy as np
import open3d as o3d

folder = sys.argv[1]
voxel, trunc, depth_level = float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
lines = open(folder + "/frames.txt").read().split("\n")
w, h, fx, fy, cx, cy = lines[0].split()
intr = o3d.camera.PinholeCameraIntrinsic(int(w), int(h), float(fx), float(fy), float(cx), float(cy))
frames = []
for line in lines[1:]:
    if not line.strip():
        continue
    parts = line.split()
    depth = o3d.io.read_image(parts[0])
    color = o3d.geometry.Image(np.zeros((int(h), int(w), 3), np.uint8))
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        color, depth, depth_scale=1000.0, depth_trunc=1.5, convert_rgb_to_intensity=False)
    depth_from_object = np.array([float(x) for x in parts[1:17]]).reshape(4, 4)
    frames.append((rgbd, depth_from_object))

volume = o3d.pipelines.integration.ScalableTSDFVolume(
    voxel_length=voxel, sdf_trunc=trunc, color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor)
t0 = time.perf_counter()
for rgbd, extrinsic in frames:
    volume.integrate(rgbd, intr, extrinsic)
integrate = time.perf_counter() - t0
t0 = time.perf_counter()
mc = volume.extract_triangle_mesh()
extract = time.perf_counter() - t0
o3d.io.write_triangle_mesh(folder + "/open3d_mc.ply", mc)

points = o3d.io.read_point_cloud(folder + "/surface.ply")
t0 = time.perf_counter()
poisson, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(points, depth=depth_level, n_threads=2)
poisson_s = time.perf_counter() - t0
o3d.io.write_triangle_mesh(folder + "/open3d_poisson.ply", poisson)

print("open3d_version", o3d.__version__)
print("frames", len(frames))
print("integrate_s", integrate)
print("marching_cubes_s", extract)
print("marching_cubes_triangles", len(mc.triangles))
print("poisson_s", poisson_s)
print("poisson_triangles", len(poisson.triangles))
print("poisson_watertight", int(poisson.is_watertight()))
