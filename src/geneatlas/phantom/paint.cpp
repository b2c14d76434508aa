#include "geneatlas/phantom/paint.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace geneatlas::phantom {
namespace {

constexpr double kPi = 3.141592653589793;
// BGR. Slide white, tissue OD per unit tone (pale violet-grey, RGB ~ 196 186 204), and
// precipitate OD per unit (NBT/BCIP purple-blue, RGB ~ 62 50 112 at OD 1).
constexpr double kPaper[3] = {246, 248, 249};
constexpr double kTissueOd[3] = {0.203, 0.296, 0.243};
constexpr double kStainOd[3] = {0.803, 1.609, 1.394};
constexpr int kTissueSteps = 1024;  // LUT entries per unit OD
constexpr int kStainSteps = 512;
constexpr double kMaxTissueOd = 2.0, kMaxStainOd = 6.0;

double hash_signed(std::uint64_t h) { return unit_double(h) * 2 - 1; }

// Values on a coarse lattice of nodes every `step` pixels, bilinearly interpolated.
class Lattice {
 public:
  template <class NodeValue>
  Lattice(cv::Size image, int step, NodeValue&& node_value)
      : step_(step), columns_(image.width / step + 2), rows_(image.height / step + 2) {
    values_.resize(static_cast<std::size_t>(columns_) * rows_);
    for (int j = 0; j < rows_; ++j)
      for (int i = 0; i < columns_; ++i) values_[static_cast<std::size_t>(j) * columns_ + i] = static_cast<float>(node_value(i, j));
    x_index_.resize(image.width);
    x_weight_.resize(image.width);
    for (int x = 0; x < image.width; ++x) {
      x_index_[x] = x / step;
      x_weight_[x] = static_cast<float>(x % step) / step;
    }
    row_.resize(columns_);
  }
  // Row y, interpolated between lattice rows, as plain pointers: the pixel loop stores
  // bytes, which may alias anything, so values it reads through members would be reloaded.
  struct Row {
    const float* values;
    const int* index;
    const float* weight;
    float at(int x) const {
      const int i = index[x];
      return values[i] + weight[x] * (values[i + 1] - values[i]);
    }
  };
  Row select_row(int y) {
    const int j = y / step_;
    const float w = static_cast<float>(y % step_) / step_;
    const float* a = &values_[static_cast<std::size_t>(j) * columns_];
    const float* b = a + columns_;
    for (int i = 0; i < columns_; ++i) row_[i] = a[i] + w * (b[i] - a[i]);
    return {row_.data(), x_index_.data(), x_weight_.data()};
  }
  // Bilinear value at any pixel position (for building one lattice from another).
  double value_at(int x, int y) const {
    const int i = std::min(x / step_, columns_ - 2), j = std::min(y / step_, rows_ - 2);
    const double u = std::min(1.0, static_cast<double>(x - i * step_) / step_);
    const double v = std::min(1.0, static_cast<double>(y - j * step_) / step_);
    const auto node = [&](int a, int b) { return static_cast<double>(values_[static_cast<std::size_t>(b) * columns_ + a]); };
    return (1 - v) * ((1 - u) * node(i, j) + u * node(i + 1, j)) + v * ((1 - u) * node(i, j + 1) + u * node(i + 1, j + 1));
  }

 private:
  int step_, columns_, rows_;
  std::vector<float> values_, row_, x_weight_;
  std::vector<int> x_index_;
};

// Multiplies the pixels of a disc by `factor` (per channel), anti-aliased at its rim.
void darken_disc(cv::Mat& image, const Vec2& centre, double radius, const cv::Vec3d& factor) {
  const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - radius - 1)));
  const int x1 = std::min(image.cols - 1, static_cast<int>(std::ceil(centre.x() + radius + 1)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - radius - 1)));
  const int y1 = std::min(image.rows - 1, static_cast<int>(std::ceil(centre.y() + radius + 1)));
  for (int y = y0; y <= y1; ++y) {
    auto* row = image.ptr<cv::Vec3b>(y);
    for (int x = x0; x <= x1; ++x) {
      const double d = std::hypot(x + 0.5 - centre.x(), y + 0.5 - centre.y());
      const double coverage = std::clamp(radius + 0.5 - d, 0.0, 1.0);
      if (coverage <= 0) continue;
      for (int c = 0; c < 3; ++c)
        row[x][c] = cv::saturate_cast<uchar>(row[x][c] * (1 - coverage * (1 - factor[c])));
    }
  }
}

