#include "ish_measure.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace geneatlas::bench {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kBlockUm = 50, kSmoothUm = 2, kTissueSmoothUm = 5;
constexpr double kCellMinExcess = 0.1;  // a maximum counts as a cell from this excess on

// Per-channel decadic OD images (CV_32F) of a BGR image for a white level.
std::vector<cv::Mat> channel_od(const cv::Mat& image, const cv::Vec3d& white) {
  std::vector<cv::Mat> channels, od(3);
  cv::split(image, channels);
  for (int c = 0; c < 3; ++c) {
    cv::Mat lut(1, 256, CV_32F);
    for (int v = 0; v < 256; ++v) lut.at<float>(v) = static_cast<float>(-std::log10(std::max(v, 1) / white[c]));
    cv::Mat as_float;
    channels[c].convertTo(as_float, CV_32F);
    od[c].create(image.size(), CV_32F);
    for (int y = 0; y < image.rows; ++y) {
      const auto* in = channels[c].ptr<std::uint8_t>(y);
      auto* out = od[c].ptr<float>(y);
      for (int x = 0; x < image.cols; ++x) out[x] = lut.at<float>(in[x]);
    }
  }
  return od;
}

cv::Mat mean_of(const std::vector<cv::Mat>& od) { return (od[0] + od[1] + od[2]) / 3.0; }

cv::Mat smooth(const cv::Mat& m, double sigma_px) {
  cv::Mat out;
  cv::GaussianBlur(m, out, cv::Size(), sigma_px, sigma_px, cv::BORDER_REFLECT);
  return out;
}

// The 30% quantile of `values` over `tissue` pixels in a 3 x 3 block window around each
// block (150 µm for 50 µm blocks), bilinear between block centres.
cv::Mat local_reference(const cv::Mat& values, const cv::Mat& tissue, int block) {
  const int bx = (values.cols + block - 1) / block, by = (values.rows + block - 1) / block;
  cv::Mat grid(by, bx, CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  std::vector<float> sample;
  std::vector<float> valid;
  for (int j = 0; j < by; ++j)
    for (int i = 0; i < bx; ++i) {
      sample.clear();
      const int x0 = std::max(0, (i - 1) * block), x1 = std::min(values.cols, (i + 2) * block);
      const int y0 = std::max(0, (j - 1) * block), y1 = std::min(values.rows, (j + 2) * block);
      for (int y = y0; y < y1; ++y) {
        const auto* v = values.ptr<float>(y);
        const auto* t = tissue.ptr<std::uint8_t>(y);
        for (int x = x0; x < x1; ++x)
          if (t[x]) sample.push_back(v[x]);
      }
      if (sample.size() < static_cast<std::size_t>(block * block) / 2) continue;
      auto q = sample.begin() + static_cast<std::ptrdiff_t>(0.3 * (sample.size() - 1));
      std::nth_element(sample.begin(), q, sample.end());
      grid.at<float>(j, i) = *q;
      valid.push_back(*q);
    }
  float fill = 0;
  if (!valid.empty()) {
    std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
    fill = valid[valid.size() / 2];
  }
  for (int j = 0; j < by; ++j)
    for (int i = 0; i < bx; ++i)
      if (std::isnan(grid.at<float>(j, i))) grid.at<float>(j, i) = fill;
  cv::Mat full;
  cv::resize(grid, full, cv::Size(bx * block, by * block), 0, 0, cv::INTER_LINEAR);
  return full(cv::Rect(0, 0, values.cols, values.rows)).clone();
}

cv::Vec3d normalised(const cv::Vec3d& v) {
  const double mean = (v[0] + v[1] + v[2]) / 3;
  return mean > 0 ? v / mean : cv::Vec3d(0, 0, 0);
}

cv::Vec3d channel_medians(std::vector<double> (&values)[3]) {
  return {quantile_of(values[0], 0.5), quantile_of(values[1], 0.5), quantile_of(values[2], 0.5)};
}

}  // namespace

