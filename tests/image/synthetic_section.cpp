#include "synthetic_section.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace geneatlas::image::test {

namespace {

// Closest point of an axis-aligned ellipse to a point in the first quadrant, by the
// trigonometry-free iteration of Chou (2019); converges to double precision in a few steps.
Vec2 closest_first_quadrant(double a, double b, double px, double py) {
  double tx = std::sqrt(0.5), ty = std::sqrt(0.5);
  for (int i = 0; i < 8; ++i) {
    const double x = a * tx, y = b * ty;
    const double ex = (a * a - b * b) * tx * tx * tx / a, ey = (b * b - a * a) * ty * ty * ty / b;
    const double rx = x - ex, ry = y - ey, qx = px - ex, qy = py - ey;
    const double r = std::hypot(rx, ry), q = std::max(std::hypot(qx, qy), 1e-12);
    tx = std::clamp((qx * r / q + ex) / a, 0.0, 1.0);
    ty = std::clamp((qy * r / q + ey) / b, 0.0, 1.0);
    const double t = std::hypot(tx, ty);
    tx /= t;
    ty /= t;
  }
  return {a * tx, b * ty};
}

Vec2 closest_local(const Ellipse& e, const Vec2& q) {
  const Vec2 c = closest_first_quadrant(e.a, e.b, std::abs(q.x()), std::abs(q.y()));
  return {std::copysign(c.x(), q.x()), std::copysign(c.y(), q.y())};
}

// Quick bound: |signed distance| is at least |F| min(a, b) with F the radial implicit value.
double implicit(const Ellipse& e, const Vec2& p) {
  const Vec2 q = e.to_local(p);
  return std::hypot(q.x() / e.a, q.y() / e.b) - 1.0;
}

// Fraction of the pixel at p inside the ellipse (a one-pixel linear ramp across the outline).
double coverage(const Ellipse& e, const Vec2& p) {
  if ((p - e.centre).squaredNorm() > (std::max(e.a, e.b) + 2) * (std::max(e.a, e.b) + 2))
    return 0.0;
  const double f = implicit(e, p);
  if (f * std::min(e.a, e.b) > 2.0) return 0.0;
  if (f < 0 && -f * std::min(e.a, e.b) > 2.0) return 1.0;
  return std::clamp(0.5 - e.signed_distance(p), 0.0, 1.0);
}

double union_coverage(const std::vector<Ellipse>& shapes, const Vec2& p) {
  double c = 0;
  for (const Ellipse& e : shapes) c = std::max(c, coverage(e, p));
  return c;
}

void add_disc(cv::Mat& od, const Vec2& centre, double radius, double value) {
  const int x0 = std::max(0, static_cast<int>(centre.x() - radius - 1)),
            x1 = std::min(od.cols - 1, static_cast<int>(centre.x() + radius + 1));
  const int y0 = std::max(0, static_cast<int>(centre.y() - radius - 1)),
            y1 = std::min(od.rows - 1, static_cast<int>(centre.y() + radius + 1));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const double c = std::clamp(radius + 0.5 - (Vec2(x, y) - centre).norm(), 0.0, 1.0);
      od.at<float>(y, x) += static_cast<float>(c * value);
    }
}

double distance_to_tissue(const SectionSpec& spec, const Vec2& p) {
  double d = 1e9;
  for (const Ellipse& e : spec.pieces) d = std::min(d, e.signed_distance(p));
  return d;
}

}  // namespace

Vec2 Ellipse::to_local(const Vec2& p) const {
  const Vec2 d = p - centre;
  const double c = std::cos(angle), s = std::sin(angle);
  return {c * d.x() + s * d.y(), -s * d.x() + c * d.y()};
}

double Ellipse::signed_distance(const Vec2& p) const {
  const Vec2 q = to_local(p);
  const double d = (q - closest_local(*this, q)).norm();
  return (q.x() / a) * (q.x() / a) + (q.y() / b) * (q.y() / b) < 1.0 ? -d : d;
}

Vec2 Ellipse::normal_near(const Vec2& p) const {
  const Vec2 c = closest_local(*this, to_local(p));
  const Vec2 local = Vec2(c.x() / (a * a), c.y() / (b * b)).normalized();
  const double cs = std::cos(angle), sn = std::sin(angle);
  return {cs * local.x() - sn * local.y(), sn * local.x() + cs * local.y()};
}

SectionSpec typical_section(int width, int height, unsigned seed) {
  SectionSpec spec;
  spec.width = width;
  spec.height = height;
  spec.seed = seed;
  const Ellipse brain{{0.52 * width, 0.5 * height}, 0.34 * width, 0.36 * height, 0.1};
  const double bulb_a = 0.04 * width, bulb_b = 0.07 * height;
  const Ellipse bulb{
      {brain.centre.x() - brain.a - bulb_a - 0.012 * width, brain.centre.y() - 0.12 * height},
      bulb_a,
      bulb_b,
      -0.3};
  spec.pieces = {brain, bulb};
  spec.holes = {{{brain.centre.x() + 0.05 * width, brain.centre.y() - 0.06 * height},
                 0.07 * width,
                 0.025 * height,
                 0.4}};
  return spec;
}

