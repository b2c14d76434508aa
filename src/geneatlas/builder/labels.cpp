#include "geneatlas/builder/labels.h"

#include <map>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::builder {
namespace {

// Relabels pieces below `min_piece_px`; returns whether anything changed.
bool merge_small_pieces(cv::Mat& labels, int min_piece_px) {
  double max_value = 0;
  cv::minMaxLoc(labels, nullptr, &max_value);
  bool changed = false;
  for (int value = 0; value <= static_cast<int>(max_value); ++value) {
    cv::Mat mask = labels == value, pieces, stats, centroids;
    if (cv::countNonZero(mask) == 0) continue;
    const int count = cv::connectedComponentsWithStats(mask, pieces, stats, centroids, 4, CV_32S);
    for (int piece = 1; piece < count; ++piece) {
      if (stats.at<int>(piece, cv::CC_STAT_AREA) >= min_piece_px) continue;
      const int x0 = stats.at<int>(piece, cv::CC_STAT_LEFT), y0 = stats.at<int>(piece, cv::CC_STAT_TOP);
      const int w = stats.at<int>(piece, cv::CC_STAT_WIDTH), h = stats.at<int>(piece, cv::CC_STAT_HEIGHT);
      // The outside piece touching the image border is the true outside: keep it.
      if (value == 0 && (x0 == 0 || y0 == 0 || x0 + w == labels.cols || y0 + h == labels.rows)) continue;
      std::map<int, int> border;
      for (int r = y0; r < y0 + h; ++r)
        for (int c = x0; c < x0 + w; ++c) {
          if (pieces.at<int>(r, c) != piece) continue;
          const int dr[4] = {-1, 1, 0, 0}, dc[4] = {0, 0, -1, 1};
          for (int d = 0; d < 4; ++d) {
            const int rr = r + dr[d], cc = c + dc[d];
            const int neighbour = (rr < 0 || cc < 0 || rr >= labels.rows || cc >= labels.cols) ? 0 : labels.at<int>(rr, cc);
            if (neighbour != value) ++border[neighbour];
          }
        }
      if (border.empty()) continue;
      int best = border.begin()->first;
      for (const auto& [label, n] : border)
        if (n > border[best]) best = label;
      for (int r = y0; r < y0 + h; ++r)
        for (int c = x0; c < x0 + w; ++c)
          if (pieces.at<int>(r, c) == piece) labels.at<int>(r, c) = best;
      changed = true;
    }
  }
  return changed;
}

// Opens pinch points; returns whether anything changed.
bool open_pinches(cv::Mat& labels) {
  bool changed = false;
  auto at = [&](int r, int c) { return (r < 0 || c < 0 || r >= labels.rows || c >= labels.cols) ? 0 : labels.at<int>(r, c); };
  auto inside = [&](int r, int c) { return r >= 0 && c >= 0 && r < labels.rows && c < labels.cols; };
  for (int r = 0; r <= labels.rows; ++r)
    for (int c = 0; c <= labels.cols; ++c) {
      // Window pixels: a = (r-1, c-1), b = (r-1, c), d = (r, c-1), e = (r, c).
      const int a = at(r - 1, c - 1), b = at(r - 1, c), d = at(r, c - 1), e = at(r, c);
      if (a == e && b != a && d != a) {
        if (inside(r - 1, c)) labels.at<int>(r - 1, c) = a;
        else if (inside(r, c - 1)) labels.at<int>(r, c - 1) = a;
        else continue;
        changed = true;
      } else if (b == d && a != b && e != b) {
        if (inside(r - 1, c - 1)) labels.at<int>(r - 1, c - 1) = b;
        else if (inside(r, c)) labels.at<int>(r, c) = b;
        else continue;
        changed = true;
      }
    }
  return changed;
}

}  // namespace

cv::Mat roll_up(const cv::Mat& ontology_ids, const GroupMap& groups) {
  GENEATLAS_ASSERT(ontology_ids.type() == CV_32S, "ontology ids must be CV_32S");
  cv::Mat out(ontology_ids.size(), CV_32S);
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c) {
      const int id = ontology_ids.at<int>(r, c);
      if (id == 0) {
        out.at<int>(r, c) = 0;
        continue;
      }
      const int group = groups.group_of(id);
      if (group < 0 && !groups.ontology().find(id))
        throw Error(fmt::format("label image has structure id {} that the ontology lacks", id));
      out.at<int>(r, c) = group < 0 ? -1 : group + 1;
    }
  return out;
}

cv::Mat merge_unassigned(const cv::Mat& rolled) {
  cv::Mat sources = rolled <= 0;  // distanceTransform measures to the zero (grey) pixels
  if (cv::countNonZero(sources) == sources.rows * sources.cols)
    throw Error("label image has no pixel of any atlas region");
  cv::Mat distance, nearest;
  cv::distanceTransform(sources, distance, nearest, cv::DIST_L2, cv::DIST_MASK_5, cv::DIST_LABEL_PIXEL);
  std::vector<int> value_of_source(rolled.rows * rolled.cols + 1, 0);
  for (int r = 0; r < rolled.rows; ++r)
    for (int c = 0; c < rolled.cols; ++c)
      if (rolled.at<int>(r, c) > 0) value_of_source[nearest.at<int>(r, c)] = rolled.at<int>(r, c);
  cv::Mat out = rolled.clone();
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c)
      if (out.at<int>(r, c) < 0) out.at<int>(r, c) = value_of_source[nearest.at<int>(r, c)];
  return out;
}

cv::Mat clean_labels(const cv::Mat& labels, int min_piece_px) {
  cv::Mat out = labels.clone();
  for (int round = 0; round < 20; ++round) {
    const bool merged = merge_small_pieces(out, min_piece_px);
    const bool opened = open_pinches(out);
    if (!merged && !opened) break;
  }
  return out;
}

std::vector<int> label_areas(const cv::Mat& labels, int max_label) {
  std::vector<int> areas(max_label + 1, 0);
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c) {
      const int v = labels.at<int>(r, c);
      if (v >= 0 && v <= max_label) ++areas[v];
    }
  return areas;
}

}  // namespace geneatlas::builder
