// Accuracy report over many synthetic cases (random pose, warp and boundary noise):
// median and 95th percentile of the overlap error before and after the local fit, and
// the per-region Dice against the true label image. Usage: fit_report [count] [seed].
#include <algorithm>
#include <cstdio>
#include <random>
#include <string>

#include "fit/synthetic.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/output.h"

#include "statistics.h"

namespace {

using geneatlas::bench::mean;
using geneatlas::bench::percentile;

}  // namespace

int main(int argc, char** argv) {
  using namespace geneatlas;
  const int count = argc > 1 ? std::stoi(argv[1]) : 100;
  std::mt19937 random(argc > 2 ? std::stoi(argv[2]) : 1);
  std::uniform_real_distribution<double> angle(-180, 180), scale(10, 14), amplitude(5, 35), shift(-30, 30);
  std::bernoulli_distribution mirrored(0.2);
  const atlas::Atlas egg = test::egg_atlas(24, 16);
  const fit::Fitter fitter(egg);
  fit::FitOptions affine_only;
  affine_only.local_fit = false;
  const fit::Fitter aligner(egg, affine_only);
  std::vector<double> errors_affine, errors, dice_affine, dice, times;
  int flagged = 0;
  for (int i = 0; i < count; ++i) {
    const viz::PixelMap pose =
        test::pose(angle(random), scale(random), mirrored(random), Vec2(600 + shift(random), 450 + shift(random)));
    const test::SyntheticCase c = test::make_case(egg, pose, amplitude(random), cv::Size(1200, 900), 5, 0.7, i + 1);
    const fit::FitResult result = fitter.fit(c.image);
    const fit::FitResult aligned = aligner.fit(c.image);
    errors_affine.push_back(result.error_affine);
    errors.push_back(result.error);
    dice_affine.push_back(test::mean_dice(fit::label_image(aligner, aligned), c.true_labels, 4));
    dice.push_back(test::mean_dice(fit::label_image(fitter, result), c.true_labels, 4));
    times.push_back(result.timings.total_ms);
    flagged += result.flagged;
  }
  std::printf("%d synthetic cases (egg atlas, 384 quads, 1200 x 900 px, warp 5-35 px, noise 0.7 px)\n", count);
  std::printf("error affine: median %.4f  p95 %.4f\n", percentile(errors_affine, 0.5), percentile(errors_affine, 0.95));
  std::printf("error fitted: median %.4f  p95 %.4f  max %.4f\n", percentile(errors, 0.5), percentile(errors, 0.95),
              percentile(errors, 1.0));
  std::printf("mean region Dice: affine %.4f  fitted %.4f (min %.4f)\n", mean(dice_affine), mean(dice),
              percentile(dice, 0.0));
  std::printf("fit time: median %.1f ms; flagged %d\n", percentile(times, 0.5), flagged);
  return 0;
}
