#include "geneatlas/builder/quality.h"

#include <algorithm>
#include <cmath>

#include "geneatlas/subdiv/curves.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::builder {
namespace {

// Nearest-segment queries over the traced boundary, bucketed on a grid.
class SegmentIndex {
 public:
  SegmentIndex(const BoundaryNetwork& network, double cell) : cell_(cell) {
    for (const BoundaryChain& chain : network.chains) {
      const std::size_t n = chain.points.size();
      for (std::size_t i = 0; i + 1 < n + (chain.closed ? 1 : 0); ++i) add(chain.points[i], chain.points[(i + 1) % n]);
    }
  }
  double distance(const Vec2& p) const {
    const long cx = cell_of(p.x()), cy = cell_of(p.y());
    double best = std::numeric_limits<double>::infinity();
    for (long ring = 0; ring < 4096; ++ring) {
      for (long x = cx - ring; x <= cx + ring; ++x)
        for (long y = cy - ring; y <= cy + ring; ++y) {
          if (std::max(std::abs(x - cx), std::abs(y - cy)) != ring) continue;
          auto it = cells_.find(key(x, y));
          if (it == cells_.end()) continue;
          for (int s : it->second) best = std::min(best, distance_to_polyline(p, {segments_[s].first, segments_[s].second}, false));
        }
      if (best <= ring * cell_) break;
    }
    return best;
  }

 private:
  long cell_of(double v) const { return static_cast<long>(std::floor(v / cell_)); }
  static long long key(long x, long y) { return (static_cast<long long>(x) << 32) ^ (y & 0xffffffffLL); }
  void add(const Vec2& a, const Vec2& b) {
    const int id = static_cast<int>(segments_.size());
    segments_.emplace_back(a, b);
    for (long x = cell_of(std::min(a.x(), b.x())); x <= cell_of(std::max(a.x(), b.x())); ++x)
      for (long y = cell_of(std::min(a.y(), b.y())); y <= cell_of(std::max(a.y(), b.y())); ++y) cells_[key(x, y)].push_back(id);
  }
  double cell_;
  std::vector<std::pair<Vec2, Vec2>> segments_;
  std::unordered_map<long long, std::vector<int>> cells_;
};

}  // namespace

Quality measure_quality(const atlas::Atlas& atlas, const cv::Mat& labels, double pixel_um, int level) {
  Quality quality;
  quality.level = level;
  quality.quads = atlas.mesh.num_quads();
  const subdiv::Hierarchy hierarchy(atlas.mesh, level);
  const Positions points = hierarchy.positions(atlas.mesh.vertices, level);
  const viz::PixelMap map = viz::PixelMap::uniform(pixel_um, Vec2(0, labels.rows * pixel_um));
  std::vector<int> region_ids;
  for (const auto& r : atlas.regions) region_ids.push_back(r.id);
  const cv::Mat drawn = viz::rasterize_regions(hierarchy.level(level), viz::to_pixels(points, map), region_ids, labels.size());
  cv::Mat truth(labels.size(), CV_16U, cv::Scalar(0));
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c) {
      const auto it = std::find(region_ids.begin(), region_ids.end(), labels.at<int>(r, c));
      if (it != region_ids.end()) truth.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(1 + (it - region_ids.begin()));
    }
  const double brain = cv::countNonZero(labels != 0);
  double sum = 0;
  quality.min_dice = 1;
  for (std::size_t i = 0; i < atlas.regions.size(); ++i) {
    RegionQuality rq;
    rq.region_id = atlas.regions[i].id;
    rq.acronym = atlas.regions[i].acronym.empty() ? atlas.regions[i].name : atlas.regions[i].acronym;
    rq.dice = viz::dice(drawn, truth, static_cast<int>(i) + 1);
    rq.area_fraction = cv::countNonZero(truth == static_cast<int>(i) + 1) / std::max(brain, 1.0);
    sum += rq.dice;
    if (rq.dice < quality.min_dice) {
      quality.min_dice = rq.dice;
      quality.worst_region = rq.acronym;
    }
    if (rq.area_fraction > 0.01) quality.min_dice_large = std::min(quality.min_dice_large, rq.dice);
    quality.regions.push_back(rq);
  }
  quality.mean_dice = sum / std::max<std::size_t>(1, atlas.regions.size());

  const BoundaryNetwork traced = trace_boundaries(labels, pixel_um);
  const SegmentIndex index(traced, 4 * pixel_um);
  auto acronym = [&](int region) {
    for (const auto& r : atlas.regions)
      if (r.id == region) return r.acronym.empty() ? r.name : r.acronym;
    return std::string("outside");
  };
  double total = 0;
  long samples = 0;
  for (const auto& line : subdiv::crease_polylines(hierarchy, subdiv::extract_crease_curves(hierarchy), points, level)) {
    CurveQuality cq;
    cq.between = acronym(line.left_region) + "|" + acronym(line.right_region);
    double curve_total = 0;
    for (Eigen::Index i = 0; i < line.points.rows(); ++i) {
      const double d = index.distance(line.points.row(i).transpose());
      curve_total += d;
      cq.max_um = std::max(cq.max_um, d);
    }
    cq.mean_um = curve_total / std::max<Eigen::Index>(1, line.points.rows());
    total += curve_total;
    samples += line.points.rows();
    if (cq.mean_um > quality.worst_curve_mean_um) {
      quality.worst_curve_mean_um = cq.mean_um;
      quality.worst_curve = cq.between;
    }
    quality.curves.push_back(cq);
  }
  quality.mean_curve_um = total / std::max(1L, samples);
  return quality;
}

nlohmann::json to_json(const Quality& q) {
  auto round3 = [](double v) { return std::round(v * 1000) / 1000; };
  nlohmann::json regions = nlohmann::json::array();
  for (const auto& r : q.regions)
    regions.push_back({{"id", r.region_id}, {"acronym", r.acronym}, {"dice", round3(r.dice)}, {"area_fraction", round3(r.area_fraction)}});
  return {{"level", q.level},
          {"quads", q.quads},
          {"inverted_quads_up_to_level_6", q.inverted_quads},
          {"mean_dice", round3(q.mean_dice)},
          {"min_dice", round3(q.min_dice)},
          {"min_dice_large_regions", round3(q.min_dice_large)},
          {"worst_region", q.worst_region},
          {"mean_curve_distance_um", round3(q.mean_curve_um)},
          {"worst_curve", q.worst_curve},
          {"worst_curve_mean_distance_um", round3(q.worst_curve_mean_um)},
          {"regions", regions}};
}

}  // namespace geneatlas::builder
