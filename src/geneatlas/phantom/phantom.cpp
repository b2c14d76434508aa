#include "geneatlas/phantom/phantom.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <sstream>

#include <Eigen/LU>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"
#include "geneatlas/phantom/paint.h"
#include "geneatlas/subdiv/locate.h"

namespace geneatlas::phantom {
namespace {

constexpr double kPi = 3.141592653589793;
// Independent random streams of one phantom seed.
enum Stream : std::uint64_t {
  kAnatomyStream = 1,
  kCellStream,
  kExpressionStream,
  kStainStream,
  kTextureStream,
  kIlluminationStream,
  kDustStream,
  kContaminationStream,
  kBubbleStream,
  kTearStream,
  kMissingStream,
  kArtefactChoiceStream,
  kLayerCellStream,
  kTintStream,
};
// The figures below are measured on real Allen ISH images by bench/phantom/real_calibration
// (docs/phantoms.md, "Calibrated on real images").
//
// How a cell looks: its radius, and for a non-expressing cell the median of the faint
// tissue-coloured OD it adds (log-normal between cells, sd kFaintSpread of the log).
struct CellLook {
  double radius_um[2];
  double faint_median_od;
};
constexpr CellLook kOrdinaryCell = {{5.0, 7.5}, 0.06};
constexpr double kFaintSpread = 0.5;
// The mean OD an expressing cell shows above the tissue at 2 µm resolution (its peak once
// smoothed by a Gaussian of kLevelSmoothingUm), at kLevelPixelUm: low and medium uniform
// inside the bands of image analysis (image::CellOptions low_od 0.25, medium_od 0.33,
// high_od 0.42) with a margin of 0.01-0.015, high log-uniform up to 1.5 (real high cells
// reach it: q90 of real peaks >= 0.5 is 1.48). The stamp's central OD is this over
// peak_fraction at kLevelPixelUm, so the same cell imaged at coarser pixels shows less.
constexpr double kLevelOd[4][2] = {{0, 0}, {0.26, 0.32}, {0.345, 0.405}, {0.44, 1.5}};
constexpr double kLevelPixelUm = 3.3, kLevelSmoothingUm = 2.0;
// Slide-wide draws: unstained tissue OD (log-uniform), stain hue along kStainHueAxis, edge
// shading (fade at the edge and its 1/e width).
constexpr double kTissueOdRange[2] = {0.015, 0.085};
constexpr double kStainHueRange[2] = {-0.144, 0.088}, kStainHueSd = 0.057;
constexpr double kEdgeFadeRange[2] = {0.4, 0.7}, kEdgeWidthUmRange[2] = {40, 80};
constexpr double kMedianTissueOd = 0.039;
// Dense layers: cells per mm² of the layer, their look, and where the layer lies.
struct LayerLook {
  double density_per_mm2;
  CellLook cell;
};
constexpr LayerLook kLayerLooks[kDenseLayers] = {
    {6400, {{5.0, 6.6}, 0.15}},   // dentate granule
    {2700, {{8.0, 10.0}, 0.06}},  // Purkinje
    {6400, {{4.0, 5.5}, 0.15}},   // cerebellar granule
};
constexpr double kDentateThicknessUm = 55, kDentateOpeningRad = 110 * 3.141592653589793 / 180;
constexpr double kDentateAxesShare = 0.28;  // semi-axes: this share of HPF's extent
constexpr double kPurkinjeDepthUm[2] = {150, 165}, kGranuleDepthUm[2] = {165, 365};
constexpr double kDepthCellUm = 10;                       // cortical depth grid spacing
constexpr int kRasterLevel = 3;                           // mesh level of the label image
// Mask values while a phantom is made: tissue, and torn or missing parts (tissue or not),
// which become 0 once the cells are placed.
constexpr std::uint8_t kTissue = 255, kRemoved = 1;

// Anatomy in the tint, measured on the real Prox1 section 70 by
// bench/phantom/phantom_anatomy_calibration (docs/phantoms.md, "Anatomy in the tint"): the
// background tint with the stained cells taken out, relative to the section's median.
struct RegionTone {
  const char* acronym;
  double tone;
};
constexpr RegionTone kRegionTones[] = {{"Isocortex", 1.27}, {"STR", 0.90}, {"TH", 0.92}, {"MY", 1.24}, {"CB", 0.89}};
constexpr double kFibreTone = 0.66;       // corpus callosum 0.67, cerebellar white matter 0.65
constexpr double kVentricleTone = 0.45;   // lateral ventricle box 0.46 of the cortex beside it
constexpr double kLayer1Share = 0.97;     // cortical layer 1 against layers 2-6
constexpr double kFascicleShare = 0.73;   // striatum q10 / q50 (the fascicles are its pale tail)
constexpr double kStructureSpread = 0.06; // each structure's tone within +-6% of its region's
constexpr double kAnatomyContrastMax = 1.2;
constexpr double kFascicleCellUm = 70;    // one fascicle per grid cell at most

// CPU seconds since `start` (std::clock: this process; phantoms are made on one thread).
double seconds_since(std::clock_t start) { return static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC; }

const atlas::Region* find_any(const atlas::Atlas& a, std::initializer_list<const char*> names) {
  for (const char* n : names)
    if (const atlas::Region* r = a.find_region(n)) return r;
  return nullptr;
}

// A point where a ray from far outside towards `centre` first meets tissue (labels > 0).
Vec2 boundary_point(const cv::Mat& labels, const Vec2& centre, double angle) {
  const Vec2 dir(std::cos(angle), std::sin(angle));
  const double far = std::hypot(labels.cols, labels.rows);
  for (double r = far; r > 0; r -= 1.0) {
    const Vec2 p = centre + r * dir;
    const int x = static_cast<int>(std::floor(p.x())), y = static_cast<int>(std::floor(p.y()));
    if (x >= 0 && y >= 0 && x < labels.cols && y < labels.rows && labels.at<std::uint16_t>(y, x) != 0) return p;
  }
  return centre;
}

// Marks everything beyond a wavy cut perpendicular to `inward` at `depth` px from `edge`
// as removed (kRemoved in the mask).
void cut_piece(cv::Mat& mask, Rng& rng, const Vec2& edge, const Vec2& inward, double depth, double length) {
  const Vec2 along(-inward.y(), inward.x());
  const double wobble = 0.012 * length, wavelength = rng.uniform(0.15, 0.4) * length;
  const double phase = rng.uniform(0, 2 * kPi);
  std::vector<cv::Point> polygon;
  const int steps = 200;
  for (int i = 0; i <= steps; ++i) {
    const double s = (2.0 * i / steps - 1) * length;
    const double w = wobble * (std::sin(2 * kPi * s / wavelength + phase) + 0.4 * std::sin(5.3 * kPi * s / wavelength));
    const Vec2 p = edge + (depth + w) * inward + s * along;
    polygon.emplace_back(cvRound(p.x()), cvRound(p.y()));
  }
  for (double s : {length, -length}) {
    const Vec2 p = edge - 2 * length * inward + s * along;
    polygon.emplace_back(cvRound(p.x()), cvRound(p.y()));
  }
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{polygon}, cv::Scalar(kRemoved));
}

// A crack from the tissue edge inward: a tapering, meandering gap (kRemoved in the mask).
void tear(cv::Mat& mask, Rng& rng, const Vec2& edge, const Vec2& inward, double length) {
  const double crack = rng.uniform(0.15, 0.35) * length;
  const double width = rng.uniform(5, 16);
  double heading = std::atan2(inward.y(), inward.x()) + rng.uniform(-0.5, 0.5);
  std::vector<Vec2> centre{edge - 20.0 * inward};
  std::vector<double> widths{width};
  for (double s = 0; s < crack; s += 4) {
    heading += rng.normal(0, 0.08);
    centre.push_back(centre.back() + 4.0 * Vec2(std::cos(heading), std::sin(heading)));
    widths.push_back(width * std::pow(std::max(0.0, 1 - s / crack), 0.6) + 0.6);
  }
  std::vector<cv::Point> polygon;
  for (std::size_t i = 0; i < centre.size(); ++i) {
    const std::size_t j = std::min(i + 1, centre.size() - 1), k = i == 0 ? 0 : i - 1;
    const Vec2 t = (centre[j] - centre[k]).normalized();
    const Vec2 p = centre[i] + 0.5 * widths[i] * Vec2(-t.y(), t.x());
    polygon.emplace_back(cvRound(p.x() * 16), cvRound(p.y() * 16));
  }
  for (std::size_t i = centre.size(); i-- > 0;) {
    const std::size_t j = std::min(i + 1, centre.size() - 1), k = i == 0 ? 0 : i - 1;
    const Vec2 t = (centre[j] - centre[k]).normalized();
    const Vec2 p = centre[i] - 0.5 * widths[i] * Vec2(-t.y(), t.x());
    polygon.emplace_back(cvRound(p.x() * 16), cvRound(p.y() * 16));
  }
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{polygon}, cv::Scalar(kRemoved), cv::LINE_8, 4);
}

