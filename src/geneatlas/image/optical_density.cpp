#include "geneatlas/image/optical_density.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::image {

namespace {

std::vector<float> od_lookup(int depth) {
  const int levels = depth == CV_8U ? 256 : 65536;
  std::vector<float> lut(levels);
  for (int v = 0; v < levels; ++v)
    lut[v] = static_cast<float>(-std::log10(std::max(v, 1) / static_cast<double>(levels - 1)) -
                                (v == 0 ? std::log10(2.0) : 0.0));
  return lut;
}

template <typename T>
void fill_od(const cv::Mat& image, const std::vector<float>& lut, cv::Mat& od) {
  const int channels = image.channels();
  const float scale = 1.0f / channels;
  for (int y = 0; y < image.rows; ++y) {
    const T* in = image.ptr<T>(y);
    float* out = od.ptr<float>(y);
    if (channels == 1) {
      for (int x = 0; x < image.cols; ++x) out[x] = lut[in[x]];
    } else {
      for (int x = 0; x < image.cols; ++x, in += 3)
        out[x] = (lut[in[0]] + lut[in[1]] + lut[in[2]]) * scale;
    }
  }
}

Eigen::Matrix<double, 6, 1> monomials(double u, double v) {
  Eigen::Matrix<double, 6, 1> m;
  m << 1, u, v, u * u, u * v, v * v;
  return m;
}

struct Block {
  double u, v;
  float od;     // mean
  float floor;  // FlattenOptions::floor_quantile of the block's pixels
};

// Least-squares quadratic through the means of the blocks in `use`, then once more
// without the blocks far from it (tissue or dust that reached the set above it, the clear
// inside of a bubble below it).
BackgroundField fit_field(const std::vector<Block>& blocks, std::vector<char> use, int width,
                          int height) {
  BackgroundField field;
  field.width = width;
  field.height = height;
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
    int count = 0;
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      if (!use[i]) continue;
      const auto m = monomials(blocks[i].u, blocks[i].v);
      normal += m * m.transpose();
      rhs += m * blocks[i].od;
      ++count;
    }
    if (count < 12) break;  // too few to fit; keep the previous field
    field.coefficients = normal.ldlt().solve(rhs);
    std::vector<float> residuals;
    for (std::size_t i = 0; i < blocks.size(); ++i)
      if (use[i])
        residuals.push_back(blocks[i].od - static_cast<float>(field.coefficients.dot(
                                               monomials(blocks[i].u, blocks[i].v))));
    std::vector<float> sorted = residuals;
    const double median = quantile(sorted, 0.5);
    for (float& r : sorted) r = std::abs(r - static_cast<float>(median));
    const double spread = 1.4826 * quantile(sorted, 0.5) + 1e-4;
    for (std::size_t i = 0, k = 0; i < blocks.size(); ++i)
      if (use[i] && std::abs(residuals[k++] - median) > 3 * spread) use[i] = 0;
  }
  return field;
}

}  // namespace

double BackgroundField::at(double x, double y) const {
  return coefficients.dot(monomials(x / width, y / height));
}

ChannelOd::ChannelOd(const cv::Mat& bgr) : bgr_(bgr), lut_(od_lookup(bgr.depth())) {
  GENEATLAS_ASSERT(bgr.channels() == 3 && (bgr.depth() == CV_8U || bgr.depth() == CV_16U),
                   "8 or 16 bit BGR image expected");
}

Eigen::Vector3d ChannelOd::mean_od(int x, int y, int r) const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (int yy = std::max(0, y - r); yy <= std::min(bgr_.rows - 1, y + r); ++yy)
    for (int xx = std::max(0, x - r); xx <= std::min(bgr_.cols - 1, x + r); ++xx, ++count)
      for (int c = 0; c < 3; ++c)
        sum[c] += lut_[bgr_.depth() == CV_8U ? bgr_.at<cv::Vec3b>(yy, xx)[c]
                                             : bgr_.at<cv::Vec3w>(yy, xx)[c]];
  return count ? Eigen::Vector3d(sum / count) : sum;
}

cv::Mat raw_optical_density(const cv::Mat& image) {
  GENEATLAS_ASSERT(image.depth() == CV_8U || image.depth() == CV_16U, "8 or 16 bit image expected");
  GENEATLAS_ASSERT(image.channels() == 1 || image.channels() == 3, "grey or BGR image expected");
  const std::vector<float> lut = od_lookup(image.depth());
  cv::Mat od(image.size(), CV_32F);
  if (image.depth() == CV_8U)
    fill_od<std::uint8_t>(image, lut, od);
  else
    fill_od<std::uint16_t>(image, lut, od);
  return od;
}

cv::Mat block_quantiles(const cv::Mat& field, int block_px, double q) {
  return block_quantiles(field, block_px, std::vector<double>{q})[0];
}

std::vector<cv::Mat> block_quantiles(const cv::Mat& field, int block_px,
                                     const std::vector<double>& qs) {
  GENEATLAS_ASSERT(field.type() == CV_32F && block_px > 0, "CV_32F field expected");
  const int bw = std::max(1, field.cols / block_px), bh = std::max(1, field.rows / block_px);
  const double sx = static_cast<double>(field.cols) / bw, sy = static_cast<double>(field.rows) / bh;
  std::vector<cv::Mat> out;
  for (std::size_t k = 0; k < qs.size(); ++k) out.emplace_back(bh, bw, CV_32F);
  std::vector<float> samples;
  for (int by = 0; by < bh; ++by) {
    const int y0 = static_cast<int>(std::lround(by * sy)),
              y1 = static_cast<int>(std::lround((by + 1) * sy));
    for (int bx = 0; bx < bw; ++bx) {
      const int x0 = static_cast<int>(std::lround(bx * sx)),
                x1 = static_cast<int>(std::lround((bx + 1) * sx));
      samples.clear();
      for (int y = y0; y < y1; y += 2) {
        const float* row = field.ptr<float>(y);
        for (int x = x0; x < x1; x += 2) samples.push_back(row[x]);
      }
      for (std::size_t k = 0; k < qs.size(); ++k)
        out[k].at<float>(by, bx) = static_cast<float>(quantile(samples, qs[k]));
    }
  }
  return out;
}