double quantile_of(std::vector<double> values, double q) {
  if (values.empty()) return kNaN;
  const auto k = static_cast<std::ptrdiff_t>(std::lround(q * (values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

cv::Mat shift_x(const cv::Mat& mask, int dx) {
  cv::Mat out = cv::Mat::zeros(mask.size(), mask.type());
  const int w = mask.cols - std::abs(dx);
  if (w <= 0) return out;
  // out(x) = mask(x + dx)
  mask(cv::Rect(std::max(0, dx), 0, w, mask.rows)).copyTo(out(cv::Rect(std::max(0, -dx), 0, w, mask.rows)));
  return out;
}

int best_mask_shift(const cv::Mat& image, const cv::Mat& mask) {
  cv::Mat grey, od;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(od, CV_32F);
  od = -od;  // darker = more stain
  int best = 0;
  double best_score = -1e300;
  for (int dx = -10; dx <= 10; ++dx) {
    cv::Mat m = shift_x(mask, dx) > 64;
    cv::Mat mf;
    m.convertTo(mf, CV_32F, 1.0 / 255);
    const double n = cv::sum(mf)[0];
    if (n < 10) return 0;
    // Mean OD inside the shifted mask: the shift that puts the mask on the dark cells.
    const double score = cv::sum(od.mul(mf))[0] / n;
    if (score > best_score) {
      best_score = score;
      best = dx;
    }
  }
  return best;
}

ImageFigures measure_image(const std::string& name, const cv::Mat& image, const cv::Mat& mask_in, double pixel_um,
                           cv::Rect exclude) {
  ImageFigures f;
  f.name = name;
  f.pixel_um = pixel_um;
  const cv::Size size = image.size();
  const int block = std::max(3, static_cast<int>(std::lround(kBlockUm / pixel_um)));
  cv::Mat excluded = cv::Mat::zeros(size, CV_8U);
  if (exclude.area() > 0) excluded(exclude & cv::Rect(0, 0, size.width, size.height)) = 255;
  const cv::Mat mask = mask_in.empty() ? cv::Mat::zeros(size, CV_8U) : cv::Mat(mask_in > 64);
  f.mask_fraction = cv::countNonZero(mask) / static_cast<double>(size.area());

  // White: the brightest pixels first, then the glass blocks' median where there is glass.
  std::vector<cv::Mat> channels;
  cv::split(image, channels);
  for (int c = 0; c < 3; ++c) {
    std::vector<double> v;
    v.reserve(size.area());
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        if (!excluded.at<std::uint8_t>(y, x)) v.push_back(channels[c].at<std::uint8_t>(y, x));
    f.white[c] = quantile_of(v, 0.999);
  }
  auto od = channel_od(image, f.white);
  cv::Mat mean_od = mean_of(od);
  const int bx = size.width / block, by = size.height / block;
  cv::Mat glass_blocks = cv::Mat::zeros(by, bx, CV_8U);
  int glass = 0, blocks = 0;
  for (int j = 0; j < by; ++j)
    for (int i = 0; i < bx; ++i) {
      const cv::Rect r(i * block, j * block, block, block);
      if (cv::countNonZero(excluded(r)) > 0) continue;
      ++blocks;
      std::vector<double> v;
      for (int y = r.y; y < r.y + block; ++y)
        for (int x = r.x; x < r.x + block; ++x) v.push_back(mean_od.at<float>(y, x));
      const double spread = quantile_of(v, 0.9) - quantile_of(v, 0.1);
      if (spread < 0.012 && quantile_of(v, 0.5) < 0.06) {
        glass_blocks.at<std::uint8_t>(j, i) = 1;
        ++glass;
      }
    }
  f.glass_fraction = blocks ? static_cast<double>(glass) / blocks : 0;
  const bool has_glass = f.glass_fraction >= 0.01;
  if (has_glass) {
    for (int c = 0; c < 3; ++c) {
      std::vector<double> v;
      for (int j = 0; j < by; ++j)
        for (int i = 0; i < bx; ++i)
          if (glass_blocks.at<std::uint8_t>(j, i))
            for (int y = j * block; y < (j + 1) * block; ++y)
              for (int x = i * block; x < (i + 1) * block; ++x) v.push_back(channels[c].at<std::uint8_t>(y, x));
      f.white[c] = quantile_of(v, 0.5);
    }
    od = channel_od(image, f.white);
    mean_od = mean_of(od);
  }

  // Tissue: where the 5 µm smoothed OD is above half the tissue's floor (20% quantile of
  // the non-glass pixels); everything not excluded when there is no glass.
  cv::Mat tissue;
  if (has_glass) {
    const cv::Mat coarse = smooth(mean_od, kTissueSmoothUm / pixel_um);
    std::vector<double> v;
    for (int y = 0; y < size.height; y += 2)
      for (int x = 0; x < size.width; x += 2) {
        const int j = y / block, i = x / block;
        if (j < by && i < bx && glass_blocks.at<std::uint8_t>(j, i)) continue;
        if (!excluded.at<std::uint8_t>(y, x)) v.push_back(coarse.at<float>(y, x));
      }
    const double threshold = std::max(0.01, 0.5 * quantile_of(v, 0.2));
    tissue = coarse > threshold;
  } else {
    tissue = cv::Mat(size, CV_8U, cv::Scalar(255));
  }
  tissue.setTo(0, excluded);

  // Smoothed OD and its local reference, mean and per channel.
  const double sigma = kSmoothUm / pixel_um;
  const cv::Mat smooth_od = smooth(mean_od, sigma);
  const cv::Mat reference = local_reference(smooth_od, tissue, block);
  const cv::Mat excess = smooth_od - reference;
  std::vector<cv::Mat> channel_excess(3), channel_reference(3);
  for (int c = 0; c < 3; ++c) {
    const cv::Mat s = smooth(od[c], sigma);
    channel_reference[c] = local_reference(s, tissue, block);
    channel_excess[c] = s - channel_reference[c];
  }
  {
    std::vector<double> ref, ch[3];
    for (int y = 0; y < size.height; y += 2)
      for (int x = 0; x < size.width; x += 2)
        if (tissue.at<std::uint8_t>(y, x)) {
          ref.push_back(reference.at<float>(y, x));
          for (int c = 0; c < 3; ++c) ch[c].push_back(channel_reference[c].at<float>(y, x));
        }
    f.tissue_od = quantile_of(ref, 0.5);
    f.tissue_colour = channel_medians(ch);
  }

  // Stain colour of the expressing pixels.
  {
    std::vector<double> ch[3];
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        if (mask.at<std::uint8_t>(y, x) && tissue.at<std::uint8_t>(y, x) && excess.at<float>(y, x) >= kCellMinExcess)
          for (int c = 0; c < 3; ++c) ch[c].push_back(channel_excess[c].at<float>(y, x));
    if (ch[0].size() >= 50) {
      f.stain_excess = channel_medians(ch);
      f.stain_direction = normalised(f.stain_excess);
    }
  }

  // Maxima of the excess (3 x 3), on tissue at least 2 px from its edge.
  cv::Mat dilated, inner, near_mask;
  cv::dilate(excess, dilated, cv::Mat());
  cv::erode(tissue, inner, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  const int keep_off = std::max(1, static_cast<int>(std::lround(10 / pixel_um)));
  cv::dilate(mask, near_mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * keep_off + 1, 2 * keep_off + 1}));
  struct Peak {
    int x, y;
    double excess;
  };
  std::vector<Peak> cells, all_peaks;
  for (int y = 1; y + 1 < size.height; ++y)
    for (int x = 1; x + 1 < size.width; ++x) {
      const float e = excess.at<float>(y, x);
      if (!inner.at<std::uint8_t>(y, x) || e < dilated.at<float>(y, x) || e < 0.02) continue;
      if (e >= kCellMinExcess) all_peaks.push_back({x, y, e});
      if (mask.at<std::uint8_t>(y, x)) {
        if (e >= kCellMinExcess) {
          cells.push_back({x, y, e});
          f.peaks.push_back(e);
        }
      } else if (!near_mask.at<std::uint8_t>(y, x)) {
        f.background_peaks.push_back(e);
      }
    }
  if (cells.size() >= 10) {
    std::vector<Peak> strongest = cells;
    std::sort(strongest.begin(), strongest.end(), [](const Peak& a, const Peak& b) { return a.excess > b.excess; });
    strongest.resize(std::max<std::size_t>(5, strongest.size() / 10));
    std::vector<double> ch[3];
    for (const Peak& p : strongest)
      for (int c = 0; c < 3; ++c) ch[c].push_back(channel_excess[c].at<float>(p.y, p.x));
    f.strong_direction = normalised(channel_medians(ch));
  }

  // Isolated expressing cells (no other maximum >= 0.1 within 20 µm): the half-peak area
  // and the integrated excess within 12 µm.
  const double isolation_px = 20 / pixel_um, integral_px = 12 / pixel_um;
  std::vector<double> integrals;
  for (const Peak& p : cells) {
    if (p.excess < 0.2) continue;
    bool isolated = true;
    for (const Peak& q : all_peaks)
      if ((q.x != p.x || q.y != p.y) && std::hypot(q.x - p.x, q.y - p.y) < isolation_px) {
        isolated = false;
        break;
      }
    if (!isolated) continue;
    const int r = static_cast<int>(std::ceil(isolation_px));
    const cv::Rect window = cv::Rect(p.x - r, p.y - r, 2 * r + 1, 2 * r + 1) & cv::Rect(0, 0, size.width, size.height);
    cv::Mat half = excess(window) >= p.excess / 2;
    cv::Mat labels;
    cv::connectedComponents(half, labels, 4);
    const int own = labels.at<int>(p.y - window.y, p.x - window.x);
    const int area = cv::countNonZero(labels == own);
    f.diameters_um.push_back(2 * std::sqrt(area / 3.141592653589793) * pixel_um);
    double integral = 0;
    for (int y = window.y; y < window.y + window.height; ++y)
      for (int x = window.x; x < window.x + window.width; ++x)
        if (std::hypot(x - p.x, y - p.y) <= integral_px) integral += std::max(0.0f, excess.at<float>(y, x));
    integrals.push_back(integral * pixel_um * pixel_um);
  }
  f.isolated_cell_integral = integrals.size() >= 10 ? quantile_of(integrals, 0.5) : kNaN;

  // Spacing of the expressing cells from 0.25 on.
  {
    std::vector<Peak> strong;
    for (const Peak& p : cells)
      if (p.excess >= 0.25) strong.push_back(p);
    for (const Peak& p : strong) {
      double nearest = 1e300;
      for (const Peak& q : strong)
        if (&p != &q) nearest = std::min(nearest, std::hypot(q.x - p.x, q.y - p.y));
      if (nearest < 1e300) f.spacing_um.push_back(nearest * pixel_um);
    }
  }

  // Blocks away from the mask: tint and tone.
  {
    std::vector<double> tone;
    struct Tint {
      double excess;
      cv::Vec3d channels;
    };
    std::vector<Tint> tints;
    for (int j = 0; j < by; ++j)
      for (int i = 0; i < bx; ++i) {
        const cv::Rect r(i * block, j * block, block, block);
        if (cv::countNonZero(tissue(r)) < 0.8 * block * block || cv::countNonZero(near_mask(r)) > 0) continue;
        double sum = 0;
        cv::Vec3d ch(0, 0, 0);
        std::vector<double> v;
        for (int y = r.y; y < r.y + block; ++y)
          for (int x = r.x; x < r.x + block; ++x)
            if (tissue.at<std::uint8_t>(y, x)) {
              sum += excess.at<float>(y, x);
              for (int c = 0; c < 3; ++c) ch[c] += channel_excess[c].at<float>(y, x);
              v.push_back(smooth_od.at<float>(y, x));
            }
        const double n = static_cast<double>(v.size());
        f.block_excess.push_back(sum / n);
        tints.push_back({sum / n, ch / n});
        tone.push_back(quantile_of(v, 0.5));
      }
    const double median_tone = quantile_of(tone, 0.5);
    for (double t : tone) f.tone_ratio.push_back(t / median_tone);
    std::sort(tints.begin(), tints.end(), [](const Tint& a, const Tint& b) { return a.excess > b.excess; });
    const std::size_t top = std::max<std::size_t>(1, tints.size() / 20);
    cv::Vec3d sum(0, 0, 0);
    for (std::size_t k = 0; k < std::min(top, tints.size()); ++k) sum += tints[k].channels;
    if (!tints.empty()) f.tint_direction = normalised(sum);
  }

  // The dense part of the mask.
  {
    cv::Mat expressing, share;
    mask.convertTo(expressing, CV_32F, 1.0 / 255);
    const int d = 2 * static_cast<int>(std::lround(15 / pixel_um)) + 1;
    cv::Mat disc;
    cv::getStructuringElement(cv::MORPH_ELLIPSE, {d, d}).convertTo(disc, CV_32F);
    disc /= cv::sum(disc)[0];
    cv::filter2D(expressing, share, CV_32F, disc, {-1, -1}, 0, cv::BORDER_CONSTANT);
    cv::Mat dense = (share >= 0.6) & (mask > 0) & tissue;
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(dense.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    double area_px = 0, perimeter_px = 0;
    for (const auto& c : contours) {
      const double a = cv::contourArea(c);
      if (a * pixel_um * pixel_um < 5000) continue;  // 0.005 mm²: a layer, not a clump
      area_px += a;
      perimeter_px += cv::arcLength(c, true);
    }
    if (area_px > 0) {
      f.dense_area_mm2 = area_px * pixel_um * pixel_um * 1e-6;
      f.dense_thickness_um = 2 * area_px / perimeter_px * pixel_um;
      std::vector<double> v;
      double integral = 0;
      long pixels = 0;
      for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x)
          if (dense.at<std::uint8_t>(y, x)) {
            v.push_back(excess.at<float>(y, x));
            integral += std::max(0.0f, excess.at<float>(y, x));
            ++pixels;
          }
      f.dense_excess = quantile_of(v, 0.5);
      // Integrated over the whole dense part, as the cells there are counted.
      if (std::isfinite(f.isolated_cell_integral) && pixels > 0)
        f.dense_cells_per_mm2 = integral * pixel_um * pixel_um / f.isolated_cell_integral /
                                (pixels * pixel_um * pixel_um * 1e-6);
    }
  }

  // Edge shading: mean OD of non-expressing tissue by distance from the tissue's edge.
  if (has_glass) {
    cv::Mat for_distance = tissue | excluded, distance;
    cv::distanceTransform(for_distance, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    const int bins = static_cast<int>(std::size(kEdgeBinsUm)) - 1;
    std::vector<double> sum(bins, 0), count(bins, 0);
    cv::Mat near_excluded;
    cv::dilate(excluded, near_excluded, cv::getStructuringElement(cv::MORPH_RECT, {65, 65}));
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        if (!tissue.at<std::uint8_t>(y, x) || near_mask.at<std::uint8_t>(y, x) || near_excluded.at<std::uint8_t>(y, x)) continue;
        const double um = distance.at<float>(y, x) * pixel_um;
        for (int b = 0; b < bins; ++b)
          if (um >= kEdgeBinsUm[b] && um < kEdgeBinsUm[b + 1]) {
            sum[b] += smooth_od.at<float>(y, x);
            ++count[b];
          }
      }
    if (count[bins - 1] > 100) {
      const double deep = sum[bins - 1] / count[bins - 1];
      for (int b = 0; b + 1 < bins; ++b) f.edge_profile.push_back(count[b] > 0 ? sum[b] / count[b] - deep : kNaN);
    }
  }
  return f;
}

}  // namespace geneatlas::bench