// The corners of quad q of `level` (subdiv::Hierarchy::quad_corners without its checks,
// for the loops over every level-k quad).
std::array<Vec2, 4> corners_of(const subdiv::Level& level, const Positions& positions, int q) {
  const auto& quad = level.quads[q];
  std::array<Vec2, 4> corners;
  for (int i = 0; i < 4; ++i) corners[i] = Vec2(positions(quad[i], 0), positions(quad[i], 1));
  return corners;
}

nlohmann::json matrix_json(const Eigen::Matrix2d& m) {
  return {{m(0, 0), m(0, 1)}, {m(1, 0), m(1, 1)}};
}
nlohmann::json positions_json(const Positions& p) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < p.rows(); ++i) rows.push_back({p(i, 0), p(i, 1)});
  return rows;
}
double round_to(double v, double unit) { return std::round(v / unit) * unit; }

}  // namespace

// ---------------------------------------------------------------------------------------
// Artefacts

Artefacts Artefacts::none() {
  Artefacts a;
  a.illumination = a.dust = false;
  return a;
}

Artefacts Artefacts::all() {
  Artefacts a;
  a.illumination = a.dust = a.stains = a.bubbles = a.tear = a.missing_piece = true;
  return a;
}

Artefacts Artefacts::random(std::uint64_t seed) {
  Rng rng(stream_seed(seed, kArtefactChoiceStream));
  Artefacts a;
  a.illumination = rng.chance(0.7);
  a.dust = rng.chance(0.7);
  a.stains = rng.chance(0.3);
  a.bubbles = rng.chance(0.2);
  a.tear = rng.chance(0.15);
  a.missing_piece = rng.chance(0.15);
  return a;
}

Artefacts Artefacts::parse(const std::string& list, std::uint64_t seed) {
  if (list == "none") return none();
  if (list == "all") return all();
  if (list == "random") return random(seed);
  Artefacts a = none();
  std::stringstream in(list);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item == "illumination") a.illumination = true;
    else if (item == "dust") a.dust = true;
    else if (item == "stains") a.stains = true;
    else if (item == "bubbles") a.bubbles = true;
    else if (item == "tear") a.tear = true;
    else if (item == "missing") a.missing_piece = true;
    else if (item == "bad") a.bad = true;
    else
      throw Error(fmt::format("unknown artefact '{}' in '{}': use none, all, random or a comma list of "
                              "illumination,dust,stains,bubbles,tear,missing,bad", item, list));
  }
  return a;
}

std::string Artefacts::to_string() const {
  std::string out;
  auto add = [&out](bool on, const char* name) {
    if (!on) return;
    if (!out.empty()) out += ',';
    out += name;
  };
  add(illumination, "illumination");
  add(dust, "dust");
  add(stains, "stains");
  add(bubbles, "bubbles");
  add(tear, "tear");
  add(missing_piece, "missing");
  add(bad, "bad");
  return out.empty() ? "none" : out;
}

// ---------------------------------------------------------------------------------------
// Generator

