#include "geneatlas/pipeline/processor.h"

#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <optional>

#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/fit/from_image.h"
#include "geneatlas/fit/output.h"
#include "geneatlas/image/decode.h"
#include "geneatlas/subdiv/locate.h"

namespace geneatlas::pipeline {

using store::CellCounts;
using store::ExpressionLevel;
using store::ImageEntry;
using store::ImageStatus;
using store::kFineLevel;

namespace {

// Image analysis puts pixel centres at integers, the fit at half-integers.
const Vec2 kImageToFitFrame(0.5, 0.5);

ExpressionLevel to_expression_level(image::CellLevel level) {
  switch (level) {
    case image::CellLevel::high: return ExpressionLevel::high;
    case image::CellLevel::medium: return ExpressionLevel::medium;
    case image::CellLevel::low: return ExpressionLevel::low;
    case image::CellLevel::none: return ExpressionLevel::none;
  }
  return ExpressionLevel::none;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

class SectionModel {
 public:
  explicit SectionModel(const atlas::Atlas& a, const fit::FitOptions& options) : fitter(a, options) {}
  // Levels 0..5, for the level-5 quads: built when the first image is counted at this
  // section, so a processor that never counts one (an ingest whose manifest names a few of
  // the 36 default sections) neither waits for it nor holds it (for all 36: 0.9 GB and 2.2 s,
  // docs/cluster.md).
  const subdiv::Hierarchy& fine() const {
    std::call_once(built_, [this] { fine_.emplace(fitter.atlas().mesh, kFineLevel); });
    return *fine_;
  }

  fit::Fitter fitter;

 private:
  mutable std::once_flag built_;
  mutable std::optional<subdiv::Hierarchy> fine_;
};

// Rounding each quad's none estimate to the nearest integer biases every sum when
// neighbouring quads expect about the same fraction (2.4 cells each round to 2: -17% at
// every coarser level). Ordered dithering instead: quad q rounds x to floor(x + t(q)), the
// threshold t(q) in (0, 1) being its quad-tree index's low 2 x kFineLevel bits reversed,
// so the thresholds of any 4^k aligned quads (one coarser quad) are evenly spaced and the
// rounded counts keep its sum.
double dither_threshold(int quad) {
  constexpr int kBits = 2 * kFineLevel;
  unsigned reversed = 0;
  for (int b = 0; b < kBits; ++b) reversed |= ((static_cast<unsigned>(quad) >> b) & 1u) << (kBits - 1 - b);
  return (reversed + 0.5) / (1u << kBits);
}

}  // namespace

QuadCounting count_cells(const subdiv::Level& fine, int fine_level, const Positions& fine_positions,
                         std::span<const LocatedCell> cells,
                         const std::function<double(const std::array<Vec2, 4>&)>& tissue_area_um2,
                         double density_per_mm2) {
  QuadCounting out;
  out.counts.quads.assign(fine.num_quads(), CellCounts{});
  const subdiv::QuadLocator locator(fine, fine_positions);
  for (const LocatedCell& cell : cells) {
    const int q = locator.locate(cell.position);
    if (q < 0) {
      ++out.cells_outside;
      continue;
    }
    ++out.counts.quads[q][static_cast<int>(cell.level)];
  }
  // deficits[k][q]: expected cells minus expressing cells in level-k quad q (quad-tree
  // order: the children of q are 4q..4q+3).
  std::vector<std::vector<double>> deficits(fine_level + 1);
  deficits[fine_level].resize(fine.num_quads());
  for (int q = 0; q < fine.num_quads(); ++q) {
    const CellCounts& c = out.counts.quads[q];
    deficits[fine_level][q] = density_per_mm2 * 1e-6 * tissue_area_um2(locator.corners(q)) - c[0] - c[1] - c[2];
  }
  for (int k = fine_level - 1; k >= 0; --k) {
    deficits[k].assign(deficits[k + 1].size() / 4, 0.0);
    for (std::size_t q = 0; q < deficits[k + 1].size(); ++q) deficits[k][q / 4] += deficits[k + 1][q];
  }
  // Top-down: a level-0 quad has max(0, deficit) none cells, split among its children in
  // proportion to their positive deficits, and so on to level `fine_level`.
  std::vector<double> none(deficits[0].size());
  for (std::size_t q = 0; q < none.size(); ++q) none[q] = std::max(0.0, deficits[0][q]);
  for (int k = 1; k <= fine_level; ++k) {
    std::vector<double> children(deficits[k].size());
    for (std::size_t parent = 0; parent < none.size(); ++parent) {
      double room = 0;
      for (std::size_t q = 4 * parent; q < 4 * parent + 4; ++q) room += std::max(0.0, deficits[k][q]);
      if (room > 0)
        for (std::size_t q = 4 * parent; q < 4 * parent + 4; ++q)
          children[q] = none[parent] * std::max(0.0, deficits[k][q]) / room;
    }
    none = std::move(children);
  }
  for (int q = 0; q < fine.num_quads(); ++q)
    out.counts.quads[q][3] += static_cast<std::uint32_t>(std::floor(none[q] + dither_threshold(q)));
  return out;
}

QuadCounting count_analysis(const image::ImageAnalysis& analysis, const subdiv::Hierarchy& fine,
                            const Positions& vertices, const image::AnalysisOptions& options) {
  std::vector<LocatedCell> cells;
  cells.reserve(analysis.cells.cells.size());
  for (const image::Cell& c : analysis.cells.cells)
    cells.push_back({c.position + kImageToFitFrame, to_expression_level(c.level)});
  const image::CellCounter tissue(analysis.segmentation.tissue, {}, analysis.pixel_size_um,
                                  options.cells.density_per_mm2);
  const auto tissue_area = [&](const std::array<Vec2, 4>& corners) {
    Positions polygon(4, 2);
    for (int i = 0; i < 4; ++i) polygon.row(i) = (corners[i] - kImageToFitFrame).transpose();
    return tissue.tissue_area_um2(polygon);
  };
  QuadCounting counted = count_cells(fine.level(kFineLevel), kFineLevel, fine.positions(vertices, kFineLevel), cells, tissue_area,
                                     options.cells.density_per_mm2);
  counted.counts.level = kFineLevel;
  return counted;
}

ImageProcessor make_image_processor(std::vector<atlas::Atlas> sections, ProcessorOptions options) {
  if (sections.empty()) throw Error("ingest: no atlas sections to fit images to");
  auto models = std::make_shared<std::vector<std::unique_ptr<SectionModel>>>();
  auto fitters = std::make_shared<std::vector<fit::Fitter>>();
  for (const atlas::Atlas& a : sections) {
    models->push_back(std::make_unique<SectionModel>(a, options.fit));
    fitters->push_back(models->back()->fitter);
  }
  return [models, fitters, options](const IngestJob& job, std::span<const std::uint8_t> bytes) {
    ImageEntry e;
    const auto start = std::chrono::steady_clock::now();
    image::check_pixel_size(job.pixel_size_um, job.file.string());
    const cv::Mat pixels = image::decode_image(bytes, job.file.string(), options.decode);
    e.width = pixels.cols;
    e.height = pixels.rows;
    e.timings["decode"] = seconds_since(start);

    image::AnalysisOptions analysis_options = options.analysis;
    analysis_options.pixel_size_um = job.pixel_size_um;
    const image::ImageAnalysis analysis = image::analyze_image(pixels, analysis_options);
    e.timings["analysis"] = analysis.times.total();
    for (const auto& issue : analysis.segmentation.quality.issues) {
      if (issue.flag == image::QualityFlag::no_tissue) {
        e.status = ImageStatus::failed;
        e.error = "not a brain section image: " + issue.reason;
        return e;
      }
      e.flags.push_back(issue.reason);
    }

    const fit::FitImage fit_input = fit::fit_image(analysis, options.fit);
    const auto fit_start = std::chrono::steady_clock::now();
    std::size_t index = 0;
    fit::FitResult result;
    if (job.section) {
      for (index = 0; index < models->size() && (*models)[index]->fitter.atlas().section != *job.section; ++index) {
      }
      if (index == models->size()) throw Error(fmt::format("{}: no atlas for section {}", job.file.string(), *job.section));
      result = (*models)[index]->fitter.fit(fit_input);
    } else {
      fit::SectionChoice choice = fit::fit_best_section(*fitters, fit_input);
      index = choice.best_index;
      result = std::move(choice.best);
    }
    e.timings["fit"] = seconds_since(fit_start);
    const SectionModel& model = *(*models)[index];
    e.section = model.fitter.atlas().section;
    e.fit = fit::to_json(result);
    e.fit_error = result.error;
    for (const auto& reason : result.reasons) e.flags.push_back(reason);

    const auto count_start = std::chrono::steady_clock::now();
    QuadCounting counted = count_analysis(analysis, model.fine(), result.vertices, analysis_options);
    e.counts = std::move(counted.counts);
    e.timings["count"] = seconds_since(count_start);
    if (options.summarize) {
      const auto summary_start = std::chrono::steady_clock::now();
      e.summaries = options.summarize(*e.counts, job.file.string());
      e.timings["summaries"] = seconds_since(summary_start);
    }
    e.fit["cells_outside"] = counted.cells_outside;
    e.status = e.flags.empty() ? ImageStatus::ok : ImageStatus::flagged;
    return e;
  };
}

}  // namespace geneatlas::pipeline
