#include "sar/calib/capture_io.h"

#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "sar/core/error.h"
#include "sar/core/paths.h"

namespace sar::calib {
namespace {

std::string PatternFile(const std::string& folder, const std::string& pose, size_t i) {
  return folder + "/" + pose + "/pattern_" + ZeroPadded(i, 2) + ".png";
}

}  // namespace

void SavePoseCapture(const std::string& folder, const std::string& pose, const std::vector<Image>& images) {
  for (size_t i = 0; i < images.size(); ++i) {
    const Image& img = images[i];
    cv::Mat grey(img.height, img.width, CV_8UC1);
    for (size_t p = 0; p < grey.total(); ++p) grey.data[p] = img.rgba[p * 4];  // the red channel, as decoding uses
    std::vector<uchar> png;
    cv::imencode(".png", grey, png);
    WriteFileAtomically(PatternFile(folder, pose, i),
                        std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
  }
}

void SaveCaptureInfo(const std::string& folder, const CaptureInfo& info) {
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "version" << CaptureInfo::kVersion << "projector_width" << info.projector_width << "projector_height"
     << info.projector_height << "board_inner_cols" << info.board.inner_cols << "board_inner_rows"
     << info.board.inner_rows << "board_square_m" << info.board.square_m << "poses"
     << "[";
  for (const auto& p : info.poses) fs << p;
  fs << "]";
  cv::Mat m(4, 4, CV_64F);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m.at<double>(i, j) = info.workbench_from_first_board.Matrix()(i, j);
  fs << "workbench_from_first_board" << m;
  WriteFileAtomically(folder + "/capture.yml", fs.releaseAndGetString());
}

CaptureInfo LoadCaptureInfo(const std::string& folder) {
  const std::string path = folder + "/capture.yml";
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ))
      throw InputError({path, 0, 0, ""}, "no capture here (capture.yml missing): run `sar calibrate capture` first");
  } catch (const cv::Exception& e) {
    throw InputError({path, 0, 0, ""}, "not a readable capture index: " + e.msg);
  }
  auto get_int = [&](const char* key) {
    const cv::FileNode n = fs[key];
    if (n.empty() || !n.isInt()) throw InputError({path, 0, 0, key}, "required whole number is missing");
    return static_cast<int>(n);
  };
  if (get_int("version") != CaptureInfo::kVersion) throw InputError({path, 0, 0, "version"}, "unsupported version");
  CaptureInfo info;
  info.projector_width = get_int("projector_width");
  info.projector_height = get_int("projector_height");
  info.board.inner_cols = get_int("board_inner_cols");
  info.board.inner_rows = get_int("board_inner_rows");
  info.board.square_m = static_cast<double>(fs["board_square_m"]);
  if (!(info.board.square_m > 0))
    throw InputError({path, 0, 0, "board_square_m"}, "must be a positive length in metres");
  for (const auto& p : fs["poses"]) info.poses.push_back(static_cast<std::string>(p));
  if (info.poses.empty()) throw InputError({path, 0, 0, "poses"}, "the capture has no poses");
  if (const cv::FileNode n = fs["workbench_from_first_board"]; !n.empty()) {
    cv::Mat m;
    n >> m;
    if (m.rows != 4 || m.cols != 4 || m.type() != CV_64F)
      throw InputError({path, 0, 0, "workbench_from_first_board"}, "must be a 4x4 matrix of doubles");
    Eigen::Matrix4d e;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) e(i, j) = m.at<double>(i, j);
    const Eigen::Matrix3d r = e.topLeftCorner<3, 3>();
    if ((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 || std::abs(r.determinant() - 1) > 1e-6)
      throw InputError({path, 0, 0, "workbench_from_first_board"}, "is not a rigid transform");
    info.workbench_from_first_board = Pose::FromMatrix(e);
  }
  return info;
}

std::vector<BoardView> LoadAndDecode(const std::string& folder, const CaptureInfo& info, const DecodeOptions& options) {
  const GrayCodePatterns patterns = GrayCodePatterns::For(info.projector_width, info.projector_height);
  std::vector<BoardView> views;
  for (const std::string& pose : info.poses) {
    std::vector<Image> images;
    for (size_t i = 0; i < patterns.Count(); ++i) {
      const std::string file = PatternFile(folder, pose, i);
      const cv::Mat grey = cv::imread(file, cv::IMREAD_GRAYSCALE);
      if (grey.empty()) {
        throw InputError({file, 0, 0, ""},
                         "pattern image missing or unreadable (a " + std::to_string(patterns.Count()) +
                             "-image capture is expected for a " + std::to_string(info.projector_width) + "x" +
                             std::to_string(info.projector_height) + " projector)");
      }
      if (!images.empty() && (grey.cols != images[0].width || grey.rows != images[0].height)) {
        throw InputError({file, 0, 0, ""},
                         "image is " + std::to_string(grey.cols) + "x" + std::to_string(grey.rows) +
                             ", the first of this pose is " + std::to_string(images[0].width) + "x" +
                             std::to_string(images[0].height));
      }
      Image img(grey.cols, grey.rows);
      for (size_t p = 0; p < grey.total(); ++p) {
        img.rgba[p * 4] = img.rgba[p * 4 + 1] = img.rgba[p * 4 + 2] = grey.data[p];
        img.rgba[p * 4 + 3] = 255;
      }
      images.push_back(std::move(img));
    }
    BoardView v;
    v.name = pose;
    try {
      v.decoded = DecodeGrayCode(patterns, images, options);
    } catch (const InputError& e) {
      throw InputError({folder + "/" + pose, 0, 0, ""}, e.what());
    }
    v.white = std::move(images[0]);
    views.push_back(std::move(v));
  }
  return views;
}

}  // namespace sar::calib