double quantile(std::vector<float>& values, double q) {
  if (values.empty()) return 0;
  const auto k = static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * (values.size() - 1));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

double otsu_threshold(const std::vector<float>& values) {
  if (values.empty()) return 0;
  const auto [lo_it, hi_it] = std::minmax_element(values.begin(), values.end());
  const double lo = *lo_it, hi = *hi_it;
  if (hi - lo < 1e-9) return lo;
  constexpr int kBins = 256;
  std::vector<double> histogram(kBins, 0.0);
  const double scale = (kBins - 1) / (hi - lo);
  for (float v : values) histogram[static_cast<int>((v - lo) * scale)] += 1;
  double total_sum = 0;
  for (int i = 0; i < kBins; ++i) total_sum += i * histogram[i];
  double weight_low = 0, sum_low = 0, best = -1;
  int best_bin = 0;
  const double n = static_cast<double>(values.size());
  for (int i = 0; i < kBins - 1; ++i) {
    weight_low += histogram[i];
    sum_low += i * histogram[i];
    const double weight_high = n - weight_low;
    if (weight_low == 0 || weight_high == 0) continue;
    const double mean_low = sum_low / weight_low, mean_high = (total_sum - sum_low) / weight_high;
    const double between =
        weight_low * weight_high * (mean_low - mean_high) * (mean_low - mean_high);
    if (between > best) {
      best = between;
      best_bin = i;
    }
  }
  return lo + (best_bin + 1) / scale;
}

FlatImage flatten_background(cv::Mat&& raw_od, double pixel_size_um,
                             const FlattenOptions& options) {
  GENEATLAS_ASSERT(raw_od.type() == CV_32F && !raw_od.empty(), "raw OD image expected");
  const int block_px = std::max(4, static_cast<int>(std::lround(options.block_um / pixel_size_um)));
  const int bw = std::max(1, raw_od.cols / block_px), bh = std::max(1, raw_od.rows / block_px);
  cv::Mat low;
  cv::resize(raw_od, low, cv::Size(bw, bh), 0, 0, cv::INTER_AREA);
  const cv::Mat floors = block_quantiles(raw_od, block_px, options.floor_quantile);
  const double sx = static_cast<double>(raw_od.cols) / bw,
               sy = static_cast<double>(raw_od.rows) / bh;
  std::vector<Block> blocks;
  blocks.reserve(static_cast<std::size_t>(bw) * bh);
  std::vector<char> use;
  const int ring = std::max(1, static_cast<int>(0.08 * std::min(bw, bh)));
  for (int by = 0; by < bh; ++by)
    for (int bx = 0; bx < bw; ++bx) {
      blocks.push_back({(bx + 0.5) * sx / raw_od.cols, (by + 0.5) * sy / raw_od.rows,
                        low.at<float>(by, bx), floors.at<float>(by, bx)});
      use.push_back(bx < ring || by < ring || bx >= bw - ring || by >= bh - ring);
    }
  BackgroundField field = fit_field(blocks, use, raw_od.cols, raw_od.rows);
  // Re-select the background as the blocks whose floor lies below an Otsu split of the
  // floors' residual: after the first fit, tissue stands out above clean glass wherever
  // it lies. The darkest 1% (stains) are clipped so that they do not claim a class.
  for (int iteration = 0; iteration < 4; ++iteration) {
    std::vector<float> residual(blocks.size());
    for (std::size_t i = 0; i < blocks.size(); ++i)
      residual[i] = blocks[i].floor -
                    static_cast<float>(field.coefficients.dot(monomials(blocks[i].u, blocks[i].v)));
    std::vector<float> clipped = residual;
    const auto clip = static_cast<float>(quantile(clipped, 0.99));
    for (float& r : clipped) r = std::min(r, clip);
    const double split = otsu_threshold(clipped);
    std::vector<float> below;
    for (float r : residual)
      if (r < split) below.push_back(r);
    const double background_level = quantile(below, 0.5);
    for (std::size_t i = 0; i < blocks.size(); ++i)
      use[i] = residual[i] < 0.5 * (background_level + split);
    field = fit_field(blocks, use, raw_od.cols, raw_od.rows);
  }
  FlatImage flat;
  flat.background = field;
  flat.od = std::move(raw_od);
  const auto& c = field.coefficients;
  float field_min = 1e9f, field_max = -1e9f;
  for (int y = 0; y < flat.od.rows; ++y) {
    const double v = y / static_cast<double>(flat.od.rows);
    // Along a row the field is a + b u + c3 u^2.
    const double a = c[0] + c[2] * v + c[5] * v * v, b = c[1] + c[4] * v;
    float* od = flat.od.ptr<float>(y);
    for (int x = 0; x < flat.od.cols; ++x) {
      const double u = x / static_cast<double>(flat.od.cols);
      const auto background = static_cast<float>(a + (b + c[3] * u) * u);
      field_min = std::min(field_min, background);
      field_max = std::max(field_max, background);
      od[x] -= background;
    }
  }
  flat.illumination_range_od = field_max - field_min;
  return flat;
}

}  // namespace geneatlas::image
