#include "himm/server/embedders.h"

#include "himm/server/vector_math.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <unordered_map>

namespace himm::server {
namespace {

constexpr int kHueBins = 8, kSatBins = 4, kValBins = 4;  // 128 colour bins
constexpr int kQuadrantColourBins = 2 * 2 * 2;           // coarse colour per quadrant: 8
constexpr int kOrientationBins = 8;

void Normalise(std::vector<float>& v) {
  double n = 0;
  for (float x : v) n += static_cast<double>(x) * x;
  if (n <= 0) return;
  const float inv = static_cast<float>(1.0 / std::sqrt(n));
  for (float& x : v) x *= inv;
}

// Appends a histogram normalised to sum 1, square-rooted (Hellinger), times `weight`.
void AppendBlock(std::vector<float>& out, std::vector<float> hist, float weight) {
  const float sum = std::accumulate(hist.begin(), hist.end(), 0.0f);
  for (float h : hist) out.push_back(sum > 0 ? weight * std::sqrt(h / sum) : 0.0f);
}

// Function words: kept (question forms matter), at a fifth of the weight of content words.
bool IsStopWord(std::string_view w) {
  static constexpr std::string_view kWords[] = {
      "a",   "an",  "the", "is",  "are", "was",  "be",    "in",   "on",   "of", "to",
      "at",  "it",  "and", "or",  "for", "with", "there", "this", "that", "do", "does",
      "did", "can", "i",   "you", "we",  "my",   "me",    "by",   "from", "as", "into"};
  for (std::string_view s : kWords) {
    if (s == w) return true;
  }
  return false;
}

uint64_t Fnv(std::string_view s) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace

Result<Embedding> EmbedImage(const cv::Mat& bgr) {
  if (bgr.empty() || bgr.depth() != CV_8U || (bgr.channels() != 3 && bgr.channels() != 1)) {
    return Status::InvalidArgument("image embedder needs a non-empty 8-bit colour image");
  }
  cv::Mat colour = bgr.channels() == 3 ? bgr : cv::Mat();
  if (colour.empty()) cv::cvtColor(bgr, colour, cv::COLOR_GRAY2BGR);
  cv::Mat small, hsv, grey;
  cv::resize(colour, small, cv::Size(kBuiltinImageInputWidth, kBuiltinImageInputHeight), 0, 0,
             cv::INTER_AREA);
  cv::cvtColor(small, hsv, cv::COLOR_BGR2HSV);
  cv::cvtColor(small, grey, cv::COLOR_BGR2GRAY);
  cv::Mat gx, gy;
  cv::Sobel(grey, gx, CV_32F, 1, 0);
  cv::Sobel(grey, gy, CV_32F, 0, 1);

  // Whole-image colour histogram.
  std::vector<float> global(kHueBins * kSatBins * kValBins, 0.0f);
  // Per quadrant: a 4x4 hue-by-value layout histogram (16), a coarse colour histogram (8), and
  // an orientation histogram (8), 32 bins per quadrant, 128 in all.
  std::vector<std::vector<float>> layout(4, std::vector<float>(16, 0.0f));
  std::vector<std::vector<float>> coarse(4, std::vector<float>(kQuadrantColourBins, 0.0f));
  std::vector<std::vector<float>> orient(4, std::vector<float>(kOrientationBins, 0.0f));
  for (int y = 0; y < hsv.rows; ++y) {
    for (int x = 0; x < hsv.cols; ++x) {
      const cv::Vec3b p = hsv.at<cv::Vec3b>(y, x);  // H 0..179, S, V 0..255
      const int h = p[0] * kHueBins / 180, s = p[1] * kSatBins / 256, v = p[2] * kValBins / 256;
      global[static_cast<size_t>((h * kSatBins + s) * kValBins + v)] += 1;
      const size_t q = static_cast<size_t>((y * 2 / hsv.rows) * 2 + x * 2 / hsv.cols);
      layout[q][static_cast<size_t>((p[0] * 4 / 180) * 4 + p[2] * 4 / 256)] += 1;
      coarse[q]
            [static_cast<size_t>((p[0] * 2 / 180) * 4 + (p[1] * 2 / 256) * 2 + p[2] * 2 / 256)] +=
          1;
      const float dx = gx.at<float>(y, x), dy = gy.at<float>(y, x);
      const float mag = std::sqrt(dx * dx + dy * dy);
      if (mag > 8) {
        double a = std::atan2(dy, dx);  // -pi..pi, folded to 0..pi (undirected edges)
        if (a < 0) a += M_PI;
        orient[q][static_cast<size_t>(
            std::min(kOrientationBins - 1, static_cast<int>(a / M_PI * kOrientationBins)))] += mag;
      }
    }
  }
  Embedding e;
  e.space = std::string(kBuiltinImageSpace);
  e.values.reserve(kBuiltinImageDimension);
  AppendBlock(e.values, global, 1.0f);
  for (size_t q = 0; q < 4; ++q) {
    AppendBlock(e.values, layout[q], 0.5f);
    AppendBlock(e.values, coarse[q], 0.5f);
    AppendBlock(e.values, orient[q], 0.5f);
  }
  Normalise(e.values);
  return e;
}

// Everyday synonyms of household object names, mapped to one canonical word: robots' detectors
// and people's questions rarely agree on "fridge" or "refrigerator".
namespace {
std::string_view CanonicalWord(std::string_view w) {
  static const std::unordered_map<std::string_view, std::string_view> kCanonical = {
      {"fridge", "refrigerator"}, {"freezer", "refrigerator"},
      {"tv", "television"},       {"telly", "television"},
      {"couch", "sofa"},          {"settee", "sofa"},
      {"bin", "trashcan"},        {"wastebasket", "trashcan"},
      {"dustbin", "trashcan"},    {"garbage", "trashcan"},
      {"trash", "trashcan"},      {"houseplant", "plant"},
      {"wc", "toilet"},           {"loo", "toilet"},
      {"tub", "bathtub"},         {"bath", "bathtub"},
      {"basin", "sink"},          {"washbasin", "sink"},
      {"cooker", "stove"},        {"hob", "stove"},
      {"stovetop", "stove"},      {"bedside", "nightstand"},
      {"painting", "picture"},    {"artwork", "picture"},
      {"photo", "picture"},       {"poster", "picture"},
      {"carpet", "rug"},          {"bookcase", "bookshelf"},
      {"notebook", "laptop"},     {"display", "monitor"},
      {"screen", "monitor"},      {"armoire", "wardrobe"},
      {"sneakers", "shoes"},      {"cupboard", "cabinet"},
      {"faucet", "tap"},          {"drapes", "curtain"},
      {"curtains", "curtain"},    {"sofas", "sofa"},
  };
  auto it = kCanonical.find(w);
  if (it == kCanonical.end() && w.size() > 3 && w.back() == 's') {
    it = kCanonical.find(w.substr(0, w.size() - 1));
  }
  return it == kCanonical.end() ? w : it->second;
}
}  // namespace

Embedding EmbedText(std::string_view text) {
  Embedding e;
  e.space = std::string(kBuiltinTextSpace);
  e.values.assign(kBuiltinTextDimension, 0.0f);
  std::vector<std::string> words;
  std::string word;
  for (char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (std::isalnum(c)) {
      word.push_back(static_cast<char>(std::tolower(c)));
    } else if (!word.empty()) {
      words.push_back(std::move(word));
      word.clear();
    }
  }
  if (!word.empty()) words.push_back(std::move(word));
  auto add = [&](std::string_view feature, float weight) {
    const uint64_t h = Fnv(feature);
    const float sign = (h >> 63) ? -1.0f : 1.0f;
    e.values[static_cast<size_t>(h % kBuiltinTextDimension)] += sign * weight;
  };
  auto add_word = [&](const std::string& w, float weight) {
    add("w:" + w, 2.0f * weight);
    const std::string bounded = "<" + w + ">";
    for (size_t n = 3; n <= 5; ++n) {
      for (size_t i = 0; i + n <= bounded.size(); ++i) {
        add(std::string_view(bounded).substr(i, n), weight);
      }
    }
  };
  for (const std::string& w : words) {
    const float weight = IsStopWord(w) ? 0.2f : 1.0f;
    const std::string_view canonical = CanonicalWord(w);
    if (canonical == w) {
      add_word(w, weight);
    } else {
      // A synonym counts as its canonical word, with a trace of its own spelling.
      add_word(std::string(canonical), weight);
      add_word(w, 0.3f * weight);
    }
  }
  Normalise(e.values);
  return e;
}

std::optional<Box3D> RegionBox3D(const cv::Mat& depth, const Intrinsics& k, const Pose& pose,
                                 const Box2D& box, const cv::Mat& mask, size_t max_samples) {
  if (depth.empty() || depth.type() != CV_32FC1) return std::nullopt;
  const cv::Rect bounds(0, 0, depth.cols, depth.rows);
  const cv::Rect r =
      cv::Rect(cv::Point(static_cast<int>(std::floor(box.x)), static_cast<int>(std::floor(box.y))),
               cv::Point(static_cast<int>(std::ceil(box.x + box.width)),
                         static_cast<int>(std::ceil(box.y + box.height)))) &
      bounds;
  const Eigen::Matrix3d rot = pose.orientation.normalized().toRotationMatrix();
  const double area = static_cast<double>(r.area());
  const int step = static_cast<int>(
      std::ceil(std::sqrt(area / static_cast<double>(std::max<size_t>(max_samples, 1)))));
  std::array<std::vector<double>, 3> coords;
  for (auto& c : coords) c.reserve(static_cast<size_t>(area / (step * step)) + 1);
  for (int v = r.y; v < r.y + r.height; v += step) {
    for (int u = r.x; u < r.x + r.width; u += step) {
      if (!mask.empty() && mask.at<uint8_t>(v, u) == 0) continue;
      const double d = depth.at<float>(v, u);
      if (!(d > 0) || !std::isfinite(d)) continue;
      const Eigen::Vector3d p =
          rot * Eigen::Vector3d((u + 0.5 - k.cx) / k.fx * d, (v + 0.5 - k.cy) / k.fy * d, d) +
          pose.position;
      for (int i = 0; i < 3; ++i) coords[static_cast<size_t>(i)].push_back(p[i]);
    }
  }
  if (coords[0].size() < 10) return std::nullopt;
  Box3D out;
  for (size_t i = 0; i < 3; ++i) {
    auto& c = coords[i];
    const size_t lo = c.size() * 5 / 100, hi = c.size() * 95 / 100;
    std::nth_element(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(lo), c.end());
    out.min[static_cast<int>(i)] = c[lo];
    std::nth_element(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(hi), c.end());
    out.max[static_cast<int>(i)] = c[hi];
  }
  return out;
}

float Cosine(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size() || a.empty()) return 0.0f;
  const float na = Dot(a.data(), a.data(), a.size());
  const float nb = Dot(b.data(), b.data(), b.size());
  if (!(na > 0) || !(nb > 0)) return 0.0f;
  return Dot(a.data(), b.data(), a.size()) / std::sqrt(na * nb);
}

}  // namespace himm::server