// Adds a smooth bump (1 - d²/R²)² of height `peak` to a float image.
void add_bump(cv::Mat& od, const Vec2& centre, double radius, double peak) {
  const int x0 = std::max(0, static_cast<int>(centre.x() - radius));
  const int x1 = std::min(od.cols - 1, static_cast<int>(centre.x() + radius) + 1);
  const int y0 = std::max(0, static_cast<int>(centre.y() - radius));
  const int y1 = std::min(od.rows - 1, static_cast<int>(centre.y() + radius) + 1);
  const double inv_r2 = 1.0 / (radius * radius);
  for (int y = y0; y <= y1; ++y) {
    float* row = od.ptr<float>(y);
    const double dy2 = (y + 0.5 - centre.y()) * (y + 0.5 - centre.y());
    for (int x = x0; x <= x1; ++x) {
      const double dx = x + 0.5 - centre.x();
      const double t = 1 - (dx * dx + dy2) * inv_r2;
      if (t > 0) row[x] += static_cast<float>(peak * t * t);
    }
  }
}

}  // namespace

void stamp_cell(cv::Mat& stain_od, const Vec2& centre, double radius_px, double peak) {
  const double reach = radius_px + 0.5;
  const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - reach)));
  const int x1 = std::min(stain_od.cols - 1, static_cast<int>(std::floor(centre.x() + reach)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - reach)));
  const int y1 = std::min(stain_od.rows - 1, static_cast<int>(std::floor(centre.y() + reach)));
  const double reach2 = reach * reach, inv_r2 = 1.0 / (radius_px * radius_px);
  for (int y = y0; y <= y1; ++y) {
    float* row = stain_od.ptr<float>(y);
    const double dy = y + 0.5 - centre.y();
    for (int x = x0; x <= x1; ++x) {
      const double dx = x + 0.5 - centre.x();
      const double d2 = dx * dx + dy * dy;
      if (d2 >= reach2) continue;
      const double d = std::sqrt(d2);
      const double coverage = std::min(1.0, reach - d);
      // Slightly denser at the centre, as a stained soma is.
      const double profile = 1 - 0.2 * std::min(1.0, d2 * inv_r2);
      row[x] += static_cast<float>(peak * coverage * profile);
    }
  }
}

void add_contamination(cv::Mat& stain_od, Rng& rng, bool heavy, double pixel_size_um) {
  const double area_scale = static_cast<double>(stain_od.cols) * stain_od.rows / (3500.0 * 2000.0);
  const int stains = heavy ? 14 + rng.below(16) : 1 + rng.below(4);
  const int count = std::max(1, static_cast<int>(std::lround(stains * std::sqrt(area_scale))));
  for (int s = 0; s < count; ++s) {
    const Vec2 centre(rng.uniform(0, stain_od.cols), rng.uniform(0, stain_od.rows));
    const double spread_um = heavy ? rng.uniform(150, 900) : rng.uniform(60, 400);
    const double spread = spread_um / pixel_size_um;
    const double strength = heavy ? rng.uniform(0.3, 0.9) : rng.uniform(0.08, 0.35);
    // A random walk of bumps of mixed sizes: irregular splotches and streaks, not discs.
    const int blobs = heavy ? 40 + rng.below(60) : 10 + rng.below(30);
    Vec2 at = centre;
    double heading = rng.uniform(0, 2 * kPi);
    for (int b = 0; b < blobs; ++b) {
      heading += rng.normal(0, 0.9);
      at += spread * rng.uniform(0.05, 0.25) * Vec2(std::cos(heading), std::sin(heading));
      const double size = spread * std::pow(rng.uniform(), 2.0) * (heavy ? 0.6 : 0.45) + 2.0;
      add_bump(stain_od, at, size, strength * rng.uniform(0.3, 1.0) * std::min(1.0, 0.2 * spread / size));
    }
    // Precipitate granules: cell-sized dark grains, the part that fools a cell detector.
    const int granules = static_cast<int>(spread * spread * (heavy ? 0.01 : 0.004));
    for (int g = 0; g < granules; ++g) {
      const Vec2 at = centre + spread * 0.7 * Vec2(rng.normal(), rng.normal());
      stamp_cell(stain_od, at, rng.uniform(0.6, 2.2), rng.uniform(0.2, 0.9));
    }
  }
}

