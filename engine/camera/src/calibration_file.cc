#include "sar/camera/calibration_file.h"

#include <cmath>
#include <opencv2/core.hpp>

#include "sar/core/error.h"
#include "sar/core/paths.h"

namespace sar {
namespace {

[[noreturn]] void Fail(const std::string& path, const std::string& key, const std::string& msg) {
  throw InputError({path, 0, 0, key}, msg);
}

cv::Mat ReadMatrix(const cv::FileNode& parent,
                   const std::string& path,
                   const std::string& device,
                   const std::string& name,
                   int rows,
                   int cols) {
  const std::string key = device + "." + name;
  const cv::FileNode node = parent[name];
  if (node.empty()) Fail(path, key, "required key is missing");
  cv::Mat m;
  try {
    node >> m;
  } catch (const cv::Exception&) {
    Fail(path, key, "expected an !!opencv-matrix");
  }
  if (m.empty()) Fail(path, key, "expected an !!opencv-matrix");
  if (m.total() != static_cast<size_t>(rows * cols) || (m.rows != rows && m.cols != rows * cols)) {
    Fail(path,
         key,
         "expected a " + std::to_string(rows) + "x" + std::to_string(cols) + " matrix, got " + std::to_string(m.rows) +
             "x" + std::to_string(m.cols));
  }
  m.convertTo(m, CV_64F);
  m = m.reshape(1, rows);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (!std::isfinite(m.at<double>(i, j))) Fail(path, key, "contains a non-finite value");
    }
  }
  return m;
}

int ReadInt(const cv::FileNode& parent, const std::string& path, const std::string& key_path, const std::string& name) {
  const cv::FileNode node = parent[name];
  if (node.empty()) Fail(path, key_path, "required key is missing");
  if (!node.isInt()) Fail(path, key_path, "expected a whole number");
  return static_cast<int>(node);
}

DeviceCalibration ReadDevice(const cv::FileStorage& fs, const std::string& path, const std::string& name) {
  const cv::FileNode node = fs[name];
  if (node.empty() || !node.isMap()) Fail(path, name, "device listed in 'devices' has no map of its own");
  DeviceCalibration d;
  d.name = name;
  const int w = ReadInt(node, path, name + ".image_width", "image_width");
  const int h = ReadInt(node, path, name + ".image_height", "image_height");
  const cv::Mat k = ReadMatrix(node, path, name, "camera_matrix", 3, 3);
  const cv::Mat dist = ReadMatrix(node, path, name, "distortion_coefficients", 1, 5);
  const cv::Mat pose = ReadMatrix(node, path, name, "workbench_from_device", 4, 4);
  if (k.at<double>(1, 0) != 0 || k.at<double>(2, 0) != 0 || k.at<double>(2, 1) != 0 || k.at<double>(2, 2) != 1) {
    Fail(path, name + ".camera_matrix", "expected [fx s cx; 0 fy cy; 0 0 1]");
  }
  Eigen::Matrix3d ke;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) ke(i, j) = k.at<double>(i, j);
  const Distortion dd{dist.at<double>(0, 0),
                      dist.at<double>(0, 1),
                      dist.at<double>(0, 2),
                      dist.at<double>(0, 3),
                      dist.at<double>(0, 4)};
  d.intrinsics = PinholeCamera::FromK(w, h, ke, dd);
  const std::string problem = d.intrinsics.Problem();
  if (!problem.empty()) Fail(path, name, problem);

  Eigen::Matrix4d pe;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) pe(i, j) = pose.at<double>(i, j);
  const Eigen::Matrix3d r = pe.topLeftCorner<3, 3>();
  if ((pe.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9 ||
      (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 || r.determinant() < 0) {
    Fail(path,
         name + ".workbench_from_device",
         "not a rigid transform (rotation must be orthonormal, last row 0 0 0 1)");
  }
  d.workbench_from_device = Pose::FromMatrix(pe);
  const cv::FileNode rms = node["rms_reprojection_error_px"];
  if (!rms.empty()) {
    if (!rms.isReal() && !rms.isInt()) Fail(path, name + ".rms_reprojection_error_px", "expected a number");
    d.rms_reprojection_error_px = static_cast<double>(rms);
  }
  const cv::FileNode corr = node["depth_correction"];
  if (!corr.empty()) {
    const std::string key = name + ".depth_correction";
    if (!corr.isMap()) Fail(path, key, "expected a map (image_width, image_height, inverse_depth_offset_per_m)");
    DepthCorrection c;
    c.width = ReadInt(corr, path, key + ".image_width", "image_width");
    c.height = ReadInt(corr, path, key + ".image_height", "image_height");
    cv::Mat m;
    try {
      corr["inverse_depth_offset_per_m"] >> m;
    } catch (const cv::Exception&) {
      Fail(path, key + ".inverse_depth_offset_per_m", "expected an !!opencv-matrix");
    }
    if (m.empty()) Fail(path, key + ".inverse_depth_offset_per_m", "required key is missing or not a matrix");
    m.convertTo(m, CV_64F);
    c.rows = m.rows;
    c.cols = m.cols;
    for (int i = 0; i < m.rows; ++i)
      for (int j = 0; j < m.cols; ++j) c.inverse_depth_offset_per_m.push_back(m.at<double>(i, j));
    if (const std::string why = c.Problem(); !why.empty()) Fail(path, key, why);
    d.depth_correction = std::move(c);
  }
  return d;
}

}  // namespace

