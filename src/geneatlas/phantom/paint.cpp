#include "geneatlas/phantom/paint.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>

#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::phantom {
namespace {

constexpr double kPi = 3.141592653589793;
// BGR slide white.
constexpr double kPaper[3] = {246, 248, 249};
constexpr double kContaminationOd = 0.55;  // mean OD of one unit of contamination
constexpr int kTissueSteps = 1024;  // table entries per unit of mean OD
constexpr int kStainSteps = 512;
constexpr double kMaxTissueOd = 2.0, kMaxStainOd = 6.0;
constexpr int kTissueEntries = static_cast<int>(kMaxTissueOd * kTissueSteps) + 1;
constexpr int kStainEntries = static_cast<int>(kMaxStainOd * kStainSteps) + 1;
// The image is drawn in bands of rows: the precipitate OD of one band at a time stays in
// cache, instead of a full-size float image whose fresh pages cost more than the drawing.
constexpr int kBandRows = 8;
constexpr int kRowPadding = 64;  // row buffers run past the width up to a lattice span

double hash_signed(std::uint64_t h) { return unit_double(h) * 2 - 1; }

// Exponentials as tables: mean OD -> transmitted light per channel (times the slide white
// for the tissue), channel c at c * entries.
struct LightTables {
  std::vector<float> tissue, stain;
  LightTables(const Colour& tissue_colour, const Colour& stain_colour)
      : tissue(3 * kTissueEntries), stain(3 * kStainEntries) {
    for (int c = 0; c < 3; ++c) {
      for (int i = 0; i < kTissueEntries; ++i)
        tissue[c * kTissueEntries + i] =
            static_cast<float>(kPaper[c] * std::pow(10.0, -tissue_colour[c] * i / kTissueSteps));
      for (int i = 0; i < kStainEntries; ++i)
        stain[c * kStainEntries + i] = static_cast<float>(std::pow(10.0, -stain_colour[c] * i / kStainSteps));
    }
  }
};

// Values on a coarse lattice of nodes every `Step` pixels, bilinearly interpolated. Node
// (i, j) is node_value(i, j) rounded to float; nodes are computed when needed, two
// lattice rows at a time as the image rows are drawn top to bottom, so no lattice is
// stored whole.
template <int Step, class NodeValue>
class Lattice {
 public:
  Lattice(cv::Size image, NodeValue node_value)
      : node_value_(std::move(node_value)), columns_(image.width / Step + 2), rows_(image.height / Step + 2) {
    for (auto& r : node_rows_) r.resize(columns_);
    row_.resize(columns_);
  }
  // Row y into out[begin .. end): interpolated between lattice rows, then along the row
  // span by span (whole spans: out must hold end + Step values). Rows come in
  // increasing order.
  void expand_row(int y, float* out, int begin, int end) {
    const int j = y / Step;
    GENEATLAS_ASSERT(j >= lattice_row_, "lattice rows must be expanded top to bottom");
    if (j == lattice_row_ + 1) {
      std::swap(node_rows_[0], node_rows_[1]);
      compute_nodes(j + 1, node_rows_[1]);
    } else if (j != lattice_row_) {
      compute_nodes(j, node_rows_[0]);
      compute_nodes(j + 1, node_rows_[1]);
    }
    lattice_row_ = j;
    const float w = static_cast<float>(y % Step) / Step;
    const float* a = node_rows_[0].data();
    const float* b = node_rows_[1].data();
    for (int i = 0; i < columns_; ++i) row_[i] = a[i] + w * (b[i] - a[i]);
    for (int i = begin / Step; i * Step < end; ++i) {
      const float v = row_[i], d = row_[i + 1] - row_[i];
      float* span = out + i * Step;
      for (int t = 0; t < Step; ++t) span[t] = v + (static_cast<float>(t) / Step) * d;
    }
  }
  // Bilinear value at any pixel position (for building one lattice from another).
  double value_at(int x, int y) const {
    const int i = std::min(x / Step, columns_ - 2), j = std::min(y / Step, rows_ - 2);
    const double u = std::min(1.0, static_cast<double>(x - i * Step) / Step);
    const double v = std::min(1.0, static_cast<double>(y - j * Step) / Step);
    const auto node = [&](int a, int b) { return static_cast<double>(static_cast<float>(node_value_(a, b))); };
    return (1 - v) * ((1 - u) * node(i, j) + u * node(i + 1, j)) + v * ((1 - u) * node(i, j + 1) + u * node(i + 1, j + 1));
  }