cv::Mat compose(const cv::Mat& labels, const TissueLook& look, const cv::Mat& stain_od,
                const cv::Mat& removed, const ComposeOptions& options) {
  const cv::Size size = labels.size();
  // Exponentials as tables: OD -> transmitted fraction per channel.
  const int tissue_entries = static_cast<int>(kMaxTissueOd * kTissueSteps) + 1;
  const int stain_entries = static_cast<int>(kMaxStainOd * kStainSteps) + 1;
  std::vector<float> tissue_lut(3 * tissue_entries), stain_lut(3 * stain_entries);
  for (int c = 0; c < 3; ++c) {
    for (int i = 0; i < tissue_entries; ++i)
      tissue_lut[c * tissue_entries + i] = static_cast<float>(kPaper[c] * std::exp(-kTissueOd[c] * i / kTissueSteps));
    for (int i = 0; i < stain_entries; ++i)
      stain_lut[c * stain_entries + i] = static_cast<float>(std::exp(-kStainOd[c] * i / kStainSteps));
  }
  const std::uint64_t seed = options.texture_seed;
  auto node_noise = [seed](std::uint64_t salt) {
    return [seed, salt](int i, int j) {
      return hash_signed(mix64(seed ^ salt ^ (static_cast<std::uint64_t>(j) << 32 | static_cast<std::uint32_t>(i))));
    };
  };
  Lattice coarse(size, 48, node_noise(0x1111));
  const auto medium = node_noise(0x2222);
  Lattice fine(size, 3, node_noise(0x3333));
  // Region tone (with the coarse and medium stain texture folded in) and the strength of
  // the fine grain, on a 12 px lattice: internal structures differ softly rather than
  // with a drawn border; holes and background count as average tissue.
  constexpr int kToneStep = 12;
  auto label_at = [&](int i, int j) {
    return labels.at<std::uint16_t>(std::min(j * kToneStep, size.height - 1), std::min(i * kToneStep, size.width - 1));
  };
  auto tone_at = [&](int i, int j) {
    const float t = look.tone[label_at(i, j)];
    return t > 0 ? t : 1.0f;
  };
  Lattice base(size, kToneStep, [&](int i, int j) {
    return tone_at(i, j) * (1.0 + 0.10 * coarse.value_at(i * kToneStep, j * kToneStep) + 0.07 * medium(i, j));
  });
  Lattice detail(size, kToneStep, [&](int i, int j) {
    const int l = label_at(i, j);
    return tone_at(i, j) * (look.tone[l] > 0 ? look.grain[l] : 0.15f);
  });
  // Illumination: off-centre vignetting and a linear gradient (or flat).
  Rng light_rng(options.illumination_seed);
  const double half_diagonal = 0.5 * std::hypot(size.width, size.height);
  const Vec2 hot_spot = 0.5 * Vec2(size.width, size.height) +
                        0.3 * half_diagonal * Vec2(light_rng.uniform(-1, 1), light_rng.uniform(-1, 1));
  const double vignetting = options.uneven_illumination ? light_rng.uniform(0.06, 0.14) : 0.0;
  const double gradient = options.uneven_illumination ? light_rng.uniform(0.0, 0.06) : 0.0;
  const double gradient_angle = light_rng.uniform(0, 2 * kPi);
  const Vec2 gradient_dir(std::cos(gradient_angle), std::sin(gradient_angle));
  constexpr int kLightStep = 32;
  Lattice light(size, kLightStep, [&](int i, int j) {
    const Vec2 p(i * kLightStep, j * kLightStep);
    const Vec2 r = (p - hot_spot) / half_diagonal;
    return 1.0 - vignetting * r.squaredNorm() - gradient * (0.5 + 0.5 * gradient_dir.dot((p - 0.5 * Vec2(size.width, size.height)) / half_diagonal));
  });

  cv::Mat image(size, CV_8UC3);
  const float paper[3] = {static_cast<float>(kPaper[0]), static_cast<float>(kPaper[1]), static_cast<float>(kPaper[2])};
  const float strength = static_cast<float>(options.stain_strength);
  const float* tone_of_label = look.tone.data();
  const float* tissue_table = tissue_lut.data();
  const float* stain_table = stain_lut.data();
  const int width = size.width;
  for (int y = 0; y < size.height; ++y) {
    const Lattice::Row fine_row = fine.select_row(y), base_row = base.select_row(y),
                       detail_row = detail.select_row(y), light_row = light.select_row(y);
    const auto* label_row = labels.ptr<std::uint16_t>(y);
    const auto* removed_row = removed.ptr<std::uint8_t>(y);
    const auto* stain_row = stain_od.ptr<float>(y);
    auto* out = image.ptr<uchar>(y);
    for (int x = 0; x < width; ++x) {
      const std::uint64_t h = mix64(seed ^ (static_cast<std::uint64_t>(y) * width + x));
      // 32-bit ints: converting those to float is one instruction, 64-bit ones are not.
      const float grain_noise = static_cast<float>(static_cast<int>(h & 0xffff)) * (1.0f / 32768.0f) - 1.0f;
      const float sensor = static_cast<float>(static_cast<int>((h >> 16) & 0xffff) + static_cast<int>((h >> 32) & 0xffff)) *
                               (1.0f / 65536.0f) - 1.0f;
      const int label = label_row[x];
      const bool is_tissue = label != 0 && removed_row[x] == 0 && tone_of_label[label] > 0;
      const float illumination = light_row.at(x);
      float b, g, r;
      if (!is_tissue && stain_row[x] == 0) {  // bare slide: the common case, made cheap
        b = paper[0] * illumination;
        g = paper[1] * illumination;
        r = paper[2] * illumination;
      } else {
        float tissue = 0;
        if (is_tissue)
          tissue = strength * (base_row.at(x) * (1.0f + 0.06f * grain_noise) + detail_row.at(x) * fine_row.at(x));
        const int ti = std::clamp(static_cast<int>(tissue * kTissueSteps), 0, tissue_entries - 1);
        const int si = std::clamp(static_cast<int>(stain_row[x] * kStainSteps), 0, stain_entries - 1);
        b = tissue_table[ti] * stain_table[si] * illumination;
        g = tissue_table[tissue_entries + ti] * stain_table[stain_entries + si] * illumination;
        r = tissue_table[2 * tissue_entries + ti] * stain_table[2 * stain_entries + si] * illumination;
      }
      const float noise = 2.0f * sensor + 0.5f;
      out[3 * x] = static_cast<uchar>(std::clamp(b + noise, 0.0f, 255.0f));
      out[3 * x + 1] = static_cast<uchar>(std::clamp(g + noise, 0.0f, 255.0f));
      out[3 * x + 2] = static_cast<uchar>(std::clamp(r + noise, 0.0f, 255.0f));
    }
  }
  return image;
}