const DeviceCalibration* CalibrationFile::Find(const std::string& name) const {
  for (const auto& d : devices) {
    if (d.name == name) return &d;
  }
  return nullptr;
}

CalibrationFile LoadCalibrationFile(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) Fail(path, "", "cannot open calibration file (does it exist?)");
  } catch (const cv::Exception& e) {
    Fail(path, "", "not a readable OpenCV FileStorage file: " + e.msg);
  }
  const cv::FileNode version = fs["version"];
  if (version.empty()) Fail(path, "version", "required key is missing");
  if (!version.isInt() || static_cast<int>(version) != CalibrationFile::kVersion) {
    Fail(path,
         "version",
         "unsupported version (this build reads version " + std::to_string(CalibrationFile::kVersion) + ")");
  }
  const cv::FileNode devices = fs["devices"];
  if (devices.empty() || !devices.isSeq()) Fail(path, "devices", "expected a list of device names");
  CalibrationFile out;
  for (const auto& item : devices) {
    if (!item.isString()) Fail(path, "devices", "expected a list of device names");
    out.devices.push_back(ReadDevice(fs, path, static_cast<std::string>(item)));
  }
  return out;
}

DeviceCalibration LoadDeviceCalibration(const std::string& path, const std::string& device) {
  const CalibrationFile file = LoadCalibrationFile(path);
  const DeviceCalibration* d = file.Find(device);
  if (!d) Fail(path, "devices", "no device named '" + device + "' in this calibration file");
  return *d;
}

void SaveCalibrationFile(const std::string& path, const CalibrationFile& file) {
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "version" << CalibrationFile::kVersion;
  fs << "devices"
     << "[";
  for (const auto& d : file.devices) fs << d.name;
  fs << "]";
  for (const auto& d : file.devices) {
    d.intrinsics.Check();
    const Eigen::Matrix3d k = d.intrinsics.K();
    cv::Mat km(3, 3, CV_64F), pm(4, 4, CV_64F);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) km.at<double>(i, j) = k(i, j);
    const Eigen::Matrix4d p = d.workbench_from_device.Matrix();
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) pm.at<double>(i, j) = p(i, j);
    const Distortion& dd = d.intrinsics.distortion;
    const cv::Mat dist = (cv::Mat_<double>(1, 5) << dd.k1, dd.k2, dd.p1, dd.p2, dd.k3);
    fs << d.name << "{";
    fs << "image_width" << d.intrinsics.width << "image_height" << d.intrinsics.height;
    fs << "camera_matrix" << km << "distortion_coefficients" << dist;
    fs << "workbench_from_device" << pm;
    if (d.rms_reprojection_error_px) fs << "rms_reprojection_error_px" << *d.rms_reprojection_error_px;
    if (const auto& c = d.depth_correction) {
      if (const std::string problem = c->Problem(); !problem.empty())
        throw InputError({path, 0, 0, d.name + ".depth_correction"}, "not saved: " + problem);
      cv::Mat m(c->rows, c->cols, CV_64F);
      for (int i = 0; i < c->rows; ++i)
        for (int j = 0; j < c->cols; ++j) m.at<double>(i, j) = c->inverse_depth_offset_per_m[i * c->cols + j];
      fs << "depth_correction"
         << "{"
         << "image_width" << c->width << "image_height" << c->height << "inverse_depth_offset_per_m" << m << "}";
    }
    fs << "}";
  }
  WriteFileAtomically(path, fs.releaseAndGetString());
}

}  // namespace sar
