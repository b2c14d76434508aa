#include "geneatlas/server/section_views.h"

#include <algorithm>
#include <charconv>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "geneatlas/server/http_error.h"

namespace geneatlas::server {
namespace {

nlohmann::json flat_positions(const Positions& p) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    out.push_back(p(i, 0));
    out.push_back(p(i, 1));
  }
  return out;
}

}  // namespace

SectionView::SectionView(atlas::Atlas atlas, int max_level, int max_mesh_quads)
    : atlas_(std::move(atlas)), max_level_(max_level) {
  while (max_mesh_level_ < max_level_ &&
         static_cast<std::int64_t>(atlas_.mesh.num_quads()) << (2 * (max_mesh_level_ + 1)) <= max_mesh_quads)
    ++max_mesh_level_;
}

const subdiv::Hierarchy& SectionView::hierarchy() const {
  std::call_once(hierarchy_built_, [this] {
    hierarchy_ = std::make_unique<subdiv::Hierarchy>(atlas_.mesh, max_mesh_level_);
    curves_ = subdiv::extract_crease_curves(*hierarchy_);
  });
  return *hierarchy_;
}

void SectionView::check_level(int level) const {
  if (level < 0 || level > max_level_)
    throw bad_request(fmt::format("level {} is outside [0, {}]", level, max_level_));
}

void SectionView::check_mesh_level(int level) const {
  check_level(level);
  if (level > max_mesh_level_)
    throw bad_request(fmt::format("the level-{} mesh of section {} has {} quads; this server draws meshes up to level {}",
                                  level, atlas_.section, num_quads(level), max_mesh_level_));
}

int SectionView::num_quads(int level) const {
  check_level(level);
  return atlas_.mesh.num_quads() << (2 * level);
}

nlohmann::json SectionView::summary_json() const {
  const Positions& v = atlas_.mesh.vertices;
  return {{"section", atlas_.section},
          {"name", atlas_.name},
          {"plane", atlas_.plane == atlas::Plane::unknown ? nlohmann::json() : nlohmann::json(atlas::plane_name(atlas_.plane))},
          {"plane_index", atlas_.plane_index ? nlohmann::json(*atlas_.plane_index) : nlohmann::json()},
          {"units", atlas_.units},
          {"attribution", atlas_.attribution},
          {"num_regions", atlas_.regions.size()},
          {"num_vertices", atlas_.mesh.num_vertices()},
          {"num_quads", atlas_.mesh.num_quads()},
          {"max_level", max_level_},
          {"max_mesh_level", max_mesh_level_},
          {"bounds", {v.col(0).minCoeff(), v.col(1).minCoeff(), v.col(0).maxCoeff(), v.col(1).maxCoeff()}}};
}

nlohmann::json SectionView::regions_json() const {
  std::map<int, int> quads_per_region;
  for (int r : atlas_.mesh.quad_regions) ++quads_per_region[r];
  nlohmann::json out = nlohmann::json::array();
  for (const atlas::Region& r : atlas_.regions) {
    nlohmann::json covers = nlohmann::json::array();
    for (const auto& s : r.covers) covers.push_back({{"id", s.id}, {"acronym", s.acronym}, {"name", s.name}});
    out.push_back({{"id", r.id},
                   {"name", r.name},
                   {"acronym", r.acronym},
                   {"color", r.color},
                   {"ontology_id", r.ontology_id ? nlohmann::json(*r.ontology_id) : nlohmann::json()},
                   {"covers", covers},
                   {"num_quads", quads_per_region[r.id]}});
  }
  return out;
}