PhantomGenerator::PhantomGenerator(atlas::Atlas atlas, int count_level, std::optional<StructureSlice> structures)
    : atlas_(std::move(atlas)), count_level_(count_level), hierarchy_(atlas_.mesh, count_level),
      structures_(std::move(structures)) {
  atlas::validate(atlas_);
  if (atlas_.level != 0) throw Error(fmt::format("atlas '{}' is a level-{} mesh; phantoms need an M0 (level 0)", atlas_.name, atlas_.level));
  rest_positions_ = hierarchy_.positions(atlas_.mesh.vertices, count_level_);
  const subdiv::Level& counting = hierarchy_.level(count_level_);
  rest_quad_positive_.resize(counting.num_quads());
  for (int q = 0; q < counting.num_quads(); ++q) {
    const auto c = hierarchy_.quad_corners(rest_positions_, count_level_, q);
    rest_quad_positive_[q] = signed_quad_area(c[0], c[1], c[2], c[3]) > 0;
  }
  quad_region_.resize(counting.num_quads());
  for (int q = 0; q < counting.num_quads(); ++q) quad_region_[q] = atlas_.region_index(counting.quad_regions[q]);

  const int n = static_cast<int>(atlas_.regions.size());
  facts_.num_regions = n;
  for (const atlas::Region& r : atlas_.regions) {
    region_ids_.push_back(r.id);
    facts_.region_acronyms.push_back(r.acronym.empty() ? r.name : r.acronym);
  }
  auto index_of = [&](const atlas::Region* r) { return r ? atlas_.region_index(r->id) : -1; };
  const int hole = index_of(find_any(atlas_, {"VS", "ventricular systems"}));
  const int fibres = index_of(find_any(atlas_, {"fiber tracts", "fibre tracts"}));
  const int cerebellum = index_of(find_any(atlas_, {"CB", "Cerebellum"}));
  cerebellum_region_ = cerebellum;
  hippocampus_region_ = index_of(find_any(atlas_, {"HPF", "Hippocampal formation"}));
  facts_.region_is_hole.assign(n, 0);
  if (hole >= 0) facts_.region_is_hole[hole] = 1;

  // Region roles and looks. Tissue tone varies a little between regions (a fixed function
  // of the region id); fibre tracts are paler (real: the palest 5% of tissue blocks are at
  // 0.59 of the median); the cerebellum's dark granular layer is its dense layer.
  region_density_.assign(n, 1.0);
  region_tone_.resize(n);
  region_grain_.resize(n);
  for (int r = 0; r < n; ++r) {
    const std::uint64_t h = mix64(static_cast<std::uint64_t>(region_ids_[r]) ^ 0x746f6e65);
    region_tone_[r] = 0.92 + 0.16 * unit_double(h);
    region_grain_[r] = 0.12 + 0.14 * unit_double(mix64(h));
  }
  if (hole >= 0) {
    region_tone_[hole] = 0;
    region_density_[hole] = 0;
  }
  if (fibres >= 0) {
    region_tone_[fibres] = 0.6;
    region_density_[fibres] = 0.6;
  }
  // The measured grey-matter tones (the others keep their own tone), for the anatomy.
  region_anatomy_tone_ = region_tone_;
  for (const RegionTone& t : kRegionTones)
    if (const int r = index_of(find_any(atlas_, {t.acronym})); r >= 0) region_anatomy_tone_[r] = t.tone;
  if (fibres >= 0) region_anatomy_tone_[fibres] = kFibreTone;
  striatum_region_ = index_of(find_any(atlas_, {"STR", "Striatum"}));

  // Bounding boxes and sample points (level-0 quad centres) per region.
  const mesh::QuadMesh& m0 = atlas_.mesh;
  facts_.bbox_min = m0.vertices.colwise().minCoeff().transpose();
  facts_.bbox_max = m0.vertices.colwise().maxCoeff().transpose();
  facts_.region_min.assign(n, Vec2::Constant(1e300));
  facts_.region_max.assign(n, Vec2::Constant(-1e300));
  facts_.region_samples.assign(n, {});
  for (int q = 0; q < m0.num_quads(); ++q) {
    const int r = atlas_.region_index(m0.quad_regions[q]);
    Vec2 centre = Vec2::Zero();
    for (int v : m0.quads[q]) {
      centre += 0.25 * m0.vertex(v);
      facts_.region_min[r] = facts_.region_min[r].cwiseMin(m0.vertex(v));
      facts_.region_max[r] = facts_.region_max[r].cwiseMax(m0.vertex(v));
    }
    facts_.region_samples[r].push_back(centre);
  }

  // Dense layers: the dentate band about HPF's sample centroid, the cerebellar layers by
  // depth below the brain's surface.
  if (hippocampus_region_ >= 0 && !facts_.region_samples[hippocampus_region_].empty()) {
    const auto& samples = facts_.region_samples[hippocampus_region_];
    dentate_centre_ = Vec2::Zero();
    for (const Vec2& v : samples) dentate_centre_ += v / static_cast<double>(samples.size());
    dentate_axes_ = kDentateAxesShare * (facts_.region_max[hippocampus_region_] - facts_.region_min[hippocampus_region_]);
    facts_.layer_present[static_cast<int>(DenseLayer::kDentateGranule)] = true;
  }
  if (cerebellum_region_ >= 0) {
    facts_.layer_present[static_cast<int>(DenseLayer::kPurkinje)] = true;
    facts_.layer_present[static_cast<int>(DenseLayer::kCerebellarGranule)] = true;
  }

  // The layered region: the isocortex by name, else the tissue region with the longest
  // stretch of outer boundary.
  facts_.cortex_region = index_of(find_any(atlas_, {"Isocortex", "CTX", "cortex"}));
  if (facts_.cortex_region < 0) {
    const mesh::EdgeTopology topology = mesh::build_edge_topology(m0);
    std::vector<double> boundary_length(n, 0);
    for (std::size_t e = 0; e < topology.edges.size(); ++e)
      if (topology.is_boundary(static_cast<int>(e))) {
        const int r = atlas_.region_index(m0.quad_regions[topology.edge_quads[e][0]]);
        boundary_length[r] += (m0.vertex(topology.edges[e][0]) - m0.vertex(topology.edges[e][1])).norm();
      }
    double best = 0;
    for (int r = 0; r < n; ++r)
      if (!facts_.region_is_hole[r] && boundary_length[r] > best) {
        best = boundary_length[r];
        facts_.cortex_region = r;
      }
  }

  // Cortical depth: distance to the outside of the undeformed brain, on a 10 µm grid.
  const int depth_level = std::min(count_level_, 3);
  depth_cell_um_ = kDepthCellUm;
  depth_origin_ = Vec2(facts_.bbox_min.x() - 2 * depth_cell_um_, facts_.bbox_max.y() + 2 * depth_cell_um_);
  const viz::PixelMap depth_map = viz::PixelMap::uniform(depth_cell_um_, depth_origin_);
  const cv::Size depth_size(static_cast<int>((facts_.bbox_max.x() - facts_.bbox_min.x()) / depth_cell_um_) + 5,
                            static_cast<int>((facts_.bbox_max.y() - facts_.bbox_min.y()) / depth_cell_um_) + 5);
  const cv::Mat depth_labels = viz::rasterize_regions(
      hierarchy_.level(depth_level),
      viz::to_pixels(hierarchy_.positions(atlas_.mesh.vertices, depth_level), depth_map), region_ids_, depth_size);
  cv::Mat inside = depth_labels > 0;
  cv::distanceTransform(inside, depth_um_, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  depth_um_ *= depth_cell_um_;
}

double PhantomGenerator::cortical_depth(const Vec2& atlas_um) const {
  const double gx = (atlas_um.x() - depth_origin_.x()) / depth_cell_um_ - 0.5;
  const double gy = (depth_origin_.y() - atlas_um.y()) / depth_cell_um_ - 0.5;
  const int x = std::clamp(static_cast<int>(std::floor(gx)), 0, depth_um_.cols - 2);
  const int y = std::clamp(static_cast<int>(std::floor(gy)), 0, depth_um_.rows - 2);
  const double fx = std::clamp(gx - x, 0.0, 1.0), fy = std::clamp(gy - y, 0.0, 1.0);
  const auto at = [&](int yy, int xx) { return static_cast<double>(depth_um_.at<float>(yy, xx)); };
  return (1 - fy) * ((1 - fx) * at(y, x) + fx * at(y, x + 1)) + fy * ((1 - fx) * at(y + 1, x) + fx * at(y + 1, x + 1));
}

cv::Mat PhantomGenerator::anatomy_tone(const PhantomTruth& truth, const cv::Mat& labels, std::uint64_t seed) const {
  constexpr int kStep = TissueLook::kAnatomyStep;
  const double a = truth.anatomy_contrast;
  // Per slide: each kind's contrast varies around the measured one.
  Rng rng(seed);
  const double fibre = kFibreTone * std::exp(0.15 * rng.normal());
  const double ventricle = kVentricleTone * std::exp(0.2 * rng.normal());
  const double fascicle = 1 - (1 - kFascicleShare) * std::exp(0.2 * rng.normal());
  const double fascicle_angle = rng.uniform(0, kPi);  // their main direction in the atlas frame
  const Eigen::Matrix2d to_deformed = truth.pixel_map.linear.inverse(), to_warped = truth.affine.linear.inverse();
  auto rest_of = [&](const Vec2& pixel) {
    const Vec2 warped = to_warped * (to_deformed * (pixel - truth.pixel_map.offset) - truth.affine.offset);
    Vec2 x = warped;  // x + warp(x) = warped; the warp's gradient is below 1/2, so this contracts
    for (int i = 0; i < 4; ++i) x = warped - truth.warp.displacement(x);
    return x;
  };
  // A pale fascicle: one ellipse per grid cell of the rest frame, at most.
  auto in_fascicle = [&](const Vec2& rest) {
    const double gx = std::floor(rest.x() / kFascicleCellUm), gy = std::floor(rest.y() / kFascicleCellUm);
    const std::uint64_t h = mix64(seed ^ mix64(static_cast<std::uint64_t>(static_cast<std::int64_t>(gx)) * 0x9e3779b97f4a7c15ULL ^
                                               static_cast<std::uint64_t>(static_cast<std::int64_t>(gy))));
    if (unit_double(h) < 0.4) return false;
    const Vec2 centre = kFascicleCellUm * Vec2(gx + 0.3 + 0.4 * unit_double(mix64(h + 1)), gy + 0.3 + 0.4 * unit_double(mix64(h + 2)));
    const double angle = fascicle_angle + 0.5 * (unit_double(mix64(h + 3)) - 0.5);
    const double half_length = 25 + 20 * unit_double(mix64(h + 4)), half_width = 8 + 5 * unit_double(mix64(h + 5));
    const Vec2 d = rest - centre, along(std::cos(angle), std::sin(angle));
    const double u = d.dot(along) / half_length, v = (d.x() * along.y() - d.y() * along.x()) / half_width;
    return u * u + v * v < 1;
  };
  const cv::Mat& l = labels;
  cv::Mat nodes(l.rows / kStep + 2, l.cols / kStep + 2, CV_32F);
  for (int j = 0; j < nodes.rows; ++j)
    for (int i = 0; i < nodes.cols; ++i) {
      const int x = std::min(i * kStep, l.cols - 1), y = std::min(j * kStep, l.rows - 1);
      const int label = l.at<std::uint16_t>(y, x);
      float& out = nodes.at<float>(j, i);
      out = 1;
      if (label == 0 || region_tone_[label - 1] <= 0) continue;
      const int r = label - 1;
      const Vec2 rest = rest_of(Vec2(x + 0.5, y + 0.5));
      double target = region_anatomy_tone_[r];
      if (structures_) {
        const StructureSlice::Sample s = structures_->at(rest);
        switch (s.kind) {
          case StructureKind::kFibreTract: target = fibre; break;
          case StructureKind::kVentricle: target = ventricle; break;
          case StructureKind::kCorticalLayer1:
          case StructureKind::kGrey:
            // Where the CCF and the atlas's (smoothed) curves disagree the atlas wins: the
            // visible boundaries between regions are the truth's.
            if (s.region == r) {
              target *= 1 + kStructureSpread * (2 * unit_double(mix64(static_cast<std::uint64_t>(s.structure) ^ 0x73747275)) - 1);
              if (s.kind == StructureKind::kCorticalLayer1) target *= kLayer1Share;
            }
            break;
          case StructureKind::kOutside: break;
        }
      }
      if (r == striatum_region_ && in_fascicle(rest)) target *= fascicle;
      out = static_cast<float>(1 + a * (target / region_tone_[r] - 1));
    }
  return nodes;
}

DenseLayer PhantomGenerator::layer_at(const Vec2& atlas_um, int region) const {
  if (region == hippocampus_region_ && facts_.layer_present[static_cast<int>(DenseLayer::kDentateGranule)]) {
    const Vec2 u = (atlas_um - dentate_centre_).cwiseQuotient(dentate_axes_);
    const double radial = (u.norm() - 1) * dentate_axes_.minCoeff();  // ~ µm from the arc
    // The C opens anteriorly (-x): no band within half the opening of the -x direction.
    const double from_anterior = std::abs(std::atan2(u.y(), -u.x()));
    if (std::abs(radial) < 0.5 * kDentateThicknessUm && from_anterior > 0.5 * kDentateOpeningRad)
      return DenseLayer::kDentateGranule;
    return DenseLayer::kNone;
  }
  if (region == cerebellum_region_) {
    const double depth = cortical_depth(atlas_um);
    if (depth >= kPurkinjeDepthUm[0] && depth < kPurkinjeDepthUm[1]) return DenseLayer::kPurkinje;
    if (depth >= kGranuleDepthUm[0] && depth < kGranuleDepthUm[1]) return DenseLayer::kCerebellarGranule;
  }
  return DenseLayer::kNone;
}

bool PhantomGenerator::quad_may_hold(const std::array<Vec2, 4>& rest_corners, int region, DenseLayer layer) const {
  if (layer == DenseLayer::kDentateGranule) {
    if (region != hippocampus_region_) return false;
    double lo = 1e300, hi = -1e300;
    bool open_side = true;
    for (const Vec2& c : rest_corners) {
      const Vec2 u = (c - dentate_centre_).cwiseQuotient(dentate_axes_);
      const double radial = (u.norm() - 1) * dentate_axes_.minCoeff();
      lo = std::min(lo, radial);
      hi = std::max(hi, radial);
      open_side = open_side && std::abs(std::atan2(u.y(), -u.x())) <= 0.5 * kDentateOpeningRad;
    }
    return !open_side && hi > -0.5 * kDentateThicknessUm && lo < 0.5 * kDentateThicknessUm;
  }
  if (region != cerebellum_region_) return false;
  const double* band = layer == DenseLayer::kPurkinje ? kPurkinjeDepthUm : kGranuleDepthUm;
  double lo = 1e300, hi = -1e300;
  for (const Vec2& c : rest_corners) {
    const double d = cortical_depth(c);
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  return hi >= band[0] && lo < band[1];
}

Phantom PhantomGenerator::generate(const PhantomOptions& options, StageTimes* times) const {
  std::clock_t clock = std::clock();
  if (!(options.pixel_size_um > 0)) throw Error(fmt::format("pixel size {} µm is not positive", options.pixel_size_um));
  if (!(options.cell_density_per_mm2 > 0 && options.cell_density_per_mm2 < 1e6))
    throw Error(fmt::format("cell density {} per mm² is outside (0, 1e6)", options.cell_density_per_mm2));
  const double ps = options.pixel_size_um;
  const subdiv::Level& level = hierarchy_.level(count_level_);
  Phantom phantom;
  PhantomTruth& truth = phantom.truth;
  truth.section = atlas_.section;
  truth.atlas_name = atlas_.name;
  truth.seed = options.seed;
  truth.gene_seed = options.gene_seed;
  truth.pixel_size_um = ps;
  truth.count_level = count_level_;
  truth.region_ids = region_ids_;
  truth.region_acronyms = facts_.region_acronyms;
  truth.artefacts = options.artefacts;
  if (truth.artefacts.bad) truth.artefacts.stains = true;

  // --- Anatomy: warp then affine; shrink the warp until every level-k quad keeps its
  // orientation (it practically always does at the first try).
  Rng anatomy_rng(stream_seed(options.seed, kAnatomyStream));
  const Vec2 centre = 0.5 * (facts_.bbox_min + facts_.bbox_max);
  const double brain_length = (facts_.bbox_max - facts_.bbox_min).maxCoeff();
  truth.warp = random_warp(anatomy_rng, brain_length, options.deformation);
  truth.affine = random_linear_part(anatomy_rng, centre, options.deformation);
  const double translate_u = anatomy_rng.uniform(), translate_v = anatomy_rng.uniform();
  // The label image is drawn from the level-3 mesh: its polygons lie within a small
  // fraction of a pixel of level 5's at 3.3 µm/px (a test checks the agreement) and it
  // has 1/16 of the quads, which matters because filling a quad has a large fixed cost.
  // Cells are located in level k itself.
  const int raster_level = std::min(count_level_, kRasterLevel);
  truth.raster_level = raster_level;
  Positions deformed_raster, deformed_k;
  for (int attempt = 0;; ++attempt) {
    truth.m0_warped_um = apply_warp(truth.warp, atlas_.mesh.vertices);
    deformed_raster = hierarchy_.positions(apply_affine(truth.affine, truth.m0_warped_um), raster_level);
    deformed_k = deformed_raster;
    for (int j = raster_level; j < count_level_; ++j) deformed_k = hierarchy_.refine_once(deformed_k, j);
    // The affine map keeps orientation (positive scales), so every quad that is
    // counter-clockwise in the atlas must stay so; halve the warp until it does (after 30
    // halvings it is numerically zero and the test holds exactly).
    bool valid = true;
    for (int q = 0; q < level.num_quads() && valid; ++q) {
      if (!rest_quad_positive_[q]) continue;
      const auto c = corners_of(level, deformed_k, q);
      valid = signed_quad_area(c[0], c[1], c[2], c[3]) > 0;
    }
    if (valid || attempt == 30) break;
    for (WarpMode& m : truth.warp.modes) m.amplitude *= 0.5;
  }

  // --- Canvas: at least the minimum size, with the margin around the deformed brain; the
  // brain is placed at a random position inside the slack.
  const Vec2 lo = deformed_k.colwise().minCoeff().transpose(), hi = deformed_k.colwise().maxCoeff().transpose();
  const Vec2 extent_um = hi - lo;
  const int width = std::max(options.min_width_px, static_cast<int>(std::ceil((extent_um.x() + 2 * options.margin_um) / ps)));
  const int height = std::max(options.min_height_px, static_cast<int>(std::ceil((extent_um.y() + 2 * options.margin_um) / ps)));
  if (static_cast<double>(width) * height > 4e8) throw Error(fmt::format("a {} x {} px phantom is too large", width, height));
  const Vec2 slack(width * ps - 2 * options.margin_um - extent_um.x(), height * ps - 2 * options.margin_um - extent_um.y());
  // Canvas top-left in the atlas frame (y up, so the top is the largest y).
  const Vec2 top_left(lo.x() - options.margin_um - translate_u * slack.x(), hi.y() + options.margin_um + translate_v * slack.y());
  // Express the placement as the affine map's translation, with a canvas centred on the
  // undeformed atlas, so that the pixel map depends on the canvas size only.
  const Vec2 canvas_top_left(centre.x() - 0.5 * width * ps, centre.y() + 0.5 * height * ps);
  const Vec2 shift = canvas_top_left - top_left;
  truth.affine.offset += shift;
  truth.m0_deformed_um = apply_affine(truth.affine, truth.m0_warped_um);
  truth.pixel_map = viz::PixelMap::uniform(ps, canvas_top_left);
  // Level-k positions in pixels, in place (fresh memory is costly).
  Positions pixels_k = std::move(deformed_k);
  for (Eigen::Index i = 0; i < pixels_k.rows(); ++i) {
    const Vec2 deformed = pixels_k.row(i).transpose() + shift;
    pixels_k.row(i) = truth.pixel_map(deformed).transpose();
  }
  const cv::Size size(width, height);

  if (times) times->anatomy_s = seconds_since(clock);

  // --- Label image and tissue mask; torn or missing parts are marked kRemoved in the
  // mask until the cells are placed.
  clock = std::clock();
  for (Eigen::Index i = 0; i < deformed_raster.rows(); ++i) deformed_raster.row(i) += shift.transpose();
  phantom.labels = viz::rasterize_regions(hierarchy_.level(raster_level),
                                          viz::to_pixels(deformed_raster, truth.pixel_map), region_ids_, size);
  const auto hole = std::find(facts_.region_is_hole.begin(), facts_.region_is_hole.end(), 1);
  // The generator makes at most one region (VS) a hole; 0 stands for none, as no label is 0 inside.
  const auto hole_label =
      static_cast<std::uint16_t>(hole == facts_.region_is_hole.end() ? 0 : 1 + (hole - facts_.region_is_hole.begin()));
  phantom.mask = cv::Mat(size, CV_8U);
  for (int y = 0; y < height; ++y) {
    const auto* l = phantom.labels.ptr<std::uint16_t>(y);
    auto* m = phantom.mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < width; ++x) m[x] = l[x] != 0 && l[x] != hole_label ? kTissue : 0;
  }
  const Vec2 brain_centre_px = truth.pixel_map(0.5 * (lo + hi) + shift);
  const double brain_length_px = extent_um.maxCoeff() / ps;
  const Artefacts& art = truth.artefacts;
  if (art.missing_piece || art.bad) {
    Rng rng(stream_seed(options.seed, kMissingStream));
    const double angle = rng.uniform(0, 2 * kPi);
    if (art.bad) {
      // About half the brain: a cut through near the centre.
      const Vec2 inward(std::cos(angle), std::sin(angle));
      const Vec2 through = brain_centre_px + rng.uniform(-0.08, 0.08) * brain_length_px * inward;
      cut_piece(phantom.mask, rng, through - inward, inward, 1.0, brain_length_px);
    } else {
      const Vec2 edge = boundary_point(phantom.labels, brain_centre_px, angle);
      const Vec2 inward = (brain_centre_px - edge).normalized();
      cut_piece(phantom.mask, rng, edge, inward, rng.uniform(0.04, 0.09) * brain_length_px, brain_length_px);
    }
  }
  if (art.tear) {
    Rng rng(stream_seed(options.seed, kTearStream));
    const Vec2 edge = boundary_point(phantom.labels, brain_centre_px, rng.uniform(0, 2 * kPi));
    tear(phantom.mask, rng, edge, (brain_centre_px - edge).normalized(), brain_length_px);
  }
  if (times) times->labels_s = seconds_since(clock);

  // --- Cells on a jittered grid with a minimum distance (Poisson-disc-like), one site per
  // 1/density; each site's randomness comes from its own hash, so cells do not move when
  // anything else changes.
  clock = std::clock();
  truth.gene = make_gene(options.gene_seed, facts_);
  Rng stain_rng(stream_seed(options.seed, kStainStream));
  const double tissue_od = kTissueOdRange[0] * std::pow(kTissueOdRange[1] / kTissueOdRange[0], stain_rng.uniform());
  truth.stain_strength = tissue_od / kMedianTissueOd;
  const double stain_hue = std::clamp(stain_rng.normal(0, kStainHueSd), kStainHueRange[0], kStainHueRange[1]);
  const double edge_fade = stain_rng.uniform(kEdgeFadeRange[0], kEdgeFadeRange[1]);
  const double edge_width_um = stain_rng.uniform(kEdgeWidthUmRange[0], kEdgeWidthUmRange[1]);
  const double spacing = std::sqrt(1e6 / options.cell_density_per_mm2) / ps;  // px
  const double min_distance2 = (0.6 * spacing) * (0.6 * spacing);
  const Vec2 px_lo = pixels_k.colwise().minCoeff().transpose(), px_hi = pixels_k.colwise().maxCoeff().transpose();
  const int columns = static_cast<int>((px_hi.x() - px_lo.x()) / spacing) + 1;
  const int rows = static_cast<int>((px_hi.y() - px_lo.y()) / spacing) + 1;
  const std::uint64_t cell_seed = stream_seed(options.seed, kCellStream);
  const std::uint64_t expression_seed = stream_seed(options.seed ^ mix64(options.gene_seed), kExpressionStream);
  auto site_key = [cell_seed](std::uint64_t site) { return mix64(cell_seed ^ mix64(site)); };
  // Site i of grid row j lies in grid cell [i, i + 1) x [j, j + 1) (spacing units from
  // px_lo); entries 0 and columns + 1 of a row are empty sentinels.
  std::vector<Vec2> sites(static_cast<std::size_t>(rows) * columns);
  std::vector<Vec2> previous_row(columns + 2, Vec2::Constant(-1e9)), current_row(columns + 2, Vec2::Constant(-1e9));
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < columns; ++i) {
      const std::uint64_t site = static_cast<std::uint64_t>(j) * columns + i;
      KeyedDraws draws(site_key(site));
      Vec2 p;
      for (int attempt = 0; attempt < 4; ++attempt) {
        p = px_lo + spacing * Vec2(i + draws.uniform(), j + draws.uniform());
        const bool crowded = (p - current_row[i]).squaredNorm() < min_distance2 ||
                             (p - previous_row[i]).squaredNorm() < min_distance2 ||
                             (p - previous_row[i + 1]).squaredNorm() < min_distance2 ||
                             (p - previous_row[i + 2]).squaredNorm() < min_distance2;
        if (!crowded) break;
      }
      current_row[i + 1] = sites[site] = p;
    }
    std::swap(previous_row, current_row);
    for (Vec2& v : current_row) v = Vec2::Constant(-1e9);
  }
  // The quad of each site: the lowest-numbered level-k quad containing it (the rule of
  // subdiv::QuadLocator), found quad by quad among the few sites of the grid cells its
  // bounding box overlaps; a point outside the box is outside the quad.
  std::vector<int> site_quad(sites.size(), -1);
  const double inverse_spacing = 1 / spacing, rounding = 1e-6;  // grid units
  auto grid_index = [&](double v, double origin, double slack, int count) {
    return std::clamp(static_cast<int>(std::floor((v - origin) * inverse_spacing + slack)), 0, count - 1);
  };
  for (int q = 0; q < level.num_quads(); ++q) {
    const std::array<Vec2, 4> corners = corners_of(level, pixels_k, q);
    const Vec2 qlo = corners[0].cwiseMin(corners[1]).cwiseMin(corners[2]).cwiseMin(corners[3]);
    const Vec2 qhi = corners[0].cwiseMax(corners[1]).cwiseMax(corners[2]).cwiseMax(corners[3]);
    const int i0 = grid_index(qlo.x(), px_lo.x(), -rounding, columns), i1 = grid_index(qhi.x(), px_lo.x(), rounding, columns);
    const int j0 = grid_index(qlo.y(), px_lo.y(), -rounding, rows), j1 = grid_index(qhi.y(), px_lo.y(), rounding, rows);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const std::size_t s = static_cast<std::size_t>(j) * columns + i;
        const Vec2& p = sites[s];
        if (site_quad[s] < 0 && p.x() >= qlo.x() && p.y() >= qlo.y() && p.x() <= qhi.x() && p.y() <= qhi.y() &&
            subdiv::quad_contains(corners, p))
          site_quad[s] = q;
      }
  }
  // Reserved, not filled: untouched reserved pages cost nothing.
  const auto located = std::count_if(site_quad.begin(), site_quad.end(), [](int q) { return q >= 0; });
  truth.cells.reserve(located);
  std::vector<Stamp> stamps;
  stamps.reserve(located + located / 4 + 1000);  // every cell, the dense layers' extra ones and some contamination
  truth.quad_counts.assign(level.num_quads(), {0, 0, 0, 0});
  // A cell at pixel p of quad q: its level from the gene, and its stamp (precipitate when
  // it expresses, else the faint tissue-coloured soma).
  // peak_fraction at the ends of a look's radius range (linear in between).
  struct Fractions {
    double at_min, at_max;
  };
  auto fractions_of = [](const CellLook& look) {
    return Fractions{peak_fraction(look.radius_um[0], kLevelPixelUm, kLevelSmoothingUm),
                     peak_fraction(look.radius_um[1], kLevelPixelUm, kLevelSmoothingUm)};
  };
  auto add_cell = [&](const Vec2& p, int q, const AnatomicalPoint& anatomy, std::uint64_t expression_key,
                      const CellLook& look, const Fractions& fractions) {
    const double p_express = propensity(truth.gene, anatomy, expression_key);
    KeyedDraws cell_rng(expression_key + 1);
    const double normal = cell_rng.normal();
    const double responsive = marks_layer(truth.gene, anatomy.layer) ? 0.0 : cell_rng.uniform();
    const ExpressionLevel lvl = expression_level(truth.gene, p_express, normal, responsive);
    truth.cells.push_back({p, lvl, q});
    const int level_index = static_cast<int>(lvl);
    ++truth.quad_counts[q][3 - level_index];  // {high, medium, low, none}
    const double radius_um = cell_rng.uniform(look.radius_um[0], look.radius_um[1]);
    const double radius = radius_um / ps;
    if (lvl != ExpressionLevel::kNone) {
      const double lo = kLevelOd[level_index][0], hi = kLevelOd[level_index][1];
      const double u = cell_rng.uniform();
      const double shown = lvl == ExpressionLevel::kHigh ? lo * std::pow(hi / lo, u) : lo + u * (hi - lo);
      const double t = (radius_um - look.radius_um[0]) / (look.radius_um[1] - look.radius_um[0]);
      const double od = shown / (fractions.at_min + t * (fractions.at_max - fractions.at_min));
      stamps.push_back({p, radius, od, Stamp::Shape::kCell, Stamp::Absorber::kStain});
    } else {
      const double od = look.faint_median_od * std::exp(kFaintSpread * cell_rng.normal());
      stamps.push_back({p, radius, od, Stamp::Shape::kCell, Stamp::Absorber::kTissue});
    }
  };
  auto removed = [&](const Vec2& p) {
    const int px = static_cast<int>(std::floor(p.x())), py = static_cast<int>(std::floor(p.y()));
    return px < 0 || py < 0 || px >= width || py >= height || phantom.mask.at<std::uint8_t>(py, px) == kRemoved;
  };
  auto anatomy_of = [&](const Vec2& p, int q) {
    AnatomicalPoint anatomy;
    const Vec2 uv = subdiv::bilinear_coordinates(corners_of(level, pixels_k, q), p);
    anatomy.atlas_um = subdiv::bilinear_point(corners_of(level, rest_positions_, q), uv);
    anatomy.region_index = quad_region_[q];
    if (anatomy.region_index == facts_.cortex_region) anatomy.cortical_depth_um = cortical_depth(anatomy.atlas_um);
    anatomy.layer = layer_at(anatomy.atlas_um, anatomy.region_index);
    return anatomy;
  };
  const Fractions ordinary_fractions = fractions_of(kOrdinaryCell);
  for (std::size_t site = 0; site < sites.size(); ++site) {
    const int q = site_quad[site];
    if (q < 0) continue;
    const int region = quad_region_[q];
    if (unit_double(mix64(site_key(site) ^ 0x64656e73)) >= region_density_[region]) continue;
    const Vec2& p = sites[site];
    if (removed(p)) continue;
    const AnatomicalPoint anatomy = anatomy_of(p, q);
    if (anatomy.layer != DenseLayer::kNone) continue;  // the layer's own sites replace it
    add_cell(p, q, anatomy, mix64(expression_seed ^ mix64(site)), kOrdinaryCell, ordinary_fractions);
  }
  // Dense layers: a jittered grid of their own density over the quads that may hold them,
  // each site claimed by the lowest-numbered quad containing it.
  for (int l = 0; l < kDenseLayers; ++l) {
    if (!facts_.layer_present[l]) continue;
    const DenseLayer layer = static_cast<DenseLayer>(l);
    const LayerLook& look = kLayerLooks[l];
    const Fractions fractions = fractions_of(look.cell);
    const double layer_spacing = std::sqrt(1e6 / look.density_per_mm2) / ps;
    const int layer_columns = static_cast<int>((px_hi.x() - px_lo.x()) / layer_spacing) + 1;
    const int layer_rows = static_cast<int>((px_hi.y() - px_lo.y()) / layer_spacing) + 1;
    const std::uint64_t layer_seed = stream_seed(options.seed, kLayerCellStream) ^ mix64(static_cast<std::uint64_t>(l) + 1);
    std::vector<std::uint8_t> claimed(static_cast<std::size_t>(layer_columns) * layer_rows, 0);
    auto index_along = [&](double v, double origin, int count) {
      return std::clamp(static_cast<int>(std::floor((v - origin) / layer_spacing)), 0, count - 1);
    };
    for (int q = 0; q < level.num_quads(); ++q) {
      if (!quad_may_hold(corners_of(level, rest_positions_, q), quad_region_[q], layer)) continue;
      const std::array<Vec2, 4> corners = corners_of(level, pixels_k, q);
      const Vec2 qlo = corners[0].cwiseMin(corners[1]).cwiseMin(corners[2]).cwiseMin(corners[3]);
      const Vec2 qhi = corners[0].cwiseMax(corners[1]).cwiseMax(corners[2]).cwiseMax(corners[3]);
      for (int j = index_along(qlo.y(), px_lo.y(), layer_rows); j <= index_along(qhi.y(), px_lo.y(), layer_rows); ++j)
        for (int i = index_along(qlo.x(), px_lo.x(), layer_columns); i <= index_along(qhi.x(), px_lo.x(), layer_columns);
             ++i) {
          const std::size_t site = static_cast<std::size_t>(j) * layer_columns + i;
          if (claimed[site]) continue;
          // Jittered within the middle half of its grid cell: packed, rarely on top of each other.
          KeyedDraws draws(mix64(layer_seed ^ mix64(site)));
          const Vec2 p = px_lo + layer_spacing * Vec2(i + 0.25 + 0.5 * draws.uniform(), j + 0.25 + 0.5 * draws.uniform());
          if (!subdiv::quad_contains(corners, p)) continue;
          claimed[site] = 1;
          if (removed(p)) continue;
          const AnatomicalPoint anatomy = anatomy_of(p, q);
          if (anatomy.layer != layer) continue;
          add_cell(p, q, anatomy, mix64(expression_seed ^ mix64(layer_seed ^ site)), look.cell, fractions);
        }
    }
  }
  if (art.missing_piece || art.bad || art.tear) cv::threshold(phantom.mask, phantom.mask, kTissue - 1, kTissue, cv::THRESH_BINARY);
  truth.tissue_area_um2 = cv::countNonZero(phantom.mask) * ps * ps;
  if (times) times->cells_s = seconds_since(clock);

  // --- Photograph.
  clock = std::clock();
  if (art.stains || art.bad) {
    Rng rng(stream_seed(options.seed, kContaminationStream));
    add_contamination(stamps, rng, art.bad, ps, size);
  }
  TissueLook look;
  look.tone.assign(region_ids_.size() + 1, 0);
  look.grain.assign(region_ids_.size() + 1, 0);
  for (std::size_t r = 0; r < region_ids_.size(); ++r) {
    look.tone[r + 1] = static_cast<float>(region_tone_[r]);
    look.grain[r + 1] = static_cast<float>(region_grain_[r]);
  }
  if (options.anatomy_contrast && !(*options.anatomy_contrast >= 0))
    throw Error(fmt::format("anatomy contrast {} must be at least 0", *options.anatomy_contrast));
  // Anatomy is drawn when asked for: with the CCF's structures (a contrast drawn per
  // slide) or an explicit contrast; the default phantoms stay those the image analysis is
  // measured on (docs/image_analysis.md).
  truth.anatomy_contrast = options.anatomy_contrast.value_or(
      structures_ ? Rng(stream_seed(options.seed, kTintStream)).uniform(0, kAnatomyContrastMax) : 0.0);
  truth.anatomy_structures = structures_.has_value();
  if (truth.anatomy_contrast > 0)
    look.anatomy = anatomy_tone(truth, phantom.labels, stream_seed(options.seed, kTintStream) ^ 0x616e61);
  ComposeOptions compose_options;
  compose_options.texture_seed = stream_seed(options.seed, kTextureStream);
  compose_options.tissue_od = tissue_od;
  compose_options.stain_colour = stain_colour(stain_hue);
  compose_options.edge_fade = edge_fade;
  compose_options.edge_width_px = edge_width_um / ps;
  compose_options.uneven_illumination = art.illumination;
  compose_options.illumination_seed = stream_seed(options.seed, kIlluminationStream);
  phantom.image = compose(phantom.labels, phantom.mask, look, stamps, compose_options);
  if (art.bubbles) {
    Rng rng(stream_seed(options.seed, kBubbleStream));
    add_bubbles(phantom.image, rng, ps);
  }
  if (art.dust || art.bad) {
    Rng rng(stream_seed(options.seed, kDustStream));
    add_dust(phantom.image, rng, ps);
  }
  if (times) times->drawing_s = seconds_since(clock);
  return phantom;
}

