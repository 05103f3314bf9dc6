// TSDF integration and meshing side by side with a peer (issue #8): this project's (OpenCV
// voxel-hashed TSDF on the CPU, marching tetrahedra, PCL Poisson) and Open3D's (Debian's
// python3-open3d: ScalableTSDFVolume, its marching cubes, its Poisson) on
// the same 640 x 480 depth frames of a simulated turntable scan, with the same poses, voxel and
// truncation. Prints times, ratios and each mesh's distance to the true mesh.
// Usage: scan_bench [frames per turn, default 60] [work folder, default out/scan_bench]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <thread>

#include "sar/assets/mesh.h"
#include "sar/core/paths.h"
#include "sar/core/stats.h"
#include "sar/gfx/platform.h"
#include "sar/recon/fusion.h"
#include "sar/recon/outline.h"
#include "sar/recon/scanner.h"
#include "sar/sim/scan_path.h"

using namespace sar;

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct Accuracy {
  double mean = 0, p95 = 0;
};
Accuracy ToTruth(const Mesh& mesh, const Mesh& truth) {
  std::vector<Eigen::Vector3f> p, n;
  recon::SampleSurface(mesh, 0.001, &p, &n);
  std::vector<double> d = recon::DistancesToMesh(p, truth);
  return {Mean(d), Percentile(d, 0.95)};
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 60;
  const std::string work = argc > 2 ? argv[2] : "out/scan_bench";
  std::filesystem::create_directories(work + "/depth");
  const std::string mesh_path = SAR_SOURCE_DIR "/content/demo/gearbox_housing.glb";
  rig::Rig rig = rig::LoadRig("sim");
  rig.scene.hand.clear();
  rig.scene.parts.clear();
  rig::SimPart part;
  part.name = "part";
  part.mesh = mesh_path;
  rig.scene.parts.push_back(part);
  auto platform = gfx::CreatePlatform();
  sim::Simulator sim(rig, *platform);
  sim::ScanPath path;
  path.part = "part";
  path.frames = frames;
  const PinholeCamera& k = rig.depth.intrinsics;
  // Open3D's TSDF reaches as far behind a reading as in front of it: ours the same here, so both
  // do the same work (the scanner's own default reaches 3 mm behind, docs/scanning.md).
  recon::FusionOptions options;
  options.behind_m = options.truncation_m;

  // The frames, cropped to the scan region with the true poses (both sides get the same depth).
  std::vector<DepthFrame> depth;
  std::vector<Pose> object_from_depth;
  std::ostringstream list;
  list.precision(10);
  list << k.width << " " << k.height << " " << k.fx << " " << k.fy << " " << k.cx << " " << k.cy << "\n";
  for (int i = 0; i < frames; ++i) {
    sim::ScanCapture c = sim::CaptureScan(sim, path, i, false);
    const Pose pose = c.workbench_from_part.Inverse() * c.workbench_from_depth;
    DepthFrame& f = c.depth;
    for (int y = 0; y < f.height; ++y) {
      for (int x = 0; x < f.width; ++x) {
        uint16_t& mm = f.depth_mm[static_cast<size_t>(y) * f.width + x];
        if (mm == 0) continue;
        const auto ray = k.Unproject({x, y});
        if (!ray || !options.region.contains(pose * (*ray * (mm * 0.001 / ray->z())))) mm = 0;
      }
    }
    const std::string png = work + "/depth/" + ZeroPadded(static_cast<uint64_t>(i), 6) + ".png";
    cv::imwrite(png, cv::Mat(f.height, f.width, CV_16U, f.depth_mm.data()));
    list << std::filesystem::absolute(png).string();
    const Eigen::Matrix4d m = pose.Inverse().Matrix();
    for (int r = 0; r < 4; ++r) {
      for (int cc = 0; cc < 4; ++cc) list << " " << m(r, cc);
    }
    list << "\n";
    depth.push_back(std::move(f));
    object_from_depth.push_back(pose);
  }
  WriteFileAtomically(work + "/frames.txt", list.str());

  // Ours.
  recon::TsdfFusion fusion(k, options);
  for (size_t i = 0; i < depth.size(); ++i) fusion.Integrate(depth[i], object_from_depth[i]);
  auto t0 = std::chrono::steady_clock::now();
  Mesh ours_mc;
  ours_mc.primitives.push_back(fusion.ExtractMesh());
  const double mc_s = Seconds(t0);
  // The Poisson input, the same for both: one point per voxel and the base on the bench.
  const recon::SurfacePoints surface = recon::WithBase(fusion.SurfaceOf(ours_mc.primitives[0]), 0.0f);
  t0 = std::chrono::steady_clock::now();
  Mesh ours;
  ours.primitives.push_back(recon::PoissonMesh(surface, 8, std::nullopt));
  const double poisson_s = Seconds(t0);
  {
    Mesh points;
    MeshPrimitive p;
    p.positions = surface.points;
    p.normals = surface.normals;
    points.primitives.push_back(p);
    SavePly(work + "/surface.ply", points);
  }

  // Open3D on the same frames and points.
  const std::string cmd = "/usr/bin/python3 " SAR_SOURCE_DIR "/tests/scan_bench_open3d.py " + work + " " +
                          std::to_string(options.voxel_m) + " " + std::to_string(options.truncation_m) + " 8 > " +
                          work + "/open3d.txt 2>" + work + "/open3d.log";
  if (std::system(cmd.c_str()) != 0) {
    std::printf("scan_bench: Open3D failed (is python3-open3d installed? ./setup.sh installs it); see %s/open3d.log\n",
                work.c_str());
    return 1;
  }
  std::map<std::string, std::string> o3d;
  {
    std::ifstream in(work + "/open3d.txt");
    std::string key, value;
    while (in >> key >> value) o3d[key] = value;
  }
  const double o3d_integrate = std::stod(o3d["integrate_s"]), o3d_mc = std::stod(o3d["marching_cubes_s"]),
               o3d_poisson = std::stod(o3d["poisson_s"]);
  const Mesh truth = LoadMesh(mesh_path);
  const Accuracy a_ours = ToTruth(ours, truth), a_ours_mc = ToTruth(ours_mc, truth);
  const Accuracy a_mc = ToTruth(LoadMesh(work + "/open3d_mc.ply"), truth);
  const Accuracy a_o3d_poisson = ToTruth(LoadMesh(work + "/open3d_poisson.ply"), truth);

  const double n = static_cast<double>(depth.size());
  std::printf(
      "scan_bench: %d frames of %dx%d (simulated turntable, Kinect noise, the demo housing), voxel %.1f mm, "
      "truncation %.1f mm; Open3D %s; %u threads\n",
      frames,
      k.width,
      k.height,
      1000 * options.voxel_m,
      1000 * options.truncation_m,
      o3d["open3d_version"].c_str(),
      std::max(1u, std::thread::hardware_concurrency()));
  std::printf("  %-44s %11s %11s %8s\n", "", "ours", "Open3D", "speed-up");
  std::printf("  %-44s %8.2f ms %8.2f ms %7.1fx\n",
              "TSDF integration per frame",
              1000 * fusion.integrate_seconds() / n,
              1000 * o3d_integrate / n,
              o3d_integrate / fusion.integrate_seconds());
  std::printf("  %-44s %8.3f s  %8.3f s  %7.1fx\n",
              "surface extraction (ours: tetrahedra, O3D: cubes)",
              mc_s,
              o3d_mc,
              o3d_mc / mc_s);
  std::printf("  %-44s %8.2f s  %8.2f s  %7.1fx\n",
              "Poisson, depth 8, the same oriented points",
              poisson_s,
              o3d_poisson,
              o3d_poisson / poisson_s);
  std::printf("  %-44s %11zu %11s\n",
              "  extracted triangles",
              ours_mc.TriangleCount(),
              o3d["marching_cubes_triangles"].c_str());
  std::printf("  %-44s %5.2f / %4.2f %5.2f / %4.2f mm (mean / p95)\n",
              "extracted surface to the true mesh",
              1000 * a_ours_mc.mean,
              1000 * a_ours_mc.p95,
              1000 * a_mc.mean,
              1000 * a_mc.p95);
  std::printf("  %-44s %5.2f / %4.2f %5.2f / %4.2f mm (mean / p95)\n",
              "Poisson mesh to the true mesh",
              1000 * a_ours.mean,
              1000 * a_ours.p95,
              1000 * a_o3d_poisson.mean,
              1000 * a_o3d_poisson.p95);
  std::printf("  %-44s %11s %11s\n",
              "Poisson mesh watertight",
              recon::OpenEdges(ours.primitives[0]) == 0 ? "yes" : "no",
              o3d["poisson_watertight"] == "1" ? "yes" : "no");
  return 0;
}
