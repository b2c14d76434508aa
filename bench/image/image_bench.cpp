// Analysis of a full-size section (3500 x 2000 px at 3.3 µm/px, the paper's image size)
// on one core: each stage, and the whole of segmentation + boundary + cells; and the real
// Prox1 section of ../shared/data/allen_ish (2980 x 1888 px at 4.196 µm/px; issue 15's
// goal: <= 1 s), skipped where the folder is absent.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <opencv2/core.hpp>

#include <filesystem>

#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"
#include "synthetic_section.h"

namespace geneatlas::image {
namespace {

struct Fixture {
  test::SyntheticSection section;
  cv::Mat raw;
  FlatImage flat;
  Segmentation segmentation;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    cv::setNumThreads(1);
    Fixture x;
    x.section = test::draw_section(test::typical_section(3500, 2000, 1));
    x.raw = raw_optical_density(x.section.image);
    x.flat = flatten_background(x.raw.clone(), kDefaultPixelSizeUm);
    x.segmentation = segment_tissue(x.flat.od, kDefaultPixelSizeUm);
    std::printf("section %d x %d px, %zu true cells\n", x.section.image.cols, x.section.image.rows,
                x.section.cells.size());
    return x;
  }();
  return f;
}

void BM_OpticalDensity(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(raw_optical_density(f.section.image));
}

void BM_Flatten(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) {
    state.PauseTiming();
    cv::Mat raw = f.raw.clone();
    state.ResumeTiming();
    benchmark::DoNotOptimize(flatten_background(std::move(raw), kDefaultPixelSizeUm));
  }
}

void BM_Segmentation(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(segment_tissue(f.flat.od, kDefaultPixelSizeUm));
}

void BM_Boundary(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state)
    benchmark::DoNotOptimize(outer_boundary(f.segmentation, kDefaultPixelSizeUm));
}

void BM_Cells(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state)
    benchmark::DoNotOptimize(detect_cells(f.flat.od, f.segmentation.mask, kDefaultPixelSizeUm, {},
                                          f.section.image));
}

void BM_InternalEdges(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state)
    benchmark::DoNotOptimize(internal_edges(f.flat.od, f.segmentation, kDefaultPixelSizeUm));
}

// The goal: segmentation + boundary + cells (with the OD conversion and flattening they
// need) well under 1 s on one core.
void BM_AnalyzeImage(benchmark::State& state) {
  const Fixture& f = fixture();
  StageTimes sum;
  for (auto _ : state) {
    const ImageAnalysis a = analyze_image(f.section.image);
    sum.optical_density += a.times.optical_density;
    sum.flatten += a.times.flatten;
    sum.segmentation += a.times.segmentation;
    sum.boundary += a.times.boundary;
    sum.cells += a.times.cells;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["od_ms"] = 1e3 * sum.optical_density / n;
  state.counters["flatten_ms"] = 1e3 * sum.flatten / n;
  state.counters["segment_ms"] = 1e3 * sum.segmentation / n;
  state.counters["boundary_ms"] = 1e3 * sum.boundary / n;
  state.counters["cells_ms"] = 1e3 * sum.cells / n;
}

void BM_AnalyzeRealProx1Section(benchmark::State& state) {
  cv::setNumThreads(1);
  const std::filesystem::path file =
      std::filesystem::path(GENEATLAS_SHARED_DATA_DIR) / "allen_ish/prox1/Prox1_section70.jpg";
  if (!std::filesystem::exists(file)) {
    state.SkipWithError(("not found: " + file.string()).c_str());
    return;
  }
  const cv::Mat image = load_image(file);
  AnalysisOptions options;
  options.pixel_size_um = 4.196;
  long cells = 0;
  for (auto _ : state) cells = static_cast<long>(analyze_image(image, options).cells.cells.size());
  state.counters["cells"] = static_cast<double>(cells);
}

BENCHMARK(BM_AnalyzeRealProx1Section)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();
BENCHMARK(BM_OpticalDensity)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Flatten)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Segmentation)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Boundary)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Cells)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_InternalEdges)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_AnalyzeImage)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace geneatlas::image

BENCHMARK_MAIN();
