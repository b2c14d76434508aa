// Subdivision of a 200-quad atlas to level 5, ours against OpenSubdiv Far on the same mesh
// in the same run: topology, positions, and the level-5 subdivision matrix (OpenSubdiv:
// StencilTableFactory). main prints the times side by side with their ratios.
//   build/bench/subdiv/bench_subdiv --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <limits>
#include <malloc.h>
#include <map>
#include <string>

#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/stencilTableFactory.h>

#include "geneatlas/subdiv/hierarchy.h"
#include "subdiv/osd_reference.h"
#include "support/shapes.h"

namespace {

namespace Far = OpenSubdiv::Far;
using geneatlas::Positions;
using geneatlas::subdiv::Hierarchy;

constexpr int kLevel = 5;

// The 20 x 10 crease network (200 quads, T-junctions, an island, an open crease), jittered
// so that no rule can shortcut a regular grid; every crease junction is a crease vertex, so
// both libraries compute the same surface (tests/subdiv/opensubdiv_test.cpp).
const geneatlas::mesh::QuadMesh& atlas_mesh() {
  static const geneatlas::mesh::QuadMesh mesh = geneatlas::test::with_crease_junctions_tagged(
      geneatlas::test::jittered(geneatlas::test::crease_network(), 0.15, 5));
  return mesh;
}

void BM_OursTopology(benchmark::State& state) {
  for (auto _ : state) {
    const Hierarchy hierarchy(atlas_mesh(), kLevel);
    benchmark::DoNotOptimize(hierarchy.level(kLevel).quads.data());
    benchmark::ClobberMemory();
  }
}

void BM_OpenSubdivTopology(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(geneatlas::test::refined_osd_refiner(atlas_mesh(), kLevel, false));
}

void BM_OursPositions(benchmark::State& state) {
  const Hierarchy hierarchy(atlas_mesh(), kLevel);
  for (auto _ : state) {
    const Positions p = hierarchy.positions(atlas_mesh().vertices, kLevel);
    benchmark::DoNotOptimize(p.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = hierarchy.level(kLevel).num_vertices;
}

// OpenSubdiv at its best: one preallocated buffer for all levels (as in its tutorials),
// reused across iterations, so no page is touched for the first time inside the loop.
struct OsdVertex {
  double x, y;
  void Clear() { x = y = 0; }
  void AddWithWeight(const OsdVertex& v, double w) {
    x += w * v.x;
    y += w * v.y;
  }
};

void BM_OpenSubdivPositions(benchmark::State& state) {
  const auto refiner = geneatlas::test::refined_osd_refiner(atlas_mesh(), kLevel, false);
  const Far::PrimvarRefinerReal<double> primvar(*refiner);
  std::vector<OsdVertex> buffer(refiner->GetNumVerticesTotal());
  const Positions& p0 = atlas_mesh().vertices;
  for (auto _ : state) {
    for (int v = 0; v < p0.rows(); ++v) buffer[v] = {p0(v, 0), p0(v, 1)};
    OsdVertex* source = buffer.data();
    for (int k = 1; k <= kLevel; ++k) {
      OsdVertex* destination = source + refiner->GetLevel(k - 1).GetNumVertices();
      primvar.Interpolate(k, source, destination);
      source = destination;
    }
    benchmark::DoNotOptimize(source);
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = refiner->GetLevel(kLevel).GetNumVertices();
}

void BM_OursMatrix(benchmark::State& state) {
  const Hierarchy hierarchy(atlas_mesh(), kLevel);
  for (auto _ : state) {
    const geneatlas::SparseMatrix s = hierarchy.subdivision_matrix(kLevel);
    benchmark::DoNotOptimize(s.valuePtr());
    benchmark::ClobberMemory();
  }
  state.counters["nonzeros"] = static_cast<double>(hierarchy.subdivision_matrix(kLevel).nonZeros());
}

template <class Real>
void BM_OpenSubdivStencils(benchmark::State& state) {
  const auto refiner = geneatlas::test::refined_osd_refiner(atlas_mesh(), kLevel, false);
  typename Far::StencilTableFactoryReal<Real>::Options options;
  options.generateIntermediateLevels = false;  // the level-5 vertices only, like S_5
  std::size_t nonzeros = 0;
  for (auto _ : state) {
    const auto* table = Far::StencilTableFactoryReal<Real>::Create(*refiner, options);
    nonzeros = table->GetControlIndices().size();
    delete table;
  }
  state.counters["nonzeros"] = static_cast<double>(nonzeros);
}

BENCHMARK(BM_OursTopology)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OpenSubdivTopology)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursPositions)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OpenSubdivPositions)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursMatrix)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_OpenSubdivStencils, double)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_OpenSubdivStencils, float)->Unit(benchmark::kMillisecond);

// The console output, plus each benchmark's best CPU time per iteration (ms) over its
// repetitions, for the summary. CPU time, because the code is single-threaded on both
// sides and the machine may be shared; the best, as the least disturbed by other load
// (run with --benchmark_repetitions=N on a busy machine).
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  std::map<std::string, double> milliseconds;
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      if (run.run_type != Run::RT_Iteration) continue;
      const double ms = run.GetAdjustedCPUTime() * benchmark::GetTimeUnitMultiplier(benchmark::kMillisecond) /
                        benchmark::GetTimeUnitMultiplier(run.time_unit);
      auto [it, inserted] = milliseconds.try_emplace(run.run_name.str(), ms);
      if (!inserted) it->second = std::min(it->second, ms);
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

}  // namespace

int main(int argc, char** argv) {
  // Warm memory for both libraries: freed blocks stay in the heap and are reused, instead of
  // glibc returning large ones to the system and every iteration paying first-touch page
  // faults (which on a virtual machine cost more than the arithmetic, and vary with the
  // allocation history of the benchmarks run before).
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  SummaryReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  const auto& t = reporter.milliseconds;
  auto line = [&](const char* what, const std::string& ours, const std::string& theirs) {
    if (!t.contains(ours) || !t.contains(theirs)) return;
    std::printf("%-34s ours %9.3f ms   OpenSubdiv %9.3f ms   ours/OpenSubdiv %.2f (CPU time)\n", what,
                t.at(ours), t.at(theirs), t.at(ours) / t.at(theirs));
  };
  std::printf("\n200-quad atlas to level %d (%d vertices):\n", kLevel,
              Hierarchy(atlas_mesh(), kLevel).level(kLevel).num_vertices);
  line("topology (refinement)", "BM_OursTopology", "BM_OpenSubdivTopology");
  line("positions", "BM_OursPositions", "BM_OpenSubdivPositions");
  line("matrix / stencil table (double)", "BM_OursMatrix", "BM_OpenSubdivStencils<double>");
  line("matrix / stencil table (float)", "BM_OursMatrix", "BM_OpenSubdivStencils<float>");
  return 0;
}