// ---------------------------------------------------------------------------------------
// Crops

Phantom crop_phantom(const Phantom& phantom, cv::Rect rect) {
  const cv::Rect whole(0, 0, phantom.image.cols, phantom.image.rows);
  if (rect.area() <= 0 || (rect & whole) != rect)
    throw Error(fmt::format("crop {}x{} at ({}, {}) is not inside the {}x{} phantom", rect.width, rect.height, rect.x,
                            rect.y, whole.width, whole.height));
  Phantom out;
  out.image = phantom.image(rect).clone();
  out.labels = phantom.labels(rect).clone();
  out.mask = phantom.mask(rect).clone();
  out.truth = phantom.truth;
  PhantomTruth& t = out.truth;
  const Vec2 origin(rect.x, rect.y);
  t.pixel_map.offset -= origin;
  t.cells.clear();
  t.quad_counts.assign(phantom.truth.quad_counts.size(), {0, 0, 0, 0});
  for (const Cell& c : phantom.truth.cells) {
    const Vec2 p = c.pixel - origin;
    if (p.x() < 0 || p.y() < 0 || p.x() >= rect.width || p.y() >= rect.height) continue;
    t.cells.push_back({p, c.level, c.quad});
    ++t.quad_counts[c.quad][3 - static_cast<int>(c.level)];
  }
  t.tissue_area_um2 = cv::countNonZero(out.mask) * t.pixel_size_um * t.pixel_size_um;
  return out;
}

