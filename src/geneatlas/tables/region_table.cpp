#include "geneatlas/tables/region_table.h"

#include <map>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "geneatlas/core/error.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::tables {
namespace {

// The stored fit's level-0 vertices (pixels, y down), docs/fitting.md.
Positions fitted_vertices(const store::ImageRecord& image, int num_vertices) {
  const nlohmann::json* vertices = image.fit.is_object() && image.fit.contains("vertices") ? &image.fit["vertices"] : nullptr;
  if (!vertices || !vertices->is_array() || static_cast<int>(vertices->size()) != num_vertices)
    throw Error(fmt::format("image {} ({}): its stored fit has no vertices for the section's {} atlas vertices",
                            image.id, image.path, num_vertices));
  Positions p(num_vertices, 2);
  for (int v = 0; v < num_vertices; ++v) {
    const nlohmann::json& xy = (*vertices)[v];
    if (!xy.is_array() || xy.size() != 2 || !xy[0].is_number() || !xy[1].is_number())
      throw Error(fmt::format("image {} ({}): stored fit vertex {} is not [x, y]", image.id, image.path, v));
    p(v, 0) = xy[0].get<double>();
    p(v, 1) = xy[1].get<double>();
  }
  return p;
}

// Area in mm² of each fine quad of the fitted mesh. Pixels have y down, so a quad that is
// counter-clockwise in the atlas frame has negative signed area in pixels.
std::vector<double> fine_quad_areas_mm2(const subdiv::Hierarchy& hierarchy, const Positions& vertices,
                                        double pixel_size_um) {
  const int fine = hierarchy.max_level();
  const Positions positions = hierarchy.positions(vertices, fine);
  const double mm2_per_px2 = pixel_size_um * pixel_size_um * 1e-6;
  std::vector<double> areas(hierarchy.level(fine).num_quads());
  for (int q = 0; q < static_cast<int>(areas.size()); ++q) {
    const auto c = hierarchy.quad_corners(positions, fine, q);
    areas[q] = -signed_quad_area(c[0], c[1], c[2], c[3]) * mm2_per_px2;
  }
  return areas;
}

struct Totals {
  std::array<std::uint64_t, 4> cells{};
  double area_mm2 = 0;
  double level_sum = 0;  // of the level-`level` quads' average levels
  std::int64_t level_quads = 0;
};

void fill(TableRow& row, const Totals& t) {
  row.cells = t.cells;
  row.area_mm2 = t.area_mm2;
  const auto expressing = static_cast<double>(t.cells[0] + t.cells[1] + t.cells[2]);
  row.expressing_per_mm2 = t.area_mm2 > 0 ? expressing / t.area_mm2 : 0.0;
  row.average_level = t.level_quads > 0 ? t.level_sum / static_cast<double>(t.level_quads) : 0.0;
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '"') quoted += '"';
    quoted += c;
  }
  return quoted + '"';
}

}  // namespace