std::shared_ptr<const std::string> SectionView::mesh_json(int level) const {
  check_mesh_level(level);
  {
    std::lock_guard lock(cache_mutex_);
    if (auto it = mesh_cache_.find(level); it != mesh_cache_.end()) return it->second;
  }
  const subdiv::Hierarchy& h = hierarchy();
  const subdiv::Level& lv = h.level(level);
  const Positions positions = h.positions(atlas_.mesh.vertices, level);
  nlohmann::json quads = nlohmann::json::array();
  for (const mesh::Quad& q : lv.quads)
    for (int corner : q) quads.push_back(corner);
  nlohmann::json curves = nlohmann::json::array();
  for (const subdiv::CurvePolyline& c : subdiv::crease_polylines(h, curves_, positions, level))
    curves.push_back({{"points", flat_positions(c.points)},
                      {"closed", c.closed},
                      {"left_region", c.left_region},
                      {"right_region", c.right_region}});
  const nlohmann::json json = {{"section", atlas_.section},
                               {"level", level},
                               {"vertices", flat_positions(positions)},
                               {"quads", quads},
                               {"quad_regions", lv.quad_regions},
                               {"curves", curves},
                               {"crease_vertices", atlas_.mesh.crease_vertices},
                               {"control_points", flat_positions(atlas_.mesh.vertices)}};
  auto text = std::make_shared<const std::string>(json.dump());
  std::lock_guard lock(cache_mutex_);
  return mesh_cache_.emplace(level, text).first->second;
}

std::shared_ptr<const std::string> SectionView::curve_stencils_json(int level) const {
  check_mesh_level(level);
  {
    std::lock_guard lock(cache_mutex_);
    if (auto it = stencil_cache_.find(level); it != stencil_cache_.end()) return it->second;
  }
  const subdiv::Hierarchy& h = hierarchy();
  const SparseMatrix s = h.subdivision_matrix(level);
  nlohmann::json curves = nlohmann::json::array();
  for (const subdiv::CreaseCurve& curve : curves_) {
    std::vector<int> offsets{0}, columns;
    std::vector<double> weights;
    for (int v : subdiv::curve_vertex_ids(h, curve, level)) {
      for (SparseMatrix::InnerIterator it(s, v); it; ++it) {
        columns.push_back(static_cast<int>(it.col()));
        weights.push_back(it.value());
      }
      offsets.push_back(static_cast<int>(columns.size()));
    }
    curves.push_back({{"closed", curve.closed},
                      {"left_region", curve.left_region},
                      {"right_region", curve.right_region},
                      {"offsets", offsets},
                      {"columns", columns},
                      {"weights", weights}});
  }
  const nlohmann::json json = {{"section", atlas_.section},
                               {"level", level},
                               {"num_control_points", atlas_.mesh.num_vertices()},
                               {"curves", curves}};
  auto text = std::make_shared<const std::string>(json.dump());
  std::lock_guard lock(cache_mutex_);
  return stencil_cache_.emplace(level, text).first->second;
}

std::vector<subdiv::CurvePolyline> SectionView::curves_of(const Positions& level0, int level) const {
  check_mesh_level(level);
  const subdiv::Hierarchy& h = hierarchy();
  return subdiv::crease_polylines(h, curves_, h.positions(level0, level), level);
}

std::vector<std::array<Vec2, 4>> SectionView::quads_of(const Positions& level0, int level) const {
  check_mesh_level(level);
  const subdiv::Hierarchy& h = hierarchy();
  const Positions positions = h.positions(level0, level);
  std::vector<std::array<Vec2, 4>> quads;
  for (int q = 0; q < h.level(level).num_quads(); ++q) quads.push_back(h.quad_corners(positions, level, q));
  return quads;
}

SectionViews::SectionViews(std::vector<atlas::Atlas> atlases, int max_level, int max_mesh_quads) {
  for (atlas::Atlas& a : atlases) views_.push_back(std::make_unique<SectionView>(std::move(a), max_level, max_mesh_quads));
}

const SectionView& SectionViews::at(int section) const {
  for (const auto& v : views_)
    if (v->atlas().section == section) return *v;
  std::vector<int> numbers;
  for (const auto& v : views_) numbers.push_back(v->atlas().section);
  throw not_found(fmt::format("unknown section {}; the sections are {}", section, fmt::join(numbers, ", ")));
}

const SectionView& SectionViews::at(const std::string& section_text) const {
  int section = 0;
  const char* end = section_text.data() + section_text.size();
  const auto [ptr, ec] = std::from_chars(section_text.data(), end, section);
  if (section_text.empty() || ec != std::errc() || ptr != end)
    throw bad_request(fmt::format("section \"{}\" is not an integer", section_text.substr(0, 40)));
  return at(section);
}

nlohmann::json SectionViews::list_json() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& v : views_) out.push_back(v->summary_json());
  return out;
}

}  // namespace geneatlas::server
