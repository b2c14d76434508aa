#include "geneatlas/image/segmentation.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"
#include "geneatlas/image/optical_density.h"

namespace geneatlas::image {

const char* to_string(QualityFlag flag) {
  switch (flag) {
    case QualityFlag::no_tissue:
      return "no_tissue";
    case QualityFlag::touches_border:
      return "touches_border";
    case QualityFlag::several_large_pieces:
      return "several_large_pieces";
    case QualityFlag::heavy_contamination:
      return "heavy_contamination";
    case QualityFlag::irregular_outline:
      return "irregular_outline";
    case QualityFlag::unexpected_area:
      return "unexpected_area";
  }
  return "?";
}

bool Quality::has(QualityFlag flag) const {
  return std::any_of(issues.begin(), issues.end(),
                     [&](const QualityIssue& i) { return i.flag == flag; });
}

namespace {

// Calls visit(x, y, value) for every k-th pixel of every k-th row, k chosen for about
// 250,000 samples.
template <typename Visit>
void for_each_sample(const cv::Mat& field, Visit visit) {
  const int stride = std::max(1, static_cast<int>(std::sqrt(field.total() / 250000.0)));
  for (int y = stride / 2; y < field.rows; y += stride) {
    const float* row = field.ptr<float>(y);
    for (int x = stride / 2; x < field.cols; x += stride) visit(x, y, row[x]);
  }
}

struct PieceTone {
  double lower_quartile_od = 0;  // unstained level of the piece
  double median_spread_od = 0;   // texture: the median block spread under its pixels
};

// The tone and texture inside a contour. `spread`: the blocks' OD spread, a block being
// block_px square.
PieceTone tone_inside(const cv::Mat& field, const cv::Mat& spread, int block_px,
                      const std::vector<cv::Point>& contour, const cv::Rect& bounds) {
  cv::Mat inside = cv::Mat::zeros(bounds.size(), CV_8U);
  cv::drawContours(inside, std::vector<std::vector<cv::Point>>{contour}, 0, cv::Scalar(255),
                   cv::FILLED, cv::LINE_8, cv::noArray(), 0, -bounds.tl());
  std::vector<float> values, spreads;
  for (int y = 0; y < bounds.height; ++y) {
    const float* row = field.ptr<float>(bounds.y + y) + bounds.x;
    const float* block_row = spread.ptr<float>(std::min(spread.rows - 1, (bounds.y + y) / block_px));
    const std::uint8_t* in = inside.ptr<std::uint8_t>(y);
    for (int x = 0; x < bounds.width; ++x)
      if (in[x]) {
        values.push_back(row[x]);
        spreads.push_back(block_row[std::min(spread.cols - 1, (bounds.x + x) / block_px)]);
      }
  }
  return {quantile(values, 0.25), quantile(spreads, 0.5)};
}

int gap_px(const cv::Rect& a, const cv::Rect& b) {
  const int dx = std::max({0, a.x - (b.x + b.width), b.x - (a.x + a.width)});
  const int dy = std::max({0, a.y - (b.y + b.height), b.y - (a.y + a.height)});
  return std::max(dx, dy);
}

// Pixel count of a contour's piece, from its polygon area (through the boundary pixels'
// centres) plus the half pixel outside it.
double pixel_area(const std::vector<cv::Point>& contour) {
  return cv::contourArea(contour) + 0.5 * cv::arcLength(contour, true) + 1.0;
}

int border_pixels(const cv::Mat& mask) {
  const int last_row = mask.rows - 1, last_col = mask.cols - 1;
  int count =
      cv::countNonZero(mask.row(0)) + (last_row > 0 ? cv::countNonZero(mask.row(last_row)) : 0);
  if (mask.rows > 2) {
    const cv::Mat inner = mask.rowRange(1, last_row);
    count +=
        cv::countNonZero(inner.col(0)) + (last_col > 0 ? cv::countNonZero(inner.col(last_col)) : 0);
  }
  return count;
}

// Removes foreground structures narrower than `width_px` (the dark rim of an air bubble, a
// fibre): an opening, then the pixels within the same distance of what survived it are
// given back, so that the tissue's corners keep their shape. A bubble's rim touching the
// section would otherwise close a ring of glass that becomes part of the mask.
void remove_thin_lines(cv::Mat& foreground, double width_px) {
  const int size = 2 * static_cast<int>(std::ceil(width_px / 2)) + 1;
  if (size < 3) return;
  const cv::Mat square = cv::getStructuringElement(cv::MORPH_RECT, {size, size});
  cv::Mat kept;
  cv::morphologyEx(foreground, kept, cv::MORPH_OPEN, square);
  cv::dilate(kept, kept, square);
  foreground &= kept;
}

// The pixels of `candidate` connected (8-neighbours) to a pixel of `seeds` (hysteresis):
// tissue paler than the seeds' threshold (its faded edge, white matter) is kept where it
// joins tissue, while glass as dark (residual shading) is not.
cv::Mat hysteresis(cv::Mat candidate, const cv::Mat& seeds) {
  cv::Mat labels;
  const int count = cv::connectedComponents(candidate, labels, 8, CV_32S);
  std::vector<std::uint8_t> keep(static_cast<std::size_t>(count), 0);
  for (int y = 0; y < labels.rows; ++y) {
    const std::uint8_t* s = seeds.ptr<std::uint8_t>(y);
    const int* l = labels.ptr<int>(y);
    for (int x = 0; x < labels.cols; ++x)
      if (s[x]) keep[static_cast<std::size_t>(l[x])] = 255;
  }
  keep[0] = 0;
  for (int y = 0; y < labels.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    std::uint8_t* c = candidate.ptr<std::uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) c[x] = keep[static_cast<std::size_t>(l[x])];
  }
  return candidate;
}

// The low threshold of the hysteresis lies below the middle of a blurred edge, so the
// foreground reaches past it; its outermost pixels are kept only above the middle of their
// own edge: half way between the tissue inside (the 10% quantile of the foreground more
// than 2 px from the edge, within `radius` px) and the glass outside (the median of the
// background within `radius` px), where the two
// differ by at least `min_step`. That is where a careful eye puts a faded edge.
void trim_to_edge_midpoint(const cv::Mat& field, cv::Mat& foreground, int radius,
                           double min_step) {
  cv::Mat inner;
  cv::erode(foreground, inner, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  const cv::Mat band = foreground & ~inner;  // within 2 px of the edge
  std::vector<cv::Point> trimmed;
  std::vector<float> tissue, glass;
  for (int y = 0; y < field.rows; ++y) {
    const std::uint8_t* b = band.ptr<std::uint8_t>(y);
    for (int x = 0; x < field.cols; ++x) {
      if (!b[x]) continue;
      tissue.clear();
      glass.clear();
      // Every second pixel of every second row: the two levels are smooth.
      for (int yy = std::max(0, y - radius); yy <= std::min(field.rows - 1, y + radius); yy += 2) {
        const float* f = field.ptr<float>(yy);
        const std::uint8_t* fg = foreground.ptr<std::uint8_t>(yy);
        const std::uint8_t* deep = inner.ptr<std::uint8_t>(yy);
        for (int xx = std::max(0, x - radius); xx <= std::min(field.cols - 1, x + radius);
             xx += 2) {
          if (deep[xx]) tissue.push_back(f[xx]);
          if (!fg[xx]) glass.push_back(f[xx]);
        }
      }
      if (glass.empty() || tissue.empty()) continue;
      const double inside = quantile(tissue, 0.1), outside = quantile(glass, 0.5);
      if (inside - outside >= min_step && field.at<float>(y, x) < 0.5 * (inside + outside))
        trimmed.emplace_back(x, y);
    }
  }
  for (const cv::Point& p : trimmed) foreground.at<std::uint8_t>(p) = 0;
  // A pixel's decision is noisy (grain, a cell beside it): the band takes the majority of
  // each 3 x 3 neighbourhood, so the edge keeps its shape.
  cv::Mat majority;
  cv::medianBlur(foreground, majority, 3);
  majority.copyTo(foreground, band);
}

}  // namespace

Segmentation segment_tissue(const cv::Mat& flat_od, double pixel_size_um,
                            const SegmentationOptions& options) {
  GENEATLAS_ASSERT(flat_od.type() == CV_32F && !flat_od.empty(), "flattened OD image expected");
  GENEATLAS_ASSERT(pixel_size_um > 0, "pixel size must be positive");
  const double px_area_um2 = pixel_size_um * pixel_size_um;
  const double px_area_mm2 = px_area_um2 * 1e-6;
  Segmentation seg;
  seg.mask = cv::Mat::zeros(flat_od.size(), CV_8U);
  seg.tissue = cv::Mat::zeros(flat_od.size(), CV_8U);
  const double sigma = options.smoothing_um / pixel_size_um;
  cv::GaussianBlur(flat_od, seg.smoothed_od, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);

  // Levels. Each block of about 50 µm is represented by its floor, a low quantile of its
  // pixels: the unstained tissue between the cells, so that glass, pale tissue and densely
  // expressing tissue form two classes (glass and tissue), not three. An Otsu split of the
  // floors separates them even when the tissue is faint; the darkest 1% (stains) are
  // clipped. Background = median of the glass blocks' pixels, tissue = median of the
  // tissue blocks' floors (unstained tissue).
  const int block_px =
      std::max(2, static_cast<int>(std::lround(options.level_block_um / pixel_size_um)));
  // Texture as well (the spread of each block's smoothed OD): sensor noise is mostly gone
  // there, cells and fibres are not.
  const std::vector<cv::Mat> block_levels =
      block_quantiles(seg.smoothed_od, block_px, {options.floor_quantile, 0.1, 0.9});
  const cv::Mat& blocks = block_levels[0];
  const cv::Mat spread = block_levels[2] - block_levels[1];
  std::vector<float> block_values(blocks.begin<float>(), blocks.end<float>());
  std::vector<float> sorted = block_values;
  const auto clip = static_cast<float>(quantile(sorted, 0.99));
  for (float& v : block_values) v = std::min(v, clip);
  const double split = otsu_threshold(block_values);
  const auto spread_of = [&](std::size_t i) { return spread.ptr<float>()[i]; };
  std::vector<char> glass(block_values.size());
  std::vector<float> paler_spread;
  std::size_t smooth = 0;
  for (std::size_t i = 0; i < block_values.size(); ++i) {
    glass[i] = block_values[i] < split;
    if (glass[i]) paler_spread.push_back(spread_of(i));
    smooth += spread_of(i) <= options.glass_max_texture_od;
  }
  seg.glass_visible = paler_spread.empty() ||
                      quantile(paler_spread, 0.5) <= options.glass_max_texture_od;
  // Where expression covers much of the section, its blocks form a class of their own and
  // the Otsu split falls between tissue and expression: glass and tissue share the paler
  // class, which is then textured. Glass is still there when many blocks are smooth and
  // clearly paler than the textured ones (pale tissue can be nearly as smooth, but is
  // not paler than the tissue around it); they are the glass.
  std::vector<float> smooth_floors, textured_floors;
  for (std::size_t i = 0; i < block_values.size(); ++i)
    (spread_of(i) <= options.glass_max_texture_od ? smooth_floors : textured_floors)
        .push_back(block_values[i]);
  const bool glass_by_texture =
      !seg.glass_visible && smooth >= options.min_glass_share * block_values.size() &&
      quantile(textured_floors, 0.5) - quantile(smooth_floors, 0.5) >= options.min_contrast_od;
  if (glass_by_texture) {
    seg.glass_visible = true;
    for (std::size_t i = 0; i < block_values.size(); ++i)
      glass[i] = spread_of(i) <= options.glass_max_texture_od;
  }
  std::vector<float> below;
  const double to_block_x = static_cast<double>(blocks.cols) / flat_od.cols,
               to_block_y = static_cast<double>(blocks.rows) / flat_od.rows;
  for_each_sample(seg.smoothed_od, [&](int x, int y, float value) {
    const int bx = std::min(blocks.cols - 1, static_cast<int>(x * to_block_x));
    const int by = std::min(blocks.rows - 1, static_cast<int>(y * to_block_y));
    if (glass[static_cast<std::size_t>(by) * blocks.cols + bx]) below.push_back(value);
  });
  seg.background_od = quantile(below, 0.5);
  std::vector<float> tissue_floors, glass_spread, glass_tops;
  for (std::size_t i = 0; i < block_values.size(); ++i) {
    // Tissue blocks: textured and darker than glass (not the blocks across the outline,
    // whose floor is glass), whichever side of the split: where expression makes a class
    // of its own, the split falls between tissue and expression.
    if (spread_of(i) > options.glass_max_texture_od &&
        block_values[i] >= seg.background_od + options.min_contrast_od)
      tissue_floors.push_back(block_values[i]);
    if (glass[i] && spread_of(i) <= options.glass_max_texture_od) {
      glass_spread.push_back(spread_of(i));
      glass_tops.push_back(block_levels[2].ptr<float>()[i]);
    }
  }
  seg.tissue_od = tissue_floors.empty() ? seg.background_od : quantile(tissue_floors, 0.5);
  // The noise within glass blocks (their 10-90% spread is 2.56 sigmas): the spread of all
  // glass pixels together would add the clear insides of bubbles and residual shading.
  seg.background_noise_od = quantile(glass_spread, 0.5) / 2.563;
  // The darkest glass: residual shading that the illumination field did not remove.
  const double glass_ceiling = quantile(glass_tops, options.glass_ceiling_quantile);
  // The outlines are traced before the edge is trimmed to its midpoint (the boundary
  // points are moved onto it anyway, and a trimmed edge is ragged); the masks after.
  cv::Mat foreground, beyond_edge;
  if (seg.glass_visible) {
    const double contrast = seg.tissue_od - seg.background_od;
    if (contrast < options.min_contrast_od) {
      seg.threshold_od = seg.background_od + options.min_contrast_od;
      seg.quality.issues.push_back(
          {QualityFlag::no_tissue,
           fmt::format(
               "tissue is only {:.3f} OD darker than the background (at least {:.3f} needed)",
               contrast, options.min_contrast_od)});
      return seg;
    }
    const double noise_floor = seg.background_od + options.noise_sigmas * seg.background_noise_od;
    seg.threshold_od = std::max(seg.background_od + 0.5 * contrast, noise_floor);
    seg.edge_threshold_od =
        std::min(seg.threshold_od, std::max({seg.background_od + options.edge_fraction * contrast,
                                             noise_floor, glass_ceiling}));
    // The seeds without thin lines: a bubble's dark rim must not claim the glass beside it.
    cv::Mat seeds = seg.smoothed_od > seg.threshold_od;
    remove_thin_lines(seeds, options.max_line_width_um / pixel_size_um);
    foreground = hysteresis(seg.smoothed_od > seg.edge_threshold_od, seeds);
    cv::Mat trimmed = foreground.clone();
    trim_to_edge_midpoint(seg.smoothed_od, trimmed,
                          std::max(2, static_cast<int>(std::lround(options.edge_window_um /
                                                                   pixel_size_um))),
                          seg.edge_threshold_od - seg.background_od);
    beyond_edge = foreground & ~trimmed;
  } else {
    // Tissue is every block but the smooth ones that are also as pale as the palest floors.
    std::vector<float> floors = block_values;
    const double palest = quantile(floors, 0.02);
    cv::Mat textured = (spread > options.glass_max_texture_od) |
                       (blocks > palest + options.min_contrast_od);
    // A lone smooth block inside tissue (pale tissue without cells) is not glass.
    cv::morphologyEx(textured, textured, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_RECT, {3, 3}), {-1, -1}, 1,
                     cv::BORDER_REPLICATE);
    cv::resize(textured, foreground, flat_od.size(), 0, 0, cv::INTER_NEAREST);
    seg.background_od = palest;
    seg.threshold_od = palest + options.min_contrast_od;
    seg.edge_threshold_od = seg.threshold_od;
  }
  remove_thin_lines(foreground, options.max_line_width_um / pixel_size_um);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(foreground, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);