 private:
  void compute_nodes(int j, std::vector<float>& row) const {
    for (int i = 0; i < columns_; ++i) row[i] = static_cast<float>(node_value_(i, j));
  }

  NodeValue node_value_;
  int columns_, rows_;
  int lattice_row_ = -2;  // node_rows_ hold lattice rows lattice_row_ and lattice_row_ + 1
  std::array<std::vector<float>, 2> node_rows_;
  std::vector<float> row_;
};

template <int Step, class NodeValue>
Lattice<Step, NodeValue> make_lattice(cv::Size image, NodeValue node_value) {
  return Lattice<Step, NodeValue>(image, std::move(node_value));
}

// The first and last image row a stamp touches (unclipped), and its first and last column.
struct StampBox {
  int x0, x1, y0, y1;
};
StampBox stamp_box(const Stamp& s) {
  const Vec2& c = s.centre;
  if (s.shape == Stamp::Shape::kCell) {
    const double reach = s.radius + 0.5;
    return {static_cast<int>(std::floor(c.x() - reach)), static_cast<int>(std::floor(c.x() + reach)),
            static_cast<int>(std::floor(c.y() - reach)), static_cast<int>(std::floor(c.y() + reach))};
  }
  return {static_cast<int>(c.x() - s.radius), static_cast<int>(c.x() + s.radius) + 1,
          static_cast<int>(c.y() - s.radius), static_cast<int>(c.y() + s.radius) + 1};
}

// The columns [begin, end) of a row outside which it is bare slide.
struct Span {
  int begin, end;
  void add(int b, int e) {
    begin = std::min(begin, b);
    end = std::max(end, e);
  }
};

// Adds the rows [first_row, end_row) of a stamp to `band`, whose row 0 is image row
// `first_row`, `width` floats per row, and widens `spans` (one per band row) to the
// columns it touches.
void draw_stamp(float* band, Span* spans, int width, int first_row, int end_row, const Stamp& s) {
  const StampBox box = stamp_box(s);
  const int x0 = std::max(0, box.x0), x1 = std::min(width - 1, box.x1);
  const int y0 = std::max(first_row, box.y0), y1 = std::min(end_row - 1, box.y1);
  if (x0 > x1) return;
  for (int y = y0; y <= y1; ++y) spans[y - first_row].add(x0, x1 + 1);
  const Vec2& c = s.centre;
  if (s.shape == Stamp::Shape::kCell) {
    const double reach = s.radius + 0.5;
    const double reach2 = reach * reach, inv_r2 = 1.0 / (s.radius * s.radius);
    for (int y = y0; y <= y1; ++y) {
      float* row = band + static_cast<std::size_t>(y - first_row) * width;
      const double dy = y + 0.5 - c.y();
      for (int x = x0; x <= x1; ++x) {
        const double dx = x + 0.5 - c.x();
        const double d2 = dx * dx + dy * dy;
        if (d2 >= reach2) continue;
        const double d = std::sqrt(d2);
        const double coverage = std::min(1.0, reach - d);
        // Slightly denser at the centre, as a stained soma is.
        const double profile = 1 - 0.2 * std::min(1.0, d2 * inv_r2);
        row[x] += static_cast<float>(s.peak * coverage * profile);
      }
    }
  } else {
    const double inv_r2 = 1.0 / (s.radius * s.radius);
    for (int y = y0; y <= y1; ++y) {
      float* row = band + static_cast<std::size_t>(y - first_row) * width;
      const double dy2 = (y + 0.5 - c.y()) * (y + 0.5 - c.y());
      for (int x = x0; x <= x1; ++x) {
        const double dx = x + 0.5 - c.x();
        const double t = 1 - (dx * dx + dy2) * inv_r2;
        if (t > 0) row[x] += static_cast<float>(s.peak * t * t);
      }
    }
  }
}

// The inputs of one image row, per pixel.
struct RowInputs {
  const float* fine;    // fine texture
  const float* base;    // tissue tone with the coarse texture
  const float* detail;  // strength of the fine texture
  const float* light;   // illumination
  const float* edge;    // edge shading factor of the tone
  const float* stain;   // precipitate OD
  const float* tint;    // tissue-coloured stamps' OD (non-expressing cells)
  const std::uint8_t* tissue;  // 255 on tissue, else 0
};

// Per-pixel scratch rows of draw_row.
struct RowScratch {
  explicit RowScratch(int width) : grain(width), noise(width), tissue_index(width), stain_index(width) {}
  std::vector<float> grain, noise;
  std::vector<int> tissue_index, stain_index;
};

// One row of the picture (BGR bytes). Pixel x's noise is mix64(seed ^ (first_pixel + x)).
// Outside `active` the row is bare slide (no tissue, no stain) and fine, base, detail and
// stain are not read there. The noise and index loops vectorise; the table look-ups
// and the byte stores stay scalar.
// `strength` is the mean OD of tissue of tone 1.
void draw_row(int width, Span active, std::uint64_t seed, std::uint64_t first_pixel, float strength,
              const RowInputs& in, const LightTables& tables, RowScratch& scratch, std::uint8_t* out) {
  float* grain = scratch.grain.data();
  float* noise = scratch.noise.data();
  int* tissue_index = scratch.tissue_index.data();
  int* stain_index = scratch.stain_index.data();
  for (int x = 0; x < width; ++x) {
    const std::uint64_t h = mix64(seed ^ (first_pixel + static_cast<std::uint64_t>(x)));
    // 32-bit ints: converting those to float is one instruction, 64-bit ones are not.
    grain[x] = static_cast<float>(static_cast<int>(h & 0xffff)) * (1.0f / 32768.0f) - 1.0f;
    const float sensor = static_cast<float>(static_cast<int>((h >> 16) & 0xffff) + static_cast<int>((h >> 32) & 0xffff)) *
                             (1.0f / 65536.0f) - 1.0f;
    noise[x] = 2.0f * sensor + 0.5f;  // + 0.5: the byte conversion truncates
  }
  // Local pointers: values read through `in` inside the loops would stop vectorisation.
  const float *base = in.base, *detail = in.detail, *fine = in.fine, *light = in.light, *stain = in.stain;
  const float *edge = in.edge, *tint = in.tint;
  const std::uint8_t* mask = in.tissue;
  for (int x = active.begin; x < active.end; ++x) {
    const float tissue =
        strength * edge[x] * (base[x] * (1.0f + 0.06f * grain[x]) + detail[x] * fine[x]) + tint[x];
    const int ti = std::clamp(static_cast<int>(tissue * kTissueSteps), 0, kTissueEntries - 1);
    // The mask is 0 or 255: a multiplier of 0 or 1 (a branch would stop vectorisation).
    tissue_index[x] = ti * (mask[x] >> 7);
    stain_index[x] = std::clamp(static_cast<int>(stain[x] * kStainSteps), 0, kStainEntries - 1);
  }
  const float paper[3] = {static_cast<float>(kPaper[0]), static_cast<float>(kPaper[1]), static_cast<float>(kPaper[2])};
  const float* tissue_table = tables.tissue.data();
  const float* stain_table = tables.stain.data();
  auto bare = [&](int begin, int end) {
    for (int x = begin; x < end; ++x)
      for (int c = 0; c < 3; ++c)
        out[3 * x + c] = static_cast<std::uint8_t>(std::clamp(paper[c] * light[x] + noise[x], 0.0f, 255.0f));
  };
  bare(0, active.begin);
  for (int x = active.begin; x < active.end; ++x) {
    const int ti = tissue_index[x], si = stain_index[x];
    for (int c = 0; c < 3; ++c) {
      const float value = tissue_table[c * kTissueEntries + ti] * stain_table[c * kStainEntries + si] * light[x];
      out[3 * x + c] = static_cast<std::uint8_t>(std::clamp(value + noise[x], 0.0f, 255.0f));
    }
  }
  bare(active.end, width);
}

// Multiplies the pixels of a disc by `factor` (per channel), anti-aliased at its rim.
void darken_disc(cv::Mat& image, const Vec2& centre, double radius, const cv::Vec3d& factor) {
  const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - radius - 1)));
  const int x1 = std::min(image.cols - 1, static_cast<int>(std::ceil(centre.x() + radius + 1)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - radius - 1)));
  const int y1 = std::min(image.rows - 1, static_cast<int>(std::ceil(centre.y() + radius + 1)));
  for (int y = y0; y <= y1; ++y) {
    auto* row = image.ptr<cv::Vec3b>(y);
    const double dy = y + 0.5 - centre.y();
    for (int x = x0; x <= x1; ++x) {
      const double dx = x + 0.5 - centre.x();
      const double coverage = std::clamp(radius + 0.5 - std::sqrt(dx * dx + dy * dy), 0.0, 1.0);
      if (coverage <= 0) continue;
      for (int c = 0; c < 3; ++c)
        row[x][c] = cv::saturate_cast<uchar>(row[x][c] * (1 - coverage * (1 - factor[c])));
    }
  }
}

}  // namespace

