// The Python module `geneatlas` (docs/python.md): the database, its per-region tables and
// counts as numpy arrays, queries, the image analysis and the fit, and the atlas meshes.
// Only conversion lives here; the work is the libraries' (the CLI calls the same functions).
// Long calls release the GIL; a Database serialises its own calls (one SQLite connection).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/atlas/json_input.h"
#include "geneatlas/atlas/subdivided.h"
#include "geneatlas/core/error.h"
#include "geneatlas/fit/image_fit.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"
#include "geneatlas/image/report.h"
#include "geneatlas/query/packed_from_store.h"
#include "geneatlas/query/query_arguments.h"
#include "geneatlas/query/store_source.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "geneatlas/tables/region_table.h"

namespace py = pybind11;
using namespace geneatlas;

namespace {

py::object to_python(const nlohmann::json& json) {
  return py::module_::import("json").attr("loads")(json.dump());
}

nlohmann::json from_python(const py::object& object) {
  return parse_json(py::str(py::module_::import("json").attr("dumps")(object)).cast<std::string>(), "argument");
}

template <typename T>
py::array_t<T> matrix(std::size_t rows, std::size_t cols) {
  return py::array_t<T>({rows, cols});
}

py::array_t<double> positions_array(const Positions& p) {
  auto out = matrix<double>(p.rows(), 2);
  auto view = out.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    view(i, 0) = p(i, 0);
    view(i, 1) = p(i, 1);
  }
  return out;
}

Positions positions_from(const py::array_t<double, py::array::c_style | py::array::forcecast>& array,
                         const std::string& what) {
  if (array.ndim() != 2 || array.shape(1) != 2)
    throw Error(fmt::format("{}: expected an (n, 2) array of positions", what));
  Positions p(array.shape(0), 2);
  auto view = array.unchecked<2>();
  for (py::ssize_t i = 0; i < array.shape(0); ++i) {
    p(i, 0) = view(i, 0);
    p(i, 1) = view(i, 1);
  }
  return p;
}

template <std::size_t N>
py::array_t<std::int32_t> index_array(const std::vector<std::array<int, N>>& rows) {
  py::array_t<std::int32_t> out = matrix<std::int32_t>(rows.size(), N);
  auto view = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t j = 0; j < N; ++j) view(i, j) = rows[i][j];
  return out;
}

py::array_t<std::int32_t> int_array(const std::vector<int>& values) {
  py::array_t<std::int32_t> out(values.size());
  std::copy(values.begin(), values.end(), out.mutable_data());
  return out;
}

py::list regions_list(const std::vector<atlas::Region>& regions) {
  py::list out;
  for (const atlas::Region& r : regions) {
    py::dict d;
    d["id"] = r.id;
    d["name"] = r.name;
    d["acronym"] = r.acronym;
    d["color"] = r.color;
    d["ontology_id"] = r.ontology_id ? py::object(py::int_(*r.ontology_id)) : py::object(py::none());
    out.append(d);
  }
  return out;
}

// A name or a list of names (pybind11 does not read a str as a list of strings).
std::vector<std::string> names_from(const py::object& object, const char* what) {
  if (object.is_none()) return {};
  if (py::isinstance<py::str>(object)) return {object.cast<std::string>()};
  try {
    return object.cast<std::vector<std::string>>();
  } catch (const py::cast_error&) {
    throw Error(fmt::format("{}: give a name or a list of names", what));
  }
}

store::ImagePolicy image_policy(bool include_flagged) {
  return include_flagged ? store::ImagePolicy::allow_flagged : store::ImagePolicy::unflagged_only;
}

// numpy's structured array from named columns: numbers as arrays, strings as lists.
py::object structured_array(std::size_t rows, const std::vector<std::pair<std::string, py::object>>& columns) {
  py::module_ np = py::module_::import("numpy");
  py::list fields;
  for (const auto& [name, column] : columns) {
    if (py::isinstance<py::list>(column)) {
      std::size_t width = 1;
      for (const auto& item : column.cast<py::list>()) width = std::max(width, py::len(item));
      fields.append(py::make_tuple(name, "U" + std::to_string(width)));
    } else {
      fields.append(py::make_tuple(name, column.attr("dtype")));
    }
  }
  py::object out = np.attr("empty")(rows, py::arg("dtype") = fields);
  for (const auto& [name, column] : columns) out[py::str(name)] = column;
  return out;
}