cv::Rect region_crop_rect(const Phantom& phantom, const std::string& acronym, cv::Size size) {
  const auto& names = phantom.truth.region_acronyms;
  const auto it = std::find(names.begin(), names.end(), acronym);
  if (it == names.end()) throw Error(fmt::format("no region '{}' in atlas '{}'", acronym, phantom.truth.atlas_name));
  const cv::Mat region = phantom.labels == static_cast<std::uint16_t>(1 + (it - names.begin()));
  const cv::Moments m = cv::moments(region, true);
  if (m.m00 <= 0) throw Error(fmt::format("region '{}' is not in the phantom's image", acronym));
  if (size.width > phantom.image.cols || size.height > phantom.image.rows || size.width <= 0 || size.height <= 0)
    throw Error(fmt::format("a {}x{} crop does not fit the {}x{} phantom", size.width, size.height, phantom.image.cols,
                            phantom.image.rows));
  const int x = std::clamp(static_cast<int>(std::lround(m.m10 / m.m00 - 0.5 * size.width)), 0, phantom.image.cols - size.width);
  const int y = std::clamp(static_cast<int>(std::lround(m.m01 / m.m00 - 0.5 * size.height)), 0, phantom.image.rows - size.height);
  return {x, y, size.width, size.height};
}

// ---------------------------------------------------------------------------------------
// Output