void add_contamination(std::vector<Stamp>& stamps, Rng& rng, bool heavy, double pixel_size_um, cv::Size canvas) {
  const double area_scale = static_cast<double>(canvas.width) * canvas.height / (3500.0 * 2000.0);
  const int stains = heavy ? 14 + rng.below(16) : 1 + rng.below(4);
  const int count = std::max(1, static_cast<int>(std::lround(stains * std::sqrt(area_scale))));
  for (int s = 0; s < count; ++s) {
    const Vec2 centre(rng.uniform(0, canvas.width), rng.uniform(0, canvas.height));
    const double spread_um = heavy ? rng.uniform(150, 900) : rng.uniform(60, 400);
    const double spread = spread_um / pixel_size_um;
    // Mean OD (the same splotches as when ODs were natural-log units of a purple-blue).
    const double strength = (heavy ? rng.uniform(0.3, 0.9) : rng.uniform(0.08, 0.35)) * kContaminationOd;
    // A random walk of bumps of mixed sizes: irregular splotches and streaks, not discs.
    const int blobs = heavy ? 40 + rng.below(60) : 10 + rng.below(30);
    Vec2 at = centre;
    double heading = rng.uniform(0, 2 * kPi);
    for (int b = 0; b < blobs; ++b) {
      heading += rng.normal(0, 0.9);
      at += spread * rng.uniform(0.05, 0.25) * Vec2(std::cos(heading), std::sin(heading));
      const double size = spread * std::pow(rng.uniform(), 2.0) * (heavy ? 0.6 : 0.45) + 2.0;
      const double peak = strength * rng.uniform(0.3, 1.0) * std::min(1.0, 0.2 * spread / size);
      stamps.push_back({at, size, peak, Stamp::Shape::kBump});
    }
    // Precipitate granules: cell-sized dark grains, the part that fools a cell detector.
    const int granules = static_cast<int>(spread * spread * (heavy ? 0.01 : 0.004));
    for (int g = 0; g < granules; ++g) {
      const Vec2 grain_at = centre + spread * 0.7 * Vec2(rng.normal(), rng.normal());
      // Peak drawn before radius: the order in which earlier versions (GCC evaluating
      // call arguments right to left) drew them, so their images are kept.
      const double peak = rng.uniform(0.2, 0.9) * kContaminationOd;
      stamps.push_back({grain_at, rng.uniform(0.6, 2.2), peak, Stamp::Shape::kCell});
    }
  }
}

