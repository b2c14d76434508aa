#include "server/fake_backend.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "geneatlas/server/http_error.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "server/test_atlas.h"

namespace geneatlas::test {
namespace {

constexpr int kFine = 5;
constexpr int kSection = 6;

bool starts_with_ignoring_case(std::string_view text, std::string_view prefix) {
  return text.size() >= prefix.size() &&
         std::equal(prefix.begin(), prefix.end(), text.begin(), [](char a, char b) { return std::tolower(a) == std::tolower(b); });
}

// Chi-squared distance of two count vectors (terms with no cells are 0).
double chi2(const std::array<double, 4>& x, const std::array<double, 4>& y) {
  double sum = 0;
  for (int c = 0; c < 4; ++c)
    if (x[c] + y[c] > 0) sum += (x[c] - y[c]) * (x[c] - y[c]) / (x[c] + y[c]);
  return sum;
}

std::array<double, 4> counts_at(int level, double cells) {
  std::array<double, 4> counts{};
  counts[level] = cells;
  return counts;
}

}  // namespace

viz::PixelMap test_atlas_to_pixels() { return viz::PixelMap::uniform(10.0, Vec2(-100.0, 8 * kTestCellUm + 100.0)); }

cv::Mat test_image_pixels() {
  cv::Mat pixels(kTestImageSize, kTestImageSize, CV_8UC1, cv::Scalar(235));
  cv::ellipse(pixels, {kTestImageSize / 2, kTestImageSize / 2}, {190, 185}, 0, 0, 360, cv::Scalar(180), cv::FILLED);
  return pixels;
}

std::vector<TestGene> test_genes() {
  const atlas::Atlas atlas = server_test_atlases()[0];
  const subdiv::Hierarchy hierarchy(atlas.mesh, kFine);
  const Positions fine = hierarchy.positions(atlas.mesh.vertices, kFine);
  const std::vector<int>& regions = hierarchy.level(kFine).quad_regions;
  const int n = hierarchy.level(kFine).num_quads();
  const int thalamus = atlas.find_region("Thalamus")->id, cortex = atlas.find_region("Isocortex")->id;
  std::vector<TestGene> genes;
  const auto pattern = [&](const std::string& name, auto level_of) {
    TestGene g{name, std::vector<std::uint8_t>(n)};
    for (int q = 0; q < n; ++q) {
      Vec2 centre = Vec2::Zero();
      for (const Vec2& c : hierarchy.quad_corners(fine, kFine, q)) centre += c / 4;
      g.level5[q] = static_cast<std::uint8_t>(level_of(centre / kTestCellUm, regions[q]));
    }
    genes.push_back(std::move(g));
  };
  pattern("Npy", [&](Vec2 p, int r) { return r == thalamus && p.x() < 5.5 && p.y() < 1.5 ? 3 : 0; });
  pattern("Gad1", [&](Vec2, int r) { return r == thalamus ? 3 : 0; });
  pattern("Neurod6", [&](Vec2 p, int r) { return r != cortex ? 0 : p.y() > 7 ? 3 : 1; });
  pattern("Epha4", [&](Vec2 p, int) { return p.y() > 6.75 ? 3 : 1; });
  pattern("Calb1", [&](Vec2, int) { return 2; });
  pattern("Zic1", [&](Vec2, int) { return 0; });
  std::sort(genes.begin(), genes.end(), [](const TestGene& a, const TestGene& b) { return a.name < b.name; });
  return genes;
}

FakeBackend::FakeBackend() : atlas_(server_test_atlases()[0]), genes_(test_genes()) {
  level5_regions_ = subdiv::Hierarchy(atlas_.mesh, kFine).level(kFine).quad_regions;
  for (std::size_t i = 0; i < genes_.size(); ++i) {
    const std::int64_t id = static_cast<std::int64_t>(i) + 1;
    fits_[id] = viz::to_pixels(atlas_.mesh.vertices, test_atlas_to_pixels());
    cells_[id] = cells_inside(fits_[id]);
  }
}

const FakeBackend::Gene& FakeBackend::gene(const std::string& name) const {
  for (const Gene& g : genes_)
    if (starts_with_ignoring_case(g.name, name) && g.name.size() == name.size()) return g;
  throw server::not_found(fmt::format("no gene \"{}\" in the database", name.substr(0, 80)));
}

std::vector<server::GeneSummary> FakeBackend::genes_with_prefix(std::string_view prefix, int limit) const {
  std::vector<server::GeneSummary> out;
  for (const Gene& g : genes_)
    if (starts_with_ignoring_case(g.name, prefix) && static_cast<int>(out.size()) < limit)
      out.push_back({g.name, {}, {kSection}});
  return out;
}

server::ExpressionMap FakeBackend::expression(const std::string& name, int section, int level) const {
  const Gene& g = gene(name);
  if (section != kSection) throw server::not_found(fmt::format("{} has no image at section {}", g.name, section));
  const std::size_t children = std::size_t{1} << (2 * (kFine - level));
  server::ExpressionMap map;
  map.image = 1 + (&g - genes_.data());
  for (std::size_t q = 0; q * children < g.level5.size(); ++q) {
    double sum = 0;
    for (std::size_t c = q * children; c < (q + 1) * children; ++c) sum += g.level5[c];
    map.average.push_back(sum / children);
    map.cells.push_back(static_cast<std::uint32_t>(children * kTestCellsPerQuad));
  }
  return map;
}

server::ImageSummary FakeBackend::image(std::int64_t id) const {
  if (id < 1 || id > static_cast<std::int64_t>(genes_.size())) throw server::not_found(fmt::format("no image {}", id));
  const Gene& g = genes_[id - 1];
  const bool flagged = g.name == "Zic1";
  std::lock_guard lock(mutex_);
  return {.id = id,
          .gene = g.name,
          .section = kSection,
          .file = fmt::format("{}_s06.png", g.name),
          .status = flagged ? "flagged" : "ok",
          .flags = flagged ? std::vector<std::string>{"fit error 0.11 above 0.08"} : std::vector<std::string>{},
          .fit_error = flagged ? 0.11 : 0.03,
          .used = true,
          .width = kImageSize,
          .height = kImageSize,
          .pixel_size_um = 3.3,
          .cells = cells_.at(id),
          .corrected = corrected_.contains(id)};
}

std::vector<server::ImageSummary> FakeBackend::images(const std::optional<std::string>& name, std::optional<int> section) const {
  std::vector<server::ImageSummary> out;
  if (section && *section != kSection) return out;
  for (std::size_t i = 0; i < genes_.size(); ++i)
    if (!name || genes_[i].name == gene(*name).name) out.push_back(image(static_cast<std::int64_t>(i) + 1));
  return out;
}

cv::Mat FakeBackend::image_pixels(std::int64_t id) const {
  image(id);
  return test_image_pixels();
}

Positions FakeBackend::fitted_control_points(std::int64_t id) const {
  image(id);
  std::lock_guard lock(mutex_);
  return fits_.at(id);
}

// Synthetic cells on a 5-pixel grid, counted where they fall inside a fitted level-0 quad.
std::int64_t FakeBackend::cells_inside(const Positions& p) const {
  std::int64_t cells = 0;
  for (int y = 2; y < kImageSize; y += 5)
    for (int x = 2; x < kImageSize; x += 5) {
      const Vec2 point(x, y);
      for (const mesh::Quad& q : atlas_.mesh.quads) {
        bool inside = true;
        for (int i = 0; i < 4 && inside; ++i)  // pixel quads are clockwise (y down)
          inside = cross(p.row(q[i]).transpose(), p.row(q[(i + 1) % 4]).transpose(), point) <= 0;
        if (inside) {
          ++cells;
          break;
        }
      }
    }
  return cells;
}

server::ImageSummary FakeBackend::save_fit(std::int64_t id, const Positions& control_points) {
  image(id);
  const std::int64_t cells = cells_inside(control_points);
  {
    std::lock_guard lock(mutex_);
    fits_[id] = control_points;
    cells_[id] = cells;
    corrected_.insert(id);
  }
  return image(id);
}

server::QueryAnswer FakeBackend::query(const server::QueryRequest& request) const {
  if (request.section != kSection) throw server::not_found(fmt::format("no expression data at section {}", request.section));
  const int n = static_cast<int>(level5_regions_.size());
  const auto descendants = [&](int level, int q) {
    const int k = 1 << (2 * (kFine - level));
    return std::pair{q * k, (q + 1) * k};
  };
  std::vector<std::uint8_t> in_region(n, request.region_ids.empty() ? 1 : 0);
  for (int q = 0; q < n; ++q)
    if (std::find(request.region_ids.begin(), request.region_ids.end(), level5_regions_[q]) != request.region_ids.end()) in_region[q] = 1;
  if (request.region_paint) {
    std::vector<std::uint8_t> painted(n, 0);
    for (const std::int64_t q : request.region_paint->quads) {
      const auto [first, last] = descendants(request.region_paint->level, static_cast<int>(q));
      std::fill(painted.begin() + first, painted.begin() + last, 1);
    }
    for (int q = 0; q < n; ++q) in_region[q] &= painted[q];
  }
  std::vector<int> target(n, static_cast<int>(request.uniform_level));
  const Gene* target_gene = nullptr;
  if (request.target == server::QueryRequest::Target::paint) {
    std::fill(target.begin(), target.end(), static_cast<int>(request.paint.background));
    for (const query::PaintStroke& stroke : request.paint.strokes)
      for (const std::int64_t q : stroke.quads.quads) {
        const auto [first, last] = descendants(stroke.quads.level, static_cast<int>(q));
        std::fill(target.begin() + first, target.begin() + last, static_cast<int>(stroke.level));
      }
  } else if (request.target == server::QueryRequest::Target::gene) {
    target_gene = &gene(request.gene);
    target.assign(target_gene->level5.begin(), target_gene->level5.end());
  }
  server::QueryAnswer answer{{}, request.exhaustive ? "exhaustive" : "multi-resolution"};
  for (const Gene& g : genes_) {
    if (&g == target_gene || image(1 + (&g - genes_.data())).status == "flagged") continue;
    double error = 0;
    for (int q = 0; q < n; ++q) {
      if (!in_region[q]) continue;
      // Levels 0..3 as values; counts in the order high, medium, low, none.
      if (request.norm == "l1") error += std::abs(static_cast<int>(g.level5[q]) - target[q]);
      else error += chi2(counts_at(3 - g.level5[q], kTestCellsPerQuad), counts_at(3 - target[q], kTestCellsPerQuad));
    }
    answer.results.push_back({g.name, error});
  }
  std::sort(answer.results.begin(), answer.results.end(), [](const auto& a, const auto& b) {
    return a.error != b.error ? a.error < b.error : a.gene < b.gene;
  });
  if (answer.results.size() > static_cast<std::size_t>(request.top)) answer.results.resize(request.top);
  return answer;
}

}  // namespace geneatlas::test