// One expression database (store::Database), read-only, with a query store built on demand.
class PyDatabase {
 public:
  explicit PyDatabase(const std::string& file)
      : db_(std::make_shared<store::Database>(store::Database::open(file, store::OpenMode::read_only))) {}

  std::string file() const { return db_->file().string(); }

  // Runs `read(db)` without the GIL, one call at a time (one SQLite connection).
  template <typename Read>
  auto with_db(Read&& read) {
    py::gil_scoped_release release;
    std::lock_guard lock(mutex_);
    return read(*db_);
  }

  py::list sections() {
    const auto infos = with_db([](const store::Database& db) { return db.sections(); });
    py::list out;
    for (const auto& s : infos) {
      py::dict d;
      d["number"] = s.number;
      d["name"] = s.name;
      d["level0_quads"] = s.num_level0_quads;
      d["regions"] = s.num_regions;
      d["fine_level"] = s.fine_level;
      out.append(d);
    }
    return out;
  }

  py::list genes() {
    const auto infos = with_db([](const store::Database& db) { return db.genes(); });
    py::list out;
    for (const auto& g : infos) {
      py::dict d;
      d["id"] = g.id.value;
      d["name"] = g.name;
      d["aliases"] = g.aliases;
      out.append(d);
    }
    return out;
  }

  py::list images(const std::optional<std::string>& gene, std::optional<int> section) {
    const auto records = with_db([&](const store::Database& db) {
      std::optional<GeneId> gene_id;
      if (gene) {
        const auto info = db.find_gene(*gene);
        if (!info) throw Error(fmt::format("{}: no gene '{}'", db.file().string(), *gene));
        gene_id = info->id;
      }
      return db.images(gene_id, section);
    });
    py::list out;
    for (const auto& r : records) {
      py::dict d;
      d["id"] = r.id;
      d["path"] = r.path;
      d["gene"] = r.gene;
      d["section"] = r.section ? py::object(py::int_(*r.section)) : py::object(py::none());
      d["status"] = store::status_name(r.status);
      d["flags"] = r.flags;
      d["fit_error"] = r.fit_error ? py::object(py::float_(*r.fit_error)) : py::object(py::none());
      d["error"] = r.error;
      d["width"] = r.width;
      d["height"] = r.height;
      d["pixel_size_um"] = r.pixel_size_um;
      d["preferred"] = r.preferred;
      d["ingested_at"] = r.ingested_at;
      d["fit"] = to_python(r.fit);
      out.append(d);
    }
    return out;
  }

  atlas::Atlas section_atlas(int section) {
    return with_db([&](const store::Database& db) { return db.section_atlas(section); });
  }

  py::array_t<std::uint32_t> counts(const std::string& gene, int section, int level, bool include_flagged) {
    const store::CountGrid grid = with_db(
        [&](const store::Database& db) { return db.gene_counts(gene, section, level, image_policy(include_flagged)); });
    auto out = matrix<std::uint32_t>(grid.quads.size(), store::kNumLevels);
    std::uint32_t* data = out.mutable_data();
    for (const store::CellCounts& c : grid.quads) data = std::copy(c.begin(), c.end(), data);
    return out;
  }