void for_each_row(const store::Database& db, const TableOptions& options,
                  const std::function<void(const TableRow&)>& row) {
  if (options.level < 0 || options.level > store::kFineLevel)
    throw Error(fmt::format("level {} is out of range: the average level is over level 0..{} quads", options.level,
                            store::kFineLevel));
  if (options.quads_level && (*options.quads_level < 0 || *options.quads_level > options.level))
    throw Error(fmt::format("quad level {} is out of range 0..{} (a quad's average level is over its level-{} quads)",
                            *options.quads_level, options.level, options.level));
  std::vector<store::SectionInfo> sections;
  if (options.section) sections.push_back(db.section(*options.section));  // throws naming the known ones
  else sections = db.sections();

  std::set<std::string> wanted;  // gene names as stored
  for (const std::string& name : options.genes) {
    const auto gene = db.find_gene(name);
    if (!gene) throw Error(fmt::format("{}: no gene '{}'", db.file().string(), name));
    wanted.insert(gene->name);
  }
  std::set<std::string> found;

  for (const store::SectionInfo& info : sections) {
    std::vector<store::ExpressionRef> refs = db.expressions(info.number, options.policy);
    if (!wanted.empty()) std::erase_if(refs, [&](const auto& r) { return !wanted.contains(r.gene_name); });
    if (refs.empty()) continue;
    if (options.level > info.fine_level)
      throw Error(fmt::format("level {}: section {} holds counts down to level {}", options.level, info.number,
                              info.fine_level));
    const atlas::Atlas atlas = db.section_atlas(info.number);
    const subdiv::Hierarchy hierarchy(atlas.mesh, info.fine_level);
    const std::vector<int>& level0_regions = atlas.mesh.quad_regions;
    const int level_shift = 2 * options.level;                 // level-J quad -> level-0 quad
    const int fine_shift = 2 * (info.fine_level - options.level);  // fine quad -> level-J quad

    for (const store::ExpressionRef& ref : refs) {
      found.insert(ref.gene_name);
      const store::ImageRecord image = db.image(ref.image_id);
      const std::vector<double> areas =
          fine_quad_areas_mm2(hierarchy, fitted_vertices(image, atlas.mesh.num_vertices()), image.pixel_size_um);
      const store::CountGrid grid = db.image_counts(ref.image_id, options.level);

      std::map<int, Totals> by_region;
      std::vector<Totals> by_quad;
      const int quad_shift = options.quads_level ? 2 * (options.level - *options.quads_level) : 0;
      if (options.quads_level) by_quad.resize(static_cast<std::size_t>(info.num_level0_quads) << (2 * *options.quads_level));
      for (std::size_t q = 0; q < grid.quads.size(); ++q) {
        const store::CellCounts& c = grid.quads[q];
        const double level = store::average_level(c);
        auto add = [&](Totals& t) {
          for (int l = 0; l < store::kNumLevels; ++l) t.cells[l] += c[l];
          t.level_sum += level;
          ++t.level_quads;
        };
        add(by_region[level0_regions[q >> level_shift]]);
        if (options.quads_level) add(by_quad[q >> quad_shift]);
      }
      for (std::size_t f = 0; f < areas.size(); ++f) {
        by_region[level0_regions[f >> (2 * info.fine_level)]].area_mm2 += areas[f];
        if (options.quads_level) by_quad[f >> (fine_shift + quad_shift)].area_mm2 += areas[f];
      }

      TableRow out;
      out.gene = ref.gene_name;
      out.section = info.number;
      out.image_id = image.id;
      out.image = image.path;
      out.status = store::status_name(image.status);
      out.fit_error = image.fit_error;
      for (const atlas::Region& region : atlas.regions) {
        const auto totals = by_region.find(region.id);
        if (totals == by_region.end()) continue;  // a region without quads in this section
        out.region_id = region.id;
        out.region = region.acronym.empty() ? region.name : region.acronym;
        out.region_name = region.name;
        fill(out, totals->second);
        row(out);
      }
      if (!options.quads_level) continue;
      out.quad_level = *options.quads_level;
      for (std::size_t q = 0; q < by_quad.size(); ++q) {
        const atlas::Region& region =
            atlas.regions[atlas.region_index(level0_regions[q >> (2 * *options.quads_level)])];
        out.region_id = region.id;
        out.region = region.acronym.empty() ? region.name : region.acronym;
        out.region_name = region.name;
        out.quad = static_cast<std::int64_t>(q);
        fill(out, by_quad[q]);
        row(out);
      }
      out.quad_level = -1;
      out.quad = -1;
    }
  }
  for (const std::string& name : wanted)
    if (!found.contains(name))
      throw Error(options.section
                      ? fmt::format("{}: gene {} has no usable image at section {}", db.file().string(), name, *options.section)
                      : fmt::format("{}: gene {} has no usable image", db.file().string(), name));
}

std::vector<TableRow> region_table(const store::Database& db, const TableOptions& options) {
  std::vector<TableRow> rows;
  for_each_row(db, options, [&](const TableRow& r) { rows.push_back(r); });
  return rows;
}

const std::vector<std::string>& column_names() {
  static const std::vector<std::string> names{
      "gene",       "section",         "region_id",       "region",         "region_name",
      "quad_level", "quad",            "high_cells",      "medium_cells",   "low_cells",
      "none_cells", "fitted_area_mm2", "expressing_cells_per_mm2", "average_level_0to3", "image_id",
      "image",      "status",          "fit_error_fraction"};
  return names;
}

std::string csv_header() { return fmt::format("{}", fmt::join(column_names(), ",")); }

std::string csv_row(const TableRow& r) {
  const std::string quad_level = r.quad_level < 0 ? "" : std::to_string(r.quad_level);
  const std::string quad = r.quad < 0 ? "" : std::to_string(r.quad);
  const std::string fit_error = r.fit_error ? fmt::format("{}", *r.fit_error) : "";
  return fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}", csv_field(r.gene), r.section, r.region_id,
                     csv_field(r.region), csv_field(r.region_name), quad_level, quad, r.cells[0], r.cells[1], r.cells[2],
                     r.cells[3], r.area_mm2, r.expressing_per_mm2, r.average_level, r.image_id, csv_field(r.image),
                     r.status, fit_error);
}

std::int64_t write_csv(const store::Database& db, const TableOptions& options, std::ostream& out) {
  out << csv_header() << '\n';
  std::int64_t rows = 0;
  for_each_row(db, options, [&](const TableRow& r) {
    out << csv_row(r) << '\n';
    ++rows;
  });
  return rows;
}

}  // namespace geneatlas::tables