void add_dust(cv::Mat& image, Rng& rng, double pixel_size_um) {
  const double area_scale = static_cast<double>(image.cols) * image.rows / (3500.0 * 2000.0);
  const int specks = static_cast<int>((40 + rng.below(160)) * area_scale) + 1;
  const double px = 3.3 / pixel_size_um;  // sizes below are for 3.3 µm pixels
  for (int s = 0; s < specks; ++s) {
    const Vec2 at(rng.uniform(0, image.cols), rng.uniform(0, image.rows));
    const double darkness = rng.uniform(0.25, 0.8);
    const cv::Vec3d factor(darkness * 0.92, darkness * 0.97, darkness);  // brownish grey
    const int parts = 1 + rng.below(3);
    for (int p = 0; p < parts; ++p)
      darken_disc(image, at + px * 1.5 * Vec2(rng.normal(), rng.normal()), px * rng.uniform(0.6, 2.8), factor);
  }
  const int fibres = static_cast<int>(rng.below(5) * std::sqrt(area_scale));
  for (int f = 0; f < fibres; ++f) {
    std::vector<cv::Point> path;
    Vec2 at(rng.uniform(0, image.cols), rng.uniform(0, image.rows));
    double heading = rng.uniform(0, 2 * kPi);
    const int steps = 15 + rng.below(50);
    for (int i = 0; i < steps; ++i) {
      path.emplace_back(cvRound(at.x() * 16), cvRound(at.y() * 16));
      heading += rng.normal(0, 0.15);
      at += 3 * px * Vec2(std::cos(heading), std::sin(heading));
    }
    const int grey = 90 + rng.below(70);
    cv::polylines(image, path, false, cv::Scalar(grey - 6, grey - 2, grey), 1, cv::LINE_AA, 4);
  }
}

void add_bubbles(cv::Mat& image, Rng& rng, double pixel_size_um) {
  const int bubbles = 1 + rng.below(3);
  for (int b = 0; b < bubbles; ++b) {
    const Vec2 centre(rng.uniform(0, image.cols), rng.uniform(0, image.rows));
    const double radius = rng.uniform(120, 700) / pixel_size_um;
    const double rim = std::max(1.5, rng.uniform(4, 10) / pixel_size_um);
    const double rim_darkness = rng.uniform(0.35, 0.6);
    const int x0 = std::max(0, static_cast<int>(centre.x() - radius - rim - 2));
    const int x1 = std::min(image.cols - 1, static_cast<int>(centre.x() + radius + rim + 2));
    const int y0 = std::max(0, static_cast<int>(centre.y() - radius - rim - 2));
    const int y1 = std::min(image.rows - 1, static_cast<int>(centre.y() + radius + rim + 2));
    for (int y = y0; y <= y1; ++y) {
      auto* row = image.ptr<cv::Vec3b>(y);
      for (int x = x0; x <= x1; ++x) {
        const double d = std::hypot(x + 0.5 - centre.x(), y + 0.5 - centre.y());
        const double from_rim = (d - radius) / rim;
        double factor = 1;
        if (std::abs(from_rim) < 1) factor = 1 - rim_darkness * (1 - from_rim * from_rim);  // dark rim
        else if (from_rim > -2.5 && from_rim <= -1) factor = 1.10;                          // bright inner ring
        else if (from_rim <= -2.5) factor = 1.025;                                          // clearer inside
        if (factor == 1) continue;
        for (int c = 0; c < 3; ++c) row[x][c] = cv::saturate_cast<uchar>(row[x][c] * factor);
      }
    }
  }
}

}  // namespace geneatlas::phantom