SyntheticSection draw_section(const SectionSpec& spec) {
  SyntheticSection out;
  out.spec = spec;
  const cv::Size size(spec.width, spec.height);
  std::mt19937 rng(spec.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);

  // Tissue coverage and truth masks.
  cv::Mat tissue_cover(size, CV_32F), dark_cover(size, CV_32F);
  out.outline_mask = cv::Mat::zeros(size, CV_8U);
  out.tissue_mask = cv::Mat::zeros(size, CV_8U);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const Vec2 p(x, y);
      const double outline = union_coverage(spec.pieces, p);
      const double hole = union_coverage(spec.holes, p);
      const double fade =
          spec.edge_fade > 0
              ? 1 - spec.edge_fade * std::exp(-std::max(0.0, -distance_to_tissue(spec, p)) *
                                              spec.pixel_size_um / spec.edge_fade_um)
              : 1.0;
      tissue_cover.at<float>(y, x) = static_cast<float>(outline * (1 - hole) * fade);
      dark_cover.at<float>(y, x) = static_cast<float>(union_coverage(spec.dark_regions, p));
      const bool inside = std::any_of(spec.pieces.begin(), spec.pieces.end(),
                                      [&](const Ellipse& e) { return implicit(e, p) < 0; });
      const bool in_hole = std::any_of(spec.holes.begin(), spec.holes.end(),
                                       [&](const Ellipse& e) { return implicit(e, p) < 0; });
      if (inside) out.outline_mask.at<std::uint8_t>(y, x) = 255;
      if (inside && !in_hole) out.tissue_mask.at<std::uint8_t>(y, x) = 255;
    }

  // Smooth texture: coarse noise upsampled, unit spread.
  cv::Mat texture(std::max(2, size.height / 24), std::max(2, size.width / 24), CV_32F);
  cv::RNG cv_rng(spec.seed * 7919u + 13u);
  cv_rng.fill(texture, cv::RNG::NORMAL, 0, 1);
  cv::resize(texture, texture, size, 0, 0, cv::INTER_CUBIC);
  cv::Mat tissue_od = tissue_cover.mul(spec.tissue_od + spec.texture_od * texture +
                                       spec.dark_region_od * dark_cover);

  // Cells: dart throwing inside the tissue, at least a cell diameter from its outline.
  cv::Mat cell_od = cv::Mat::zeros(size, CV_32F);
  double tissue_px = cv::countNonZero(out.tissue_mask);
  const double px_mm2 = spec.pixel_size_um * spec.pixel_size_um * 1e-6;
  const int wanted = static_cast<int>(spec.expressing_per_mm2 * tissue_px * px_mm2);
  const double mix_total = spec.level_mix[0] + spec.level_mix[1] + spec.level_mix[2];
  constexpr double kMaxDiameter = 4.0, kSpacing = 1.4 * kMaxDiameter;
  const int grid = static_cast<int>(kSpacing);
  std::vector<std::vector<int>> buckets(
      static_cast<std::size_t>((size.width / grid + 1) * (size.height / grid + 1)));
  const int grid_cols = size.width / grid + 1;
  for (int attempt = 0; attempt < 20 * wanted && static_cast<int>(out.cells.size()) < wanted;
       ++attempt) {
    const Vec2 p(unit(rng) * (size.width - 1), unit(rng) * (size.height - 1));
    if (!out.tissue_mask.at<std::uint8_t>(static_cast<int>(p.y() + 0.5),
                                          static_cast<int>(p.x() + 0.5)))
      continue;
    bool clear = distance_to_tissue(spec, p) < -kMaxDiameter;
    for (const Ellipse& h : spec.holes) clear = clear && h.signed_distance(p) > kMaxDiameter;
    const int gx = static_cast<int>(p.x()) / grid, gy = static_cast<int>(p.y()) / grid;
    for (int dy = -1; dy <= 1 && clear; ++dy)
      for (int dx = -1; dx <= 1 && clear; ++dx) {
        const int bx = gx + dx, by = gy + dy;
        if (bx < 0 || by < 0 || bx >= grid_cols || by > size.height / grid) continue;
        for (int i : buckets[static_cast<std::size_t>(by) * grid_cols + bx])
          if ((out.cells[i].position - p).norm() < kSpacing) clear = false;
      }
    if (!clear) continue;
    const double pick = unit(rng) * mix_total;
    const CellLevel level = pick < spec.level_mix[0]                       ? CellLevel::low
                            : pick < spec.level_mix[0] + spec.level_mix[1] ? CellLevel::medium
                                                                           : CellLevel::high;
    const double t = unit(rng);
    // The peak OD a measurement at the cell's scale sees (inside the level's band of
    // CellOptions: 0.25 / 0.33 / 0.42); the disc is drawn darker by the share of it that
    // the optics' blur and a 2 µm smoothing take from a disc of this diameter.
    const double peak = level == CellLevel::low      ? 0.27 + 0.04 * t
                        : level == CellLevel::medium ? 0.35 + 0.04 * t
                                                     : 0.46 + 0.24 * t;
    const double diameter = 3.0 + unit(rng) * (kMaxDiameter - 3.0);
    const double smoothing_px = 2.0 / spec.pixel_size_um;
    const double spread2 = spec.blur_px * spec.blur_px + smoothing_px * smoothing_px;
    const double od = peak / (1 - std::exp(-0.25 * diameter * diameter / (2 * spread2)));
    add_disc(cell_od, p, 0.5 * diameter, od);
    buckets[static_cast<std::size_t>(gy) * grid_cols + gx].push_back(
        static_cast<int>(out.cells.size()));
    out.cells.push_back({p, level, peak});
  }
  if (spec.blur_px > 0) {
    cv::GaussianBlur(tissue_od, tissue_od, cv::Size(0, 0), spec.blur_px);
    cv::GaussianBlur(cell_od, cell_od, cv::Size(0, 0), spec.blur_px);
  }

  // Dust specks (grey) and contamination stains (brown) outside the tissue.
  cv::Mat dust_od = cv::Mat::zeros(size, CV_32F), stain_od = cv::Mat::zeros(size, CV_32F);
  for (int placed = 0, attempt = 0;
       placed < spec.dust_specks && attempt < 100 * (spec.dust_specks + 1); ++attempt) {
    const Vec2 p(unit(rng) * size.width, unit(rng) * size.height);
    if (distance_to_tissue(spec, p) < 15) continue;
    add_disc(dust_od, p, 0.5 + 2.5 * unit(rng), 0.3 + 0.7 * unit(rng));
    ++placed;
  }
  for (int placed = 0, attempt = 0;
       placed < spec.contamination_blobs && attempt < 100 * (spec.contamination_blobs + 1);
       ++attempt) {
    const Ellipse blob{{unit(rng) * size.width, unit(rng) * size.height},
                       8 + 22 * unit(rng),
                       6 + 16 * unit(rng),
                       unit(rng) * 3};
    if (distance_to_tissue(spec, blob.centre) < 40 + blob.a) continue;
    const double od = 0.15 + 0.25 * unit(rng);
    for (int y = std::max(0, static_cast<int>(blob.centre.y() - blob.a - 2));
         y < std::min(size.height, static_cast<int>(blob.centre.y() + blob.a + 2)); ++y)
      for (int x = std::max(0, static_cast<int>(blob.centre.x() - blob.a - 2));
           x < std::min(size.width, static_cast<int>(blob.centre.x() + blob.a + 2)); ++x)
        stain_od.at<float>(y, x) += static_cast<float>(od * coverage(blob, Vec2(x, y)));
    ++placed;
  }

  // Light: illumination x 10^-OD per channel, noise, quantisation.
  const double full = spec.sixteen_bit ? 65535.0 : 255.0;
  const int channels = spec.grey ? 1 : 3;
  cv::Mat noise(size, CV_32FC(channels));
  cv_rng.fill(noise, cv::RNG::NORMAL, 0, spec.noise * full / 255.0);
  const cv::Vec3d dust_absorption{1, 1, 1}, stain_absorption{0.7, 1.0, 1.3};
  out.image.create(size, CV_MAKETYPE(spec.sixteen_bit ? CV_16U : CV_8U, channels));
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const double u = 2.0 * x / size.width - 1, v = 2.0 * y / size.height - 1;
      const double light =
          spec.white * (1 - spec.vignette * 0.5 * (u * u + v * v)) * (1 + spec.gradient * 0.5 * u);
      const double t = tissue_od.at<float>(y, x), c = cell_od.at<float>(y, x),
                   d = dust_od.at<float>(y, x), s = stain_od.at<float>(y, x);
      const float* n = noise.ptr<float>(y) + x * channels;
      for (int ch = 0; ch < channels; ++ch) {
        const double od = spec.grey
                              ? t + c + d + s
                              : t * spec.tissue_absorption[ch] + c * spec.cell_absorption[ch] +
                                    d * dust_absorption[ch] + s * stain_absorption[ch];
        const double value =
            std::clamp(std::round(light * std::pow(10.0, -od) * full + n[ch]), 0.0, full);
        if (spec.sixteen_bit)
          out.image.ptr<std::uint16_t>(y)[x * channels + ch] = static_cast<std::uint16_t>(value);
        else
          out.image.ptr<std::uint8_t>(y)[x * channels + ch] = static_cast<std::uint8_t>(value);
      }
    }
  return out;
}

double dice(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat both;
  cv::bitwise_and(a != 0, b != 0, both);
  const double total = cv::countNonZero(a) + cv::countNonZero(b);
  return total > 0 ? 2.0 * cv::countNonZero(both) / total : 1.0;
}

}  // namespace geneatlas::image::test
