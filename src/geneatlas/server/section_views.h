#pragma once
// The atlas sections a server answers about, and their JSON views for the HTTP API
// (docs/http_api.md): section list, region table, the mesh at a level with its crease
// polylines, and the stencils that let the page move crease curves live.
//
// Coordinates in every view are atlas micrometres, x toward posterior, y toward dorsal
// (y up). Vertex and quad arrays are flat: vertices [x0, y0, x1, y1, ...], quads
// [a0, b0, c0, d0, a1, ...] counter-clockwise, in quad-tree order.
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::server {

// One section with its subdivision hierarchy, built on first use up to the finest level
// whose mesh has at most max_mesh_quads quads (so that a large atlas costs bounded memory).
class SectionView {
 public:
  SectionView(atlas::Atlas atlas, int max_level, int max_mesh_quads);

  const atlas::Atlas& atlas() const { return atlas_; }
  int max_level() const { return max_level_; }
  // The finest level that mesh_json and curve_stencils_json serve.
  int max_mesh_level() const { return max_mesh_level_; }

  // {"section", "name", "units", "attribution", "num_regions", "num_vertices", "num_quads",
  //  "max_level", "bounds": [min_x, min_y, max_x, max_y]}: level-0 figures.
  nlohmann::json summary_json() const;
  // [{"id", "name", "acronym", "color", "ontology_id", "covers": [...], "num_quads"}]
  nlohmann::json regions_json() const;
  // The level-k mesh: {"section", "level", "vertices", "quads", "quad_regions",
  // "curves": [{"points", "closed", "left_region", "right_region"}], "crease_vertices":
  // [ids], "control_points": level-0 vertices (flat)}. Throws HttpError 400 for a level
  // outside [0, max_mesh_level]. The JSON text is cached per level.
  std::shared_ptr<const std::string> mesh_json(int level) const;
  // For each crease curve, the level-k rows of the subdivision matrix at its points:
  // {"level", "num_control_points", "curves": [{"closed", "left_region", "right_region",
  // "offsets", "columns", "weights"}]}: point i of a curve is
  // sum_{t in offsets[i]..offsets[i+1]} weights[t] * control_point[columns[t]], for any
  // level-0 positions of this topology (the atlas's or a fitted image's).
  std::shared_ptr<const std::string> curve_stencils_json(int level) const;

  // Level-k quad count; throws HttpError 400 for a level outside [0, max_level].
  int num_quads(int level) const;

  // The crease polylines of the mesh whose level-0 vertices are `level0` (same topology as
  // the atlas, any frame: a fitted image's pixels too), at level k <= max_mesh_level.
  std::vector<subdiv::CurvePolyline> curves_of(const Positions& level0, int level) const;
  // The quad corners at level k of that mesh, for drawing.
  std::vector<std::array<Vec2, 4>> quads_of(const Positions& level0, int level) const;

 private:
  const subdiv::Hierarchy& hierarchy() const;
  void check_level(int level) const;
  void check_mesh_level(int level) const;

  atlas::Atlas atlas_;
  int max_level_;
  int max_mesh_level_ = 0;
  mutable std::once_flag hierarchy_built_;
  mutable std::unique_ptr<subdiv::Hierarchy> hierarchy_;
  mutable std::vector<subdiv::CreaseCurve> curves_;
  mutable std::mutex cache_mutex_;
  mutable std::map<int, std::shared_ptr<const std::string>> mesh_cache_, stencil_cache_;
};

// The sections of a server, by section number.
class SectionViews {
 public:
  SectionViews(std::vector<atlas::Atlas> atlases, int max_level, int max_mesh_quads);

  // Throws HttpError 404 naming the valid sections.
  const SectionView& at(int section) const;
  // Parses a section number from a URL or JSON value; HttpError 400 if not an integer,
  // 404 if unknown.
  const SectionView& at(const std::string& section_text) const;

  nlohmann::json list_json() const;
  const std::vector<std::unique_ptr<SectionView>>& all() const { return views_; }

 private:
  std::vector<std::unique_ptr<SectionView>> views_;
};

}  // namespace geneatlas::server
