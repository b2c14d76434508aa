// Fit time per image after image analysis, one core: a 3500 x 2000 px synthetic case
// (egg atlas of 24 x 16 = 384 quads, known affine + smooth warp). Goal: <= 1 s median.
#include <benchmark/benchmark.h>

#include "fit/synthetic.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/output.h"

namespace geneatlas::fit {
namespace {

struct Case {
  atlas::Atlas atlas = test::egg_atlas(24, 16);
  test::SyntheticCase synthetic =
      test::make_case(atlas, test::pose(15, 3.3, false, Vec2(1750, 1000)), 70.0, cv::Size(3500, 2000));
};

const Case& large_case() {
  static const Case c;
  return c;
}

void BM_Fit(benchmark::State& state) {
  const Fitter fitter(large_case().atlas);
  FitResult result;
  for (auto _ : state) {
    result = fitter.fit(large_case().synthetic.image);
    benchmark::DoNotOptimize(result.vertices.data());
  }
  state.counters["error_affine"] = result.error_affine;
  state.counters["error"] = result.error;
  state.counters["iterations"] = result.iterations;
  state.counters["affine_ms"] = result.timings.affine_ms;
  state.counters["local_ms"] = result.timings.local_ms;
  state.counters["dice"] = test::mean_dice(label_image(fitter, result), large_case().synthetic.true_labels, 4);
  state.counters["points"] = static_cast<double>(large_case().synthetic.image.boundary_points.rows());
}
BENCHMARK(BM_Fit)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_Precompute(benchmark::State& state) {
  for (auto _ : state) {
    const Fitter fitter(large_case().atlas);
    benchmark::DoNotOptimize(&fitter);
  }
}
BENCHMARK(BM_Precompute)->Unit(benchmark::kMillisecond);

// The same on the default atlas's section 6 (CCFv3, 13.2 x 7.3 mm), at 4.4 µm per pixel
// so that it fits the 3500 x 2000 image, posed and warped likewise.
struct DefaultCase {
  const atlas::Atlas& atlas = atlas::default_section(6);
  test::SyntheticCase synthetic = test::make_case(
      atlas, test::pose(5, 4.4, false, Vec2(1750, 1000), test::bounding_box_centre(atlas)), 50.0, cv::Size(3500, 2000));
};

void BM_FitDefaultSection6(benchmark::State& state) {
  static const DefaultCase c;
  const Fitter fitter(c.atlas);
  FitResult result;
  for (auto _ : state) {
    result = fitter.fit(c.synthetic.image);
    benchmark::DoNotOptimize(result.vertices.data());
  }
  state.counters["quads"] = c.atlas.mesh.num_quads();
  state.counters["error_affine"] = result.error_affine;
  state.counters["error"] = result.error;
  state.counters["iterations"] = result.iterations;
  state.counters["flagged"] = result.flagged;
  state.counters["dice"] = test::mean_dice(label_image(fitter, result), c.synthetic.true_labels,
                                           static_cast<int>(c.atlas.regions.size()));
  state.counters["points"] = static_cast<double>(c.synthetic.image.boundary_points.rows());
}
BENCHMARK(BM_FitDefaultSection6)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

}  // namespace
}  // namespace geneatlas::fit

BENCHMARK_MAIN();