double peak_fraction(double radius_um, double pixel_um, double smoothing_um) {
  const double radius = radius_um / pixel_um;
  const int half = static_cast<int>(std::ceil(radius + 3 * smoothing_um / pixel_um)) + 2;
  const int side = 2 * half + 1;
  constexpr int kOffsets = 6;
  double sum = 0;
  std::vector<float> band(static_cast<std::size_t>(side) * side);
  std::vector<Span> spans(side, Span{side, 0});
  for (int i = 0; i < kOffsets; ++i)
    for (int j = 0; j < kOffsets; ++j) {
      std::fill(band.begin(), band.end(), 0.0f);
      const Stamp s{Vec2(half + (i + 0.5) / kOffsets, half + (j + 0.5) / kOffsets), radius, 1.0};
      draw_stamp(band.data(), spans.data(), side, 0, side, s);
      cv::Mat image(side, side, CV_32F, band.data()), smoothed;
      cv::GaussianBlur(image, smoothed, cv::Size(), smoothing_um / pixel_um);
      double peak = 0;
      cv::minMaxLoc(smoothed, nullptr, &peak);
      sum += peak;
    }
  return sum / (kOffsets * kOffsets);
}

Colour stain_colour(double hue) {
  Colour c;
  for (int i = 0; i < 3; ++i) c[i] = kMeanStainColour[i] + hue * kStainHueAxis[i];
  return c;
}