nlohmann::json truth_to_json(const Phantom& phantom, const std::string& image_file) {
  const PhantomTruth& t = phantom.truth;
  nlohmann::json j;
  j["format"] = "geneatlas-phantom-truth";
  j["version"] = 1;
  j["section"] = t.section;
  j["atlas"] = t.atlas_name;
  j["seed"] = t.seed;
  j["gene_seed"] = t.gene_seed;
  j["image"] = {{"file", image_file}, {"width", phantom.image.cols}, {"height", phantom.image.rows},
                {"pixel_size_um", t.pixel_size_um}, {"channels", "RGB, 8 bits (cv::imread gives BGR)"}};
  j["pixel_map"] = {{"linear", matrix_json(t.pixel_map.linear)},
                    {"offset", {t.pixel_map.offset.x(), t.pixel_map.offset.y()}},
                    {"convention", "pixel = linear * atlas_um + offset; atlas µm x posterior, y dorsal; pixel x right, "
                                   "y down; pixel (i, j) covers [i, i+1) x [j, j+1)"}};
  j["affine"] = {{"linear", matrix_json(t.affine.linear)},
                 {"offset", {t.affine.offset.x(), t.affine.offset.y()}},
                 {"rotation_deg", t.affine.rotation_deg},
                 {"scale", {t.affine.scale.x(), t.affine.scale.y()}},
                 {"convention", "m0_deformed_um = linear * m0_warped_um + offset (atlas frame, µm)"}};
  nlohmann::json modes = nlohmann::json::array();
  for (const WarpMode& m : t.warp.modes)
    modes.push_back({{"amplitude_um", {m.amplitude.x(), m.amplitude.y()}},
                     {"wave_vector_per_um", {m.wave_vector.x(), m.wave_vector.y()}},
                     {"phase", m.phase}});
  j["warp"] = {{"modes", modes}, {"max_displacement_um", t.warp.max_displacement()},
               {"convention", "m0_warped_um = m0 + sum amplitude * sin(wave_vector . m0 + phase)"}};
  Positions m0_px = viz::to_pixels(t.m0_deformed_um, t.pixel_map);
  j["m0"] = {{"warped_um", positions_json(t.m0_warped_um)},
             {"deformed_um", positions_json(t.m0_deformed_um)},
             {"deformed_px", positions_json(m0_px)}};
  j["mask"] = {{"tissue_area_um2", t.tissue_area_um2}, {"raster_level", t.raster_level},
               {"convention", fmt::format("tissue = pixels whose centre is in the level-{} deformed atlas "
                                          "(viz::rasterize_regions), outside holes (VS) and outside torn or "
                                          "missing parts", t.raster_level)}};
  nlohmann::json regions = nlohmann::json::array();
  for (std::size_t r = 0; r < t.region_acronyms.size(); ++r)
    regions.push_back({{"label", r + 1}, {"id", t.region_ids[r]}, {"acronym", t.region_acronyms[r]}});
  j["regions"] = regions;
  j["gene"] = to_json(t.gene, t.region_acronyms);
  j["artefacts"] = {{"list", t.artefacts.to_string()},
                    {"illumination", t.artefacts.illumination}, {"dust", t.artefacts.dust || t.artefacts.bad},
                    {"stains", t.artefacts.stains}, {"bubbles", t.artefacts.bubbles}, {"tear", t.artefacts.tear},
                    {"missing_piece", t.artefacts.missing_piece}, {"bad", t.artefacts.bad}};
  j["bad"] = t.artefacts.bad;
  j["stain_strength"] = t.stain_strength;
  j["anatomy_contrast"] = t.anatomy_contrast;
  j["anatomy_structures"] = t.anatomy_structures;
  j["levels"] = {{"none", 0}, {"low", 1}, {"medium", 2}, {"high", 3}};
  nlohmann::json xs = nlohmann::json::array(), ys = nlohmann::json::array(), levels = nlohmann::json::array(),
                 quads = nlohmann::json::array();
  for (const Cell& c : t.cells) {
    xs.push_back(round_to(c.pixel.x(), 0.01));
    ys.push_back(round_to(c.pixel.y(), 0.01));
    levels.push_back(static_cast<int>(c.level));
    quads.push_back(c.quad);
  }
  j["cells"] = {{"count", t.cells.size()}, {"x", xs}, {"y", ys}, {"level", levels}, {"quad", quads}};
  nlohmann::json count_quads = nlohmann::json::array(), counts = nlohmann::json::array();
  std::array<long, 4> total{0, 0, 0, 0};
  for (std::size_t q = 0; q < t.quad_counts.size(); ++q) {
    const auto& c = t.quad_counts[q];
    if (c[0] + c[1] + c[2] + c[3] == 0) continue;
    count_quads.push_back(q);
    counts.push_back(c);
    for (int i = 0; i < 4; ++i) total[i] += c[i];
  }
  j["quad_counts"] = {{"level", t.count_level}, {"num_quads", t.quad_counts.size()},
                      {"order", {"high", "medium", "low", "none"}}, {"quads", count_quads}, {"counts", counts},
                      {"total", total}, {"note", "only quads with at least one cell are listed"}};
  return j;
}

