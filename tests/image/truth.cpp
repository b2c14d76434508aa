#include "truth.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <tuple>
#include <utility>

#include "geneatlas/core/error.h"

namespace geneatlas::image::test {

BoundaryScore summarize_boundary(const std::vector<double>& distances_px,
                                 std::vector<double> normal_errors_deg) {
  GENEATLAS_ASSERT(distances_px.size() == normal_errors_deg.size(), "one normal error per point");
  BoundaryScore score;
  if (distances_px.empty()) return score;
  for (const double d : distances_px) {
    score.mean_distance_px += d;
    score.max_distance_px = std::max(score.max_distance_px, d);
  }
  score.mean_distance_px /= distances_px.size();
  auto& errors = normal_errors_deg;
  score.max_normal_error_deg = *std::max_element(errors.begin(), errors.end());
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  score.median_normal_error_deg = errors[errors.size() / 2];
  return score;
}

BoundaryScore score_boundary(const BoundaryPoints& points, const std::vector<Ellipse>& outlines) {
  std::vector<double> distances, errors;
  for (int i = 0; i < points.size(); ++i) {
    const Vec2 p = points.points.row(i).transpose();
    const Ellipse* nearest = nullptr;
    double distance = 1e18;
    for (const Ellipse& e : outlines)
      if (const double d = std::abs(e.signed_distance(p)); d < distance) {
        distance = d;
        nearest = &e;
      }
    distances.push_back(distance);
    const double cosine =
        std::clamp(nearest->normal_near(p).dot(points.normals.row(i).transpose()), -1.0, 1.0);
    errors.push_back(std::acos(cosine) * 180 / std::numbers::pi);
  }
  return summarize_boundary(distances, std::move(errors));
}

CellScore score_cells(const std::vector<Cell>& detected, const std::vector<TrueCell>& truth,
                      double max_distance_px) {
  CellScore score;
  score.truth = static_cast<int>(truth.size());
  score.detected = static_cast<int>(detected.size());
  // Candidate pairs through a grid of cells max_distance_px wide.
  const double cell = std::max(1.0, max_distance_px);
  std::vector<std::tuple<double, int, int>> pairs;
  std::vector<std::pair<long long, int>> keyed;
  const auto key = [&](const Vec2& p, int dx, int dy) {
    return (static_cast<long long>(std::floor(p.x() / cell)) + dx) * 1000003LL +
           static_cast<long long>(std::floor(p.y() / cell)) + dy;
  };
  for (int j = 0; j < score.detected; ++j) keyed.emplace_back(key(detected[j].position, 0, 0), j);
  std::sort(keyed.begin(), keyed.end());
  for (int i = 0; i < score.truth; ++i)
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        const long long k = key(truth[i].position, dx, dy);
        for (auto it = std::lower_bound(keyed.begin(), keyed.end(), std::make_pair(k, -1));
             it != keyed.end() && it->first == k; ++it) {
          const double d = (detected[it->second].position - truth[i].position).norm();
          if (d <= max_distance_px) pairs.emplace_back(d, i, it->second);
        }
      }
  std::sort(pairs.begin(), pairs.end());
  std::vector<char> truth_used(truth.size(), 0), detected_used(detected.size(), 0);
  for (const auto& [d, i, j] : pairs) {
    if (truth_used[i] || detected_used[j]) continue;
    truth_used[i] = detected_used[j] = 1;
    ++score.matched;
    if (detected[j].level == truth[i].level) ++score.level_correct;
  }
  return score;
}

}  // namespace geneatlas::image::test