  double foreground_um2 = 0;
  std::vector<int> order;  // non-dust contours
  std::vector<double> areas(contours.size());
  for (std::size_t i = 0; i < contours.size(); ++i) {
    areas[i] = pixel_area(contours[i]);
    foreground_um2 += areas[i] * px_area_um2;
    if (areas[i] * px_area_mm2 >= options.min_piece_area_mm2) order.push_back(static_cast<int>(i));
  }
  std::sort(order.begin(), order.end(), [&](int a, int b) { return areas[a] > areas[b]; });
  const double largest_mm2 = order.empty() ? 0 : areas[order[0]] * px_area_mm2;
  if (largest_mm2 < options.min_tissue_area_mm2) {
    seg.contamination_um2 = foreground_um2;
    seg.quality.issues.push_back(
        {QualityFlag::no_tissue,
         fmt::format("largest piece is {:.3f} mm² (at least {:.3f} mm² needed)", largest_mm2,
                     options.min_tissue_area_mm2)});
    return seg;
  }

  const cv::Rect main_bounds = cv::boundingRect(contours[order[0]]);
  const double max_gap_px = options.max_piece_gap_um / pixel_size_um;
  double kept_um2 = 0;
  for (int index : order) {
    TissuePiece piece;
    piece.area_um2 = areas[index] * px_area_um2;
    piece.bounds = cv::boundingRect(contours[index]);
    if (index != order[0] && areas[index] >= options.min_piece_fraction * areas[order[0]] &&
        gap_px(piece.bounds, main_bounds) <= max_gap_px) {
      // Tissue, not a stain (much darker) nor shaded glass (smooth).
      const PieceTone tone =
          tone_inside(seg.smoothed_od, spread, block_px, contours[index], piece.bounds);
      piece.kept = tone.lower_quartile_od <= options.max_piece_darkness * seg.tissue_od &&
                   tone.median_spread_od > options.glass_max_texture_od;
    }
    piece.kept = piece.kept || index == order[0];
    if (piece.kept) {
      seg.outlines.push_back(contours[index]);
      kept_um2 += piece.area_um2;
    }
    seg.pieces.push_back(piece);
  }
  cv::drawContours(seg.mask, seg.outlines, -1, cv::Scalar(255), cv::FILLED);
  if (!beyond_edge.empty()) {
    // Only the outer edge is trimmed in `mask` (holes stay filled): the trimmed pixels
    // within the trim band's reach of the outside.
    cv::Mat near_outside;
    cv::dilate(seg.mask == 0, near_outside, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
    seg.mask.setTo(0, beyond_edge & near_outside);
    foreground.setTo(0, beyond_edge);
  }
  cv::bitwise_and(seg.mask, foreground, seg.tissue);
  seg.area_um2 = cv::countNonZero(seg.mask) * px_area_um2;
  seg.tissue_area_um2 = cv::countNonZero(seg.tissue) * px_area_um2;
  seg.contamination_um2 = std::max(0.0, foreground_um2 - kept_um2);

  auto& issues = seg.quality.issues;
  const double border_um = border_pixels(seg.mask) * pixel_size_um;
  if (border_um > options.border_touch_um)
    issues.push_back({QualityFlag::touches_border,
                      fmt::format("tissue runs {:.0f} µm along the image border (limit {:.0f} µm)",
                                  border_um, options.border_touch_um)});
  if (seg.pieces.size() > 1 &&
      seg.pieces[1].area_um2 >= options.similar_piece_ratio * seg.pieces[0].area_um2)
    issues.push_back({QualityFlag::several_large_pieces,
                      fmt::format("second piece is {:.0f}% of the largest (limit {:.0f}%)",
                                  100 * seg.pieces[1].area_um2 / seg.pieces[0].area_um2,
                                  100 * options.similar_piece_ratio)});
  const double contamination = seg.contamination_um2 / seg.area_um2;
  if (contamination > options.contamination_fraction)
    issues.push_back(
        {QualityFlag::heavy_contamination,
         fmt::format("dark material outside the tissue: {:.2f} mm², {:.1f}% of the tissue's "
                     "{:.2f} mm² (limit {:.1f}%)",
                     seg.contamination_um2 * 1e-6, 100 * contamination, seg.area_um2 * 1e-6,
                     100 * options.contamination_fraction)});
  std::vector<cv::Point> hull;
  cv::convexHull(seg.outlines[0], hull);
  seg.solidity = cv::contourArea(seg.outlines[0]) / std::max(1.0, cv::contourArea(hull));
  if (seg.solidity < options.min_solidity)
    issues.push_back(
        {QualityFlag::irregular_outline,
         fmt::format("tissue fills {:.0f}% of its convex hull (at least {:.0f}% expected)",
                     100 * seg.solidity, 100 * options.min_solidity)});
  const double area_mm2 = seg.area_um2 * 1e-6;
  if (options.expected_area_mm2 > 0 && std::abs(area_mm2 - options.expected_area_mm2) >
                                           options.area_tolerance * options.expected_area_mm2)
    issues.push_back(
        {QualityFlag::unexpected_area,
         fmt::format("section area is {:.2f} mm², expected {:.2f} mm² ± {:.0f}%", area_mm2,
                     options.expected_area_mm2, 100 * options.area_tolerance)});
  return seg;
}

}  // namespace geneatlas::image