  py::object table(std::optional<int> section, const py::object& genes, int level,
                   std::optional<int> quads, bool include_flagged) {
    tables::TableOptions options;
    options.section = section;
    options.genes = names_from(genes, "genes");
    options.level = level;
    options.quads_level = quads;
    options.policy = image_policy(include_flagged);
    const auto rows = with_db([&](const store::Database& db) { return tables::region_table(db, options); });
    const std::size_t n = rows.size();
    auto column = [&]<typename T>(auto value) {
      py::array_t<T> out(n);
      T* data = out.mutable_data();
      for (const auto& r : rows) *data++ = static_cast<T>(value(r));
      return py::object(out);
    };
    auto text = [&](auto value) {
      py::list out;
      for (const auto& r : rows) out.append(value(r));
      return py::object(out);
    };
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const std::vector<std::string>& names = tables::column_names();
    std::vector<py::object> values{
        text([](const auto& r) { return r.gene; }),
        column.operator()<std::int32_t>([](const auto& r) { return r.section; }),
        column.operator()<std::int32_t>([](const auto& r) { return r.region_id; }),
        text([](const auto& r) { return r.region; }),
        text([](const auto& r) { return r.region_name; }),
        column.operator()<std::int32_t>([](const auto& r) { return r.quad_level; }),
        column.operator()<std::int64_t>([](const auto& r) { return r.quad; }),
        column.operator()<std::uint64_t>([](const auto& r) { return r.cells[0]; }),
        column.operator()<std::uint64_t>([](const auto& r) { return r.cells[1]; }),
        column.operator()<std::uint64_t>([](const auto& r) { return r.cells[2]; }),
        column.operator()<std::uint64_t>([](const auto& r) { return r.cells[3]; }),
        column.operator()<double>([](const auto& r) { return r.area_mm2; }),
        column.operator()<double>([](const auto& r) { return r.expressing_per_mm2; }),
        column.operator()<double>([](const auto& r) { return r.average_level; }),
        column.operator()<std::int64_t>([](const auto& r) { return r.image_id; }),
        text([](const auto& r) { return r.image; }),
        text([](const auto& r) { return r.status; }),
        column.operator()<double>([&](const auto& r) { return r.fit_error.value_or(nan); }),
    };
    GENEATLAS_ASSERT(values.size() == names.size(), "a table column without a Python field");
    std::vector<std::pair<std::string, py::object>> columns;
    for (std::size_t i = 0; i < names.size(); ++i) columns.emplace_back(names[i], values[i]);
    return structured_array(n, columns);
  }

  py::list query(int section, const py::object& regions, const py::object& paint,
                 const py::object& target, const std::string& norm, int top, bool exhaustive, int level,
                 const std::optional<std::string>& packed) {
    query::QueryArguments args;
    args.section = section;
    args.regions = names_from(regions, "region");
    args.norm = norm;
    args.top = top;
    args.exhaustive = exhaustive;
    args.level = level;
    // A paint given as a dict is the paint file's JSON object (the HTTP API's parser reads both).
    if (py::isinstance<py::str>(paint)) args.paint = paint.cast<std::string>();
    else if (!paint.is_none()) args.paint_object = from_python(paint);
    if (py::isinstance<py::str>(target)) args.target = target.cast<std::string>();
    else args.target_object = from_python(target);

    const query::QueryResult result = with_db([&](const store::Database& db) {
      const query::Query q = query::make_query(args);
      return packed ? query::run_query(*query::open_packed_section(db, section, *packed), q)
                    : query::run_query(query_store(section), q);
    });
    py::list out;
    for (const query::Match& m : result.matches) {
      py::dict d;
      d["gene"] = m.gene;
      d["error"] = m.error;
      out.append(d);
    }
    return out;
  }

 private:
  // The query engine's store, rebuilt when the section changed since it was built (another
  // connection's writes), as the server does.
  const query::DatabaseStore& query_store(int section) {
    const std::int64_t changes = db_->section_changes(section);
    const auto seen = changes_seen_.find(section);
    if (!query_store_ || (seen != changes_seen_.end() && seen->second != changes)) {
      query_store_ = std::make_unique<query::DatabaseStore>(db_->file());
      changes_seen_.clear();
    }
    changes_seen_[section] = changes;
    return *query_store_;
  }

  std::shared_ptr<store::Database> db_;
  std::unique_ptr<query::DatabaseStore> query_store_;
  std::map<int, std::int64_t> changes_seen_;
  std::mutex mutex_;
};

py::dict level_mesh(const atlas::Atlas& a, int level) {
  atlas::Atlas m;
  {
    py::gil_scoped_release release;
    m = atlas::subdivided_atlas(a, level);
  }
  py::dict d;
  d["vertices"] = positions_array(m.mesh.vertices);
  d["quads"] = index_array(m.mesh.quads);
  d["quad_regions"] = int_array(m.mesh.quad_regions);
  d["crease_edges"] = index_array(m.mesh.crease_edges);
  return d;
}

py::array_t<double> level_positions(const atlas::Atlas& a, const py::array_t<double, py::array::c_style | py::array::forcecast>& vertices,
                                    int level) {
  const Positions p0 = positions_from(vertices, "vertices");
  if (p0.rows() != a.mesh.num_vertices())
    throw Error(fmt::format("vertices: {} positions for an atlas of {} vertices", p0.rows(), a.mesh.num_vertices()));
  if (level < 0) throw Error(fmt::format("level {} is negative", level));
  Positions out;
  {
    py::gil_scoped_release release;
    out = subdiv::Hierarchy(a.mesh, level).positions(p0, level);
  }
  return positions_array(out);
}

