// Phantom generation on one core: a full-size (>= 3500 x 2000 px, 3.3 µm/px) image of a
// brain-sized atlas (392 M0 quads, 401k level-5 quads) with ~190k cells, and of the
// default section 6 (a larger canvas); locating cells with subdiv::QuadLocator; PNG
// encoding (not part of generate); the truth JSON.
#include <sys/resource.h>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "ellipse_atlas.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/phantom/phantom.h"
#include "geneatlas/subdiv/locate.h"

namespace geneatlas::phantom {
namespace {

// Minor page faults of this process so far: first touches of fresh memory, which cost
// about 12 µs each on the shared build VM (a few tenths of a µs on bare metal).
long minor_faults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

const PhantomGenerator& ellipse_generator() {
  static const PhantomGenerator generator(test::ellipse_atlas(10000, 5600, 14));
  return generator;
}

const PhantomGenerator* default_generator() {
  static const std::unique_ptr<PhantomGenerator> generator = []() -> std::unique_ptr<PhantomGenerator> {
    try {
      return std::make_unique<PhantomGenerator>(atlas::default_section(6));
    } catch (const std::exception&) {
      return nullptr;
    }
  }();
  return generator.get();
}

// Seconds per image (CPU time, PNG encoding not included) over seeds 1..N (N = the
// fixed iteration count, so every run draws the same images), with the mean image size
// and cell count, the CPU milliseconds of each stage of generate and the page faults
// (first touches of fresh memory) per image.
void run(benchmark::State& state, const PhantomGenerator& generator, const Artefacts& artefacts) {
  cv::setNumThreads(1);
  PhantomOptions options;
  options.artefacts = artefacts;
  std::uint64_t seed = 1;
  double cells = 0, width = 0, height = 0;
  StageTimes sum;
  const long faults_before = minor_faults();
  for (auto _ : state) {
    options.seed = seed;
    options.gene_seed = seed++;
    StageTimes times;
    const Phantom p = generator.generate(options, &times);
    sum.anatomy_s += times.anatomy_s;
    sum.labels_s += times.labels_s;
    sum.cells_s += times.cells_s;
    sum.drawing_s += times.drawing_s;
    cells += static_cast<double>(p.truth.cells.size());
    width += p.image.cols;
    height += p.image.rows;
    benchmark::DoNotOptimize(p.image.data);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["cells"] = cells / n;
  state.counters["width"] = width / n;
  state.counters["height"] = height / n;
  state.counters["page_faults"] = static_cast<double>(minor_faults() - faults_before) / n;
  state.counters["anatomy_ms"] = 1e3 * sum.anatomy_s / n;
  state.counters["labels_ms"] = 1e3 * sum.labels_s / n;
  state.counters["cells_ms"] = 1e3 * sum.cells_s / n;
  state.counters["drawing_ms"] = 1e3 * sum.drawing_s / n;
}

void BM_GenerateEllipse(benchmark::State& state) { run(state, ellipse_generator(), Artefacts{}); }
void BM_GenerateEllipseAllArtefacts(benchmark::State& state) { run(state, ellipse_generator(), Artefacts::all()); }
void BM_GenerateEllipseBad(benchmark::State& state) {
  Artefacts bad;
  bad.bad = true;
  run(state, ellipse_generator(), bad);
}
void BM_GenerateDefaultSection6(benchmark::State& state) {
  if (const PhantomGenerator* g = default_generator()) {
    run(state, *g, Artefacts{});
  } else {
    state.SkipWithError("this build embeds no default atlas");
  }
}

void BM_LocateCells(benchmark::State& state) {
  const PhantomGenerator& g = ellipse_generator();
  const Phantom p = g.generate(PhantomOptions{});
  const auto& level = g.hierarchy().level(g.count_level());
  const Positions pixels = viz::to_pixels(g.hierarchy().positions(p.truth.m0_deformed_um, g.count_level()), p.truth.pixel_map);
  for (auto _ : state) {
    const subdiv::QuadLocator locator(level, pixels);
    long found = 0;
    for (const Cell& c : p.truth.cells) found += locator.locate(c.pixel) >= 0;
    benchmark::DoNotOptimize(found);
  }
  state.counters["cells"] = static_cast<double>(p.truth.cells.size());
}

void BM_EncodePng(benchmark::State& state) {
  cv::setNumThreads(1);
  const Phantom p = ellipse_generator().generate(PhantomOptions{});
  std::vector<uchar> bytes;
  for (auto _ : state) cv::imencode(".png", p.image, bytes);
  state.counters["bytes"] = static_cast<double>(bytes.size());
}

void BM_TruthJson(benchmark::State& state) {
  const Phantom p = ellipse_generator().generate(PhantomOptions{});
  std::size_t bytes = 0;
  for (auto _ : state) bytes = truth_to_json(p).dump().size();
  state.counters["bytes"] = static_cast<double>(bytes);
}

BENCHMARK(BM_GenerateEllipse)->Unit(benchmark::kMillisecond)->Iterations(4);
BENCHMARK(BM_GenerateEllipseAllArtefacts)->Unit(benchmark::kMillisecond)->Iterations(4);
BENCHMARK(BM_GenerateEllipseBad)->Unit(benchmark::kMillisecond)->Iterations(4);
BENCHMARK(BM_GenerateDefaultSection6)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_LocateCells)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EncodePng)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TruthJson)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace geneatlas::phantom

BENCHMARK_MAIN();