void write_phantom(const Phantom& phantom, const std::filesystem::path& image_file,
                   const std::filesystem::path& truth_file, const std::optional<std::filesystem::path>& mask_file) {
  if (!cv::imwrite(image_file.string(), phantom.image))
    throw Error(fmt::format("cannot write image '{}'", image_file.string()));
  if (mask_file && !cv::imwrite(mask_file->string(), phantom.mask))
    throw Error(fmt::format("cannot write mask '{}'", mask_file->string()));
  std::ofstream out(truth_file);
  if (!out) throw Error(fmt::format("cannot write truth '{}'", truth_file.string()));
  out << truth_to_json(phantom, image_file.filename().string()).dump() << '\n';
  if (!out) throw Error(fmt::format("error writing truth '{}'", truth_file.string()));
}

std::filesystem::path write_library(const PhantomGenerator& generator, PhantomOptions base,
                                    const LibraryOptions& library, const std::filesystem::path& directory) {
  if (library.genes < 1) throw Error(fmt::format("a library needs at least one gene, not {}", library.genes));
  std::filesystem::create_directories(directory);
  const std::filesystem::path manifest_path = directory / "manifest.csv";
  std::ofstream manifest(manifest_path);
  if (!manifest) throw Error(fmt::format("cannot write '{}'", manifest_path.string()));
  manifest << "file,gene,section,truth,gene_seed,seed\n";
  for (int g = 0; g < library.genes; ++g) {
    PhantomOptions options = base;
    options.gene_seed = library.first_gene_seed + g;
    options.seed = library.first_seed + g;
    options.artefacts = library.artefacts ? Artefacts::parse(*library.artefacts, options.seed) : Artefacts::random(options.seed);
    const std::string gene = fmt::format("gene{:04d}", options.gene_seed);
    const std::string image = fmt::format("s{:02d}_{}{}", generator.atlas().section, gene, library.image_extension);
    const std::string truth = fmt::format("s{:02d}_{}.truth.json", generator.atlas().section, gene);
    write_phantom(generator.generate(options), directory / image, directory / truth);
    manifest << image << ',' << gene << ',' << generator.atlas().section << ',' << truth << ','
             << options.gene_seed << ',' << options.seed << '\n';
  }
  if (!manifest) throw Error(fmt::format("error writing '{}'", manifest_path.string()));
  return manifest_path;
}

}  // namespace geneatlas::phantom