std::vector<atlas::Atlas> atlas_set(const std::optional<std::string>& path) {
  return atlas::atlas_set_or_default(path.value_or(""));
}

atlas::Atlas atlas_section(int section, const std::optional<std::string>& path) {
  for (atlas::Atlas& a : atlas_set(path))
    if (a.section == section) return std::move(a);
  throw Error(fmt::format("--section {}: no such section in the atlas set", section));
}

std::string section_text(const py::object& section) {
  if (py::isinstance<py::str>(section)) return section.cast<std::string>();
  if (py::isinstance<py::int_>(section)) return std::to_string(section.cast<int>());
  throw Error("section: give a section number or \"auto\"");
}

py::object fit_image(const std::string& image_path, const py::object& section, const std::optional<std::string>& atlas_path,
                     double pixel_size_um, double internal_weight) {
  const std::string section_name = section_text(section);
  image::check_pixel_size(pixel_size_um, "fit");
  nlohmann::json record;
  {
    py::gil_scoped_release release;
    const cv::Mat picture = image::load_image(image_path);
    image::AnalysisOptions analysis_options;
    analysis_options.pixel_size_um = pixel_size_um;
    analysis_options.find_internal_edges = internal_weight > 0;
    const image::ImageAnalysis analysis = image::analyze_image(picture, analysis_options);
    fit::FitOptions options;
    options.internal_weight = internal_weight;
    const std::vector<fit::Fitter> fitters = fit::section_fitters(atlas_set(atlas_path), section_name, options);
    record = fit::fit_analysed_image(fitters, analysis, image_path).record;
  }
  return to_python(record);
}

py::dict analyze(const std::string& image_path, double pixel_size_um, double density_per_mm2, bool internal_edges) {
  image::check_pixel_size(pixel_size_um, "analyze");
  // As the CLI's --density: 1e308 overflowed the none estimate.
  if (!(density_per_mm2 >= 0 && density_per_mm2 <= 100000))
    throw Error(fmt::format("density {} cells per mm² is outside [0, 100000]", density_per_mm2));
  image::AnalysisOptions options;
  options.pixel_size_um = pixel_size_um;
  options.cells.density_per_mm2 = density_per_mm2;
  options.find_internal_edges = internal_edges;
  image::ImageAnalysis analysis;
  nlohmann::json summary;
  {
    py::gil_scoped_release release;
    analysis = image::analyze_image(image::load_image(image_path), options);
    summary = image::summary_json(analysis, options);
  }
  const std::vector<image::Cell>& cells = analysis.cells.cells;
  const std::size_t n = cells.size();
  py::array_t<double> x(n), y(n);
  py::array_t<float> signal(n);
  py::array_t<bool> estimated(n);
  py::list level;
  for (std::size_t i = 0; i < n; ++i) {
    x.mutable_data()[i] = cells[i].position.x();
    y.mutable_data()[i] = cells[i].position.y();
    signal.mutable_data()[i] = cells[i].signal_od;
    estimated.mutable_data()[i] = cells[i].estimated;
    level.append(image::to_string(cells[i].level));
  }
  py::dict out;
  out["summary"] = to_python(summary);
  out["cells"] = structured_array(n, {{"x", x}, {"y", y}, {"level", level}, {"signal_od", signal}, {"estimated", estimated}});
  out["boundary"] = positions_array(analysis.boundary.points);
  out["normals"] = positions_array(analysis.boundary.normals);
  return out;
}

}  // namespace