cv::Mat compose(const cv::Mat& labels, const cv::Mat& tissue_mask, const TissueLook& look,
                const std::vector<Stamp>& stamps, const ComposeOptions& options) {
  const cv::Size size = labels.size();
  const int width = size.width, height = size.height;
  const std::uint64_t seed = options.texture_seed;
  auto node_noise = [seed](std::uint64_t salt) {
    return [seed, salt](int i, int j) {
      return hash_signed(mix64(seed ^ salt ^ (static_cast<std::uint64_t>(j) << 32 | static_cast<std::uint32_t>(i))));
    };
  };
  const auto coarse = make_lattice<48>(size, node_noise(0x1111));
  const auto medium = node_noise(0x2222);
  auto fine = make_lattice<3>(size, node_noise(0x3333));
  // Region tone (with the coarse and medium stain texture folded in) and the strength of
  // the fine grain, on a 12 px lattice: internal structures differ softly rather than
  // with a drawn border; holes and background count as average tissue.
  constexpr int kToneStep = 12;
  auto label_at = [&](int i, int j) {
    return labels.at<std::uint16_t>(std::min(j * kToneStep, height - 1), std::min(i * kToneStep, width - 1));
  };
  auto tone_at = [&](int i, int j) {
    const float t = look.tone[label_at(i, j)];
    return t > 0 ? t : 1.0f;
  };
  auto base = make_lattice<kToneStep>(size, [&](int i, int j) {
    return tone_at(i, j) * (1.0 + 0.10 * coarse.value_at(i * kToneStep, j * kToneStep) + 0.07 * medium(i, j));
  });
  auto detail = make_lattice<kToneStep>(size, [&](int i, int j) {
    const int l = label_at(i, j);
    return tone_at(i, j) * (look.tone[l] > 0 ? look.grain[l] : 0.15f);
  });
  const cv::Mat& anatomy_nodes = look.anatomy;
  auto anatomy = make_lattice<TissueLook::kAnatomyStep>(size, [&](int i, int j) {
    return anatomy_nodes.empty() ? 1.0f : anatomy_nodes.at<float>(std::min(j, anatomy_nodes.rows - 1), std::min(i, anatomy_nodes.cols - 1));
  });
  // Illumination: off-centre vignetting and a linear gradient (or flat).
  Rng light_rng(options.illumination_seed);
  const double half_diagonal = 0.5 * std::hypot(width, height);
  const Vec2 hot_spot = 0.5 * Vec2(width, height) +
                        0.3 * half_diagonal * Vec2(light_rng.uniform(-1, 1), light_rng.uniform(-1, 1));
  const double vignetting = options.uneven_illumination ? light_rng.uniform(0.06, 0.14) : 0.0;
  const double gradient = options.uneven_illumination ? light_rng.uniform(0.0, 0.06) : 0.0;
  const double gradient_angle = light_rng.uniform(0, 2 * kPi);
  const Vec2 gradient_dir(std::cos(gradient_angle), std::sin(gradient_angle));
  constexpr int kLightStep = 32;
  auto light = make_lattice<kLightStep>(size, [&](int i, int j) {
    const Vec2 p(i * kLightStep, j * kLightStep);
    const Vec2 r = (p - hot_spot) / half_diagonal;
    return 1.0 - vignetting * r.squaredNorm() - gradient * (0.5 + 0.5 * gradient_dir.dot((p - 0.5 * Vec2(width, height)) / half_diagonal));
  });

  // The stamps of each band, in stamp order (so every pixel adds them in the same order).
  const int bands = (height + kBandRows - 1) / kBandRows;
  std::vector<int> band_offsets(bands + 1, 0), band_stamps;
  auto band_range = [&](const Stamp& s) {
    const StampBox box = stamp_box(s);
    return std::pair(std::max(0, box.y0) / kBandRows, std::min(height - 1, box.y1) / kBandRows);
  };
  for (const Stamp& s : stamps) {
    const auto [first, last] = band_range(s);
    for (int b = first; b <= last; ++b) ++band_offsets[b + 1];
  }
  for (int b = 0; b < bands; ++b) band_offsets[b + 1] += band_offsets[b];
  band_stamps.resize(band_offsets.back());
  std::vector<int> fill(band_offsets.begin(), band_offsets.end() - 1);
  for (std::size_t i = 0; i < stamps.size(); ++i) {
    const auto [first, last] = band_range(stamps[i]);
    for (int b = first; b <= last; ++b) band_stamps[fill[b]++] = static_cast<int>(i);
  }

  // Edge shading from the distance to non-tissue, at half resolution (the fade spans tens
  // of pixels): a factor per half-resolution pixel, 255 = none.
  cv::Mat edge_shade;
  if (options.edge_fade > 0) {
    cv::Mat small, distance;
    cv::resize(tissue_mask, small, cv::Size((width + 1) / 2, (height + 1) / 2), 0, 0, cv::INTER_AREA);
    cv::distanceTransform(small > 127, distance, cv::DIST_L2, cv::DIST_MASK_3);
    cv::Mat lut(1, 256, CV_8U);
    for (int d = 0; d < 256; ++d)
      lut.at<std::uint8_t>(d) = cv::saturate_cast<std::uint8_t>(
          255 * (1 - options.edge_fade * std::exp(-2.0 * d / options.edge_width_px)));
    cv::Mat steps;
    distance.convertTo(steps, CV_8U);  // half pixels, saturating at 255
    cv::LUT(steps, lut, edge_shade);
  }

  cv::Mat image(size, CV_8UC3);
  std::vector<float> stain_band(static_cast<std::size_t>(kBandRows) * width),
      tint_band(static_cast<std::size_t>(kBandRows) * width);
  std::vector<float> fine_values(width + kRowPadding), base_values(width + kRowPadding),
      detail_values(width + kRowPadding), light_values(width + kRowPadding), anatomy_values(width + kRowPadding),
      edge_values(width, 1.0f);
  RowScratch scratch(width);
  const LightTables tables(options.tissue_colour, options.stain_colour);
  const float strength = static_cast<float>(options.tissue_od);
  std::array<Span, kBandRows> stain_spans;
  for (int band = 0; band < bands; ++band) {
    const int first_row = band * kBandRows, end_row = std::min(height, first_row + kBandRows);
    std::fill(stain_band.begin(), stain_band.end(), 0.0f);
    std::fill(tint_band.begin(), tint_band.end(), 0.0f);
    stain_spans.fill({width, 0});
    for (int i = band_offsets[band]; i < band_offsets[band + 1]; ++i) {
      const Stamp& stamp = stamps[band_stamps[i]];
      float* target = stamp.absorber == Stamp::Absorber::kStain ? stain_band.data() : tint_band.data();
      draw_stamp(target, stain_spans.data(), width, first_row, end_row, stamp);
    }
    for (int y = first_row; y < end_row; ++y) {
      // The columns with tissue or stain.
      const std::uint8_t* tissue_row = tissue_mask.ptr<std::uint8_t>(y);
      Span active = stain_spans[y - first_row];
      const auto is_tissue = [](std::uint8_t m) { return m != 0; };
      const std::uint8_t* first_tissue = std::find_if(tissue_row, tissue_row + width, is_tissue);
      if (first_tissue != tissue_row + width) {
        const auto last_tissue = std::find_if(std::make_reverse_iterator(tissue_row + width),
                                              std::make_reverse_iterator(first_tissue), is_tissue);
        active.add(static_cast<int>(first_tissue - tissue_row), static_cast<int>(last_tissue.base() - tissue_row));
      }
      active.end = std::max(active.begin, active.end);  // none: {width, width}
      fine.expand_row(y, fine_values.data(), active.begin, active.end);
      base.expand_row(y, base_values.data(), active.begin, active.end);
      detail.expand_row(y, detail_values.data(), active.begin, active.end);
      if (!anatomy_nodes.empty()) {
        anatomy.expand_row(y, anatomy_values.data(), active.begin, active.end);
        for (int x = active.begin; x < active.end; ++x) {
          base_values[x] *= anatomy_values[x];
          detail_values[x] *= anatomy_values[x];
        }
      }
      light.expand_row(y, light_values.data(), 0, width);
      if (!edge_shade.empty()) {
        const std::uint8_t* shade = edge_shade.ptr<std::uint8_t>(y / 2);
        for (int x = active.begin; x < active.end; ++x) edge_values[x] = shade[x >> 1] * (1.0f / 255.0f);
      }
      const std::size_t band_row = static_cast<std::size_t>(y - first_row) * width;
      draw_row(width, active, seed, static_cast<std::uint64_t>(y) * width, strength,
               {fine_values.data(), base_values.data(), detail_values.data(), light_values.data(), edge_values.data(),
                stain_band.data() + band_row, tint_band.data() + band_row, tissue_row},
               tables, scratch, image.ptr<std::uint8_t>(y));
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
      const double dy = y + 0.5 - centre.y();
      for (int x = x0; x <= x1; ++x) {
        const double dx = x + 0.5 - centre.x();
        const double from_rim = (std::sqrt(dx * dx + dy * dy) - radius) / rim;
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
