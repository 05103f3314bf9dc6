// Recording and replay: 16-bit PNG depth, 8-bit PNG colour and infrared, and an OpenCV FileStorage
// index.
#include <cstring>
#include <deque>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/core/yaml.h"
#include "sar/sensing/frames.h"

namespace sar {
namespace {

namespace fs = std::filesystem;

std::string FrameName(uint64_t index) { return ZeroPadded(index, 6) + ".png"; }

void WriteIntrinsics(cv::FileStorage& fs, const std::string& name, const PinholeCamera& k) {
  fs << name << "{"
     << "width" << k.width << "height" << k.height << "fx" << k.fx << "fy" << k.fy << "skew" << k.skew << "cx" << k.cx
     << "cy" << k.cy << "distortion"
     << "[" << k.distortion.k1 << k.distortion.k2 << k.distortion.p1 << k.distortion.p2 << k.distortion.k3 << "]"
     << "}";
}

PinholeCamera ReadIntrinsics(const cv::FileNode& n, const std::string& file, const std::string& key) {
  if (n.empty()) throw InputError({file, 0, 0, key}, "required key is missing");
  PinholeCamera k;
  k.width = static_cast<int>(n["width"]);
  k.height = static_cast<int>(n["height"]);
  k.fx = static_cast<double>(n["fx"]);
  k.fy = static_cast<double>(n["fy"]);
  k.skew = static_cast<double>(n["skew"]);
  k.cx = static_cast<double>(n["cx"]);
  k.cy = static_cast<double>(n["cy"]);
  const cv::FileNode d = n["distortion"];
  if (d.size() == 5) k.distortion = {d[0], d[1], d[2], d[3], d[4]};
  const std::string problem = k.Problem();
  if (!problem.empty()) throw InputError({file, 0, 0, key}, problem);
  return k;
}

enum class Stream { kDepth, kColor, kInfrared };
const char* StreamName(Stream s) { return s == Stream::kDepth ? "depth" : s == Stream::kColor ? "color" : "ir"; }

struct Entry {
  Stream stream = Stream::kDepth;
  uint64_t index = 0;
  double t = 0;
  std::string file;
};

}  // namespace

struct Recorder::Impl {
  std::string folder;
  std::vector<Entry> entries;
  std::optional<PinholeCamera> depth_k, color_k;
  bool closed = false;
};

Recorder::Recorder(std::string folder) : impl_(std::make_unique<Impl>()) {
  impl_->folder = std::move(folder);
  std::error_code ec;
  fs::create_directories(impl_->folder + "/depth", ec);
  fs::create_directories(impl_->folder + "/color", ec);
  if (ec) throw InputError({impl_->folder, 0, 0, ""}, "cannot create the recording folder: " + ec.message());
}

Recorder::~Recorder() {
  try {
    Close();
  } catch (...) {  // a destructor must not throw; Close() reports errors when called directly
  }
}

void Recorder::Write(const DepthFrame& f) {
  cv::Mat m(f.height, f.width, CV_16UC1, const_cast<uint16_t*>(f.depth_mm.data()));
  const std::string rel = "depth/" + FrameName(f.index);
  std::vector<uchar> png;
  cv::imencode(".png", m, png);
  WriteFileAtomically(impl_->folder + "/" + rel,
                      std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
  SAR_CHECK_MSG(f.intrinsics.width == f.width && f.intrinsics.height == f.height,
                "depth frame without matching intrinsics");
  impl_->depth_k = f.intrinsics;
  impl_->entries.push_back({Stream::kDepth, f.index, f.timestamp_s, rel});
}

void Recorder::Write(const ColorFrame& f) {
  const std::string rel = "color/" + FrameName(f.index);
  SavePng(impl_->folder + "/" + rel, f.image);
  if (f.intrinsics.width > 0) impl_->color_k = f.intrinsics;  // a camera without calibration has none
  impl_->entries.push_back({Stream::kColor, f.index, f.timestamp_s, rel});
}

void Recorder::WriteInfrared(const ColorFrame& f) {
  std::error_code ec;
  fs::create_directories(impl_->folder + "/ir", ec);
  const std::string rel = "ir/" + FrameName(f.index);
  SavePng(impl_->folder + "/" + rel, f.image);
  impl_->entries.push_back({Stream::kInfrared, f.index, f.timestamp_s, rel});
}

void Recorder::Close() {
  if (impl_->closed) return;
  impl_->closed = true;
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "version" << 1;
  if (impl_->depth_k) WriteIntrinsics(fs, "depth_intrinsics", *impl_->depth_k);
  if (impl_->color_k) WriteIntrinsics(fs, "color_intrinsics", *impl_->color_k);
  fs << "frames"
     << "[";
  for (const Entry& e : impl_->entries) {
    // Timestamps as text with 17 digits, so a replay gives back the same double.
    char t[40];
    snprintf(t, sizeof t, "%.17g", e.t);
    fs << "{"
       << "kind" << StreamName(e.stream) << "index" << static_cast<int>(e.index) << "t" << std::string(t) << "file"
       << e.file << "}";
  }
  fs << "]";
  WriteFileAtomically(impl_->folder + "/recording.yml", fs.releaseAndGetString());
}

namespace {

class ReplaySource final : public FrameSource {
 public:
  explicit ReplaySource(std::string folder) : folder_(std::move(folder)) {
    const std::string index = folder_ + "/recording.yml";
    cv::FileStorage fs;
    try {
      if (!fs.open(index, cv::FileStorage::READ))
        throw InputError({index, 0, 0, ""}, "no recording here (recording.yml missing)");
    } catch (const cv::Exception& e) {
      throw InputError({index, 0, 0, ""}, "not a readable recording index: " + e.msg);
    }
    if (static_cast<int>(fs["version"]) != 1) throw InputError({index, 0, 0, "version"}, "unsupported version");
    if (!fs["depth_intrinsics"].empty()) depth_k_ = ReadIntrinsics(fs["depth_intrinsics"], index, "depth_intrinsics");
    if (!fs["color_intrinsics"].empty()) color_k_ = ReadIntrinsics(fs["color_intrinsics"], index, "color_intrinsics");
    for (const auto& n : fs["frames"]) {
      Entry e;
      const std::string kind = static_cast<std::string>(n["kind"]);
      e.stream = kind == "depth" ? Stream::kDepth : kind == "ir" ? Stream::kInfrared : Stream::kColor;
      e.index = static_cast<uint64_t>(static_cast<int>(n["index"]));
      e.t = std::stod(static_cast<std::string>(n["t"]));
      e.file = static_cast<std::string>(n["file"]);
      (e.stream == Stream::kDepth ? depth_ : e.stream == Stream::kColor ? color_ : ir_).push_back(e);
    }
    if (depth_.empty() && color_.empty() && ir_.empty())
      throw InputError({index, 0, 0, "frames"}, "the recording has no frames");
  }
  std::string Describe() const override { return "replay of " + folder_; }
  bool HasDepth() const override { return !depth_.empty(); }
  bool HasColor() const override { return !color_.empty(); }

  std::optional<DepthFrame> NextDepth() override {
    if (depth_.empty()) return std::nullopt;
    const Entry e = depth_.front();
    depth_.pop_front();
    const std::string path = folder_ + "/" + e.file;
    const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
    if (m.empty() || m.type() != CV_16UC1) throw InputError({path, 0, 0, ""}, "missing or not a 16-bit depth PNG");
    if (!depth_k_ || m.cols != depth_k_->width || m.rows != depth_k_->height) {
      throw InputError({path, 0, 0, ""}, "depth image size does not match the recorded intrinsics");
    }
    DepthFrame f;
    f.index = e.index;
    f.timestamp_s = e.t;
    f.intrinsics = *depth_k_;
    f.width = m.cols;
    f.height = m.rows;
    f.depth_mm.resize(m.total());
    std::memcpy(f.depth_mm.data(), m.ptr<uint16_t>(), m.total() * 2);
    return f;
  }

  std::optional<ColorFrame> NextColor() override {
    std::optional<ColorFrame> f = PopImageFrame(color_);
    if (f && color_k_) f->intrinsics = *color_k_;
    return f;
  }

  bool HasInfrared() const override { return !ir_.empty(); }
  std::optional<ColorFrame> NextInfrared() override {
    std::string path;
    std::optional<ColorFrame> f = PopImageFrame(ir_, &path);
    if (!f) return f;
    if (!depth_k_ || f->image.width != depth_k_->width || f->image.height != depth_k_->height) {
      throw InputError({path, 0, 0, ""},
                       "an infrared image must have the depth image's size and intrinsics (recorded with it)");
    }
    f->intrinsics = *depth_k_;
    return f;
  }

 private:
  // The next image of `queue`, read from its file (whose path goes to `path` when given).
  std::optional<ColorFrame> PopImageFrame(std::deque<Entry>& queue, std::string* path = nullptr) {
    if (queue.empty()) return std::nullopt;
    const Entry e = queue.front();
    queue.pop_front();
    ColorFrame f;
    f.index = e.index;
    f.timestamp_s = e.t;
    f.image = LoadImage(folder_ + "/" + e.file);
    if (path) *path = folder_ + "/" + e.file;
    return f;
  }

  std::string folder_;
  std::optional<PinholeCamera> depth_k_, color_k_;
  std::deque<Entry> depth_, color_, ir_;
};

}  // namespace

std::unique_ptr<FrameSource> OpenReplay(const std::string& folder) { return std::make_unique<ReplaySource>(folder); }

void SaveColorOffset(const std::string& folder, const Pose& depth_from_camera) {
  std::ostringstream os;
  os.precision(9);
  const auto& t = depth_from_camera.translation();
  const auto& q = depth_from_camera.rotation();
  os << "# sar scan: the colour camera in the depth sensor's frame (depth_from_camera)\n"
     << "translation: [" << t.x() << ", " << t.y() << ", " << t.z() << "]\n"
     << "rotation_xyzw: [" << q.x() << ", " << q.y() << ", " << q.z() << ", " << q.w() << "]\n";
  WriteFileAtomically(folder + "/color_offset.yaml", os.str());
}

std::optional<Pose> LoadColorOffset(const std::string& folder) {
  const std::string path = folder + "/color_offset.yaml";
  if (!std::filesystem::exists(path)) return std::nullopt;
  const YamlNode root = YamlNode::LoadFile(path);
  const std::vector<double> t = root["translation"].AsDoubles(3);
  const std::vector<double> q = root["rotation_xyzw"].AsDoubles(4);
  return Pose(Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized(), {t[0], t[1], t[2]});
}

void SavePassStarts(const std::string& folder, const std::vector<uint64_t>& starts) {
  std::ostringstream os;
  os << "# sar scan: where each pass starts (depth frames before it)\npass_starts: [";
  for (size_t i = 0; i < starts.size(); ++i) os << (i ? ", " : "") << starts[i];
  os << "]\n";
  WriteFileAtomically(folder + "/passes.yaml", os.str());
}

std::vector<uint64_t> LoadPassStarts(const std::string& folder) {
  const std::string path = folder + "/passes.yaml";
  if (!std::filesystem::exists(path)) return {0};
  const YamlNode root = YamlNode::LoadFile(path);
  std::vector<uint64_t> starts;
  for (const YamlNode& item : root["pass_starts"].Items()) {
    const int d = item.AsInt();
    if ((starts.empty() && d != 0) || (!starts.empty() && d <= static_cast<int>(starts.back()))) {
      throw InputError({path, 0, 0, "pass_starts"}, "pass_starts must be frame counts rising from 0, e.g. [0, 121]");
    }
    starts.push_back(static_cast<uint64_t>(d));
  }
  if (starts.empty()) throw InputError({path, 0, 0, "pass_starts"}, "pass_starts is empty");
  return starts;
}

}  // namespace sar