PYBIND11_MODULE(geneatlas, m) {
  m.doc() = "geneatlas: the expression database, its tables and queries, image analysis, fits and atlases "
            "(docs/python.md)";
  py::register_exception<Error>(m, "Error", PyExc_RuntimeError);

  py::class_<atlas::Atlas>(m, "Atlas", "An atlas section: the coarse mesh M0 (µm, x posterior, y dorsal) and its regions")
      .def_readonly("section", &atlas::Atlas::section)
      .def_readonly("name", &atlas::Atlas::name)
      .def_property_readonly("vertices", [](const atlas::Atlas& a) { return positions_array(a.mesh.vertices); },
                             "(n, 2) float64: level-0 vertex positions, µm, y up")
      .def_property_readonly("quads", [](const atlas::Atlas& a) { return index_array(a.mesh.quads); },
                             "(m, 4) int32: vertex ids, counter-clockwise")
      .def_property_readonly("quad_regions", [](const atlas::Atlas& a) { return int_array(a.mesh.quad_regions); },
                             "(m,) int32: region id of each quad")
      .def_property_readonly("crease_edges", [](const atlas::Atlas& a) { return index_array(a.mesh.crease_edges); },
                             "(e, 2) int32: vertex pairs")
      .def_property_readonly("crease_vertices", [](const atlas::Atlas& a) { return int_array(a.mesh.crease_vertices); })
      .def_property_readonly("regions", [](const atlas::Atlas& a) { return regions_list(a.regions); },
                             "list of {id, name, acronym, color, ontology_id}")
      .def("mesh", &level_mesh, py::arg("level"),
           "The level-k mesh: {vertices (µm), quads (quad-tree order), quad_regions, crease_edges} as arrays")
      .def("positions", &level_positions, py::arg("vertices"), py::arg("level"),
           "Level-k positions of the mesh whose level-0 vertices are `vertices` (n, 2), e.g. a fit's "
           "(pixels), so that mesh(level)['quads'] index them");

  py::class_<PyDatabase>(m, "Database", "An expression database (geneatlas ingest), opened read-only")
      .def_property_readonly("file", &PyDatabase::file)
      .def("sections", &PyDatabase::sections, "list of {number, name, level0_quads, regions, fine_level}")
      .def("genes", &PyDatabase::genes, "list of {id, name, aliases}, by name")
      .def("images", &PyDatabase::images, py::arg("gene") = py::none(), py::arg("section") = py::none(),
           "list of every ingested image (also flagged and failed ones) with status, flags, fit")
      .def("atlas", &PyDatabase::section_atlas, py::arg("section"), "The section's atlas as stored")
      .def("counts", &PyDatabase::counts, py::arg("gene"), py::arg("section"), py::arg("level") = 5,
           py::arg("include_flagged") = false,
           "(quads, 4) uint32: the chosen image's cells per level-`level` quad (quad-tree order), columns "
           "high, medium, low, none")
      .def("table", &PyDatabase::table, py::arg("section") = py::none(), py::arg("genes") = py::none(),
           py::arg("level") = 5, py::arg("quads") = py::none(), py::arg("include_flagged") = false,
           "The per-region table of `geneatlas export` as a numpy structured array (pandas.DataFrame(t) "
           "reads it); quad_level and quad are -1 and fit_error_fraction NaN where the CSV is empty")
      .def("query", &PyDatabase::query, py::arg("section"), py::arg("region") = py::none(),
           py::arg("paint") = py::none(), py::arg("target") = "high", py::arg("norm") = "l1", py::arg("top") = 10,
           py::arg("exhaustive") = false, py::arg("level") = 5, py::arg("packed") = py::none(),
           "`geneatlas query`: region names, a paint file or dict, target high|medium|low|none, gene:NAME, "
           "paint:FILE or a dict; returns [{gene, error}] best first");

  m.def(
      "open", [](const std::string& file) { return std::make_unique<PyDatabase>(file); }, py::arg("db"),
      "Opens an expression database read-only");
  m.def("atlas", &atlas_section, py::arg("section"), py::arg("path") = py::none(),
        "A section of the atlas set at `path` (file or folder), or of the embedded default set");
  m.def("atlas_sections", [](const std::optional<std::string>& path) {
    std::vector<int> numbers;
    for (const atlas::Atlas& a : atlas_set(path)) numbers.push_back(a.section);
    return numbers;
  }, py::arg("path") = py::none(), "The section numbers of an atlas set (default: the embedded one)");
  m.def("fit", &fit_image, py::arg("image"), py::arg("section") = "auto", py::arg("atlas") = py::none(),
        py::arg("pixel_size") = image::kDefaultPixelSizeUm, py::arg("internal_weight") = 0.0,
        "`geneatlas fit`: the fit record (docs/fitting.md) as a dict; vertices in pixels, y down");
  m.def("analyze", &analyze, py::arg("image"), py::arg("pixel_size") = image::kDefaultPixelSizeUm,
        py::arg("density") = image::CellOptions{}.density_per_mm2, py::arg("internal_edges") = false,
        "`geneatlas analyze`: {summary (its summary.json), cells (x, y pixels y down, level, signal_od, estimated), "
        "boundary, normals}");
}
