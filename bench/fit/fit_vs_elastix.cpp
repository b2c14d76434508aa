// The fitter against what a user would pick instead: elastix (Debian package) affine +
// B-spline registration of the atlas's mask onto the tissue mask, the atlas's label image
// then warped by transformix (nearest neighbour). Same synthetic cases for both; prints
// per-region Dice against the true labels, times, and their ratio. elastix runs on one
// thread (-threads 1), as the fitter does. Usage: fit_vs_elastix [count] [workdir].
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "fit/synthetic.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/output.h"

namespace {

namespace fs = std::filesystem;

constexpr const char* kCommon = R"((FixedInternalImagePixelType "float")
(MovingInternalImagePixelType "float")
(FixedImageDimension 2)
(MovingImageDimension 2)
(UseDirectionCosines "true")
(Registration "MultiResolutionRegistration")
(Interpolator "BSplineInterpolator")
(ResampleInterpolator "FinalBSplineInterpolator")
(Resampler "DefaultResampler")
(FixedImagePyramid "FixedSmoothingImagePyramid")
(MovingImagePyramid "MovingSmoothingImagePyramid")
(Optimizer "AdaptiveStochasticGradientDescent")
(Metric "AdvancedMeanSquares")
(AutomaticParameterEstimation "true")
(HowToCombineTransforms "Compose")
(NumberOfResolutions 4)
(MaximumNumberOfIterations 500)
(NumberOfSpatialSamples 4096)
(NewSamplesEveryIteration "true")
(ImageSampler "RandomCoordinate")
(BSplineInterpolationOrder 1)
(FinalBSplineInterpolationOrder 0)
(DefaultPixelValue 0)
(WriteResultImage "false")
(ResultImagePixelType "unsigned short")
(ResultImageFormat "png")
)";

double seconds_of(const std::string& command) {
  const auto start = std::chrono::steady_clock::now();
  if (std::system(command.c_str()) != 0) throw std::runtime_error("failed: " + command);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  using namespace geneatlas;
  const int count = argc > 1 ? std::stoi(argv[1]) : 5;
  const fs::path work = argc > 2 ? fs::path(argv[2]) : fs::temp_directory_path() / "geneatlas_fit_vs_elastix";
  fs::create_directories(work);
  std::ofstream(work / "affine.txt") << kCommon << "(Transform \"AffineTransform\")\n"
                                     << "(AutomaticScalesEstimation \"true\")\n(AutomaticTransformInitialization \"true\")\n"
                                     << "(AutomaticTransformInitializationMethod \"CenterOfGravity\")\n";
  std::ofstream(work / "bspline.txt") << kCommon << "(Transform \"BSplineTransform\")\n"
                                      << "(FinalGridSpacingInPhysicalUnits 40)\n";

  const atlas::Atlas egg = test::egg_atlas(24, 16);
  const fit::Fitter fitter(egg);
  std::vector<int> region_ids;
  for (const atlas::Region& r : egg.regions) region_ids.push_back(r.id);
  std::mt19937 random(5);
  std::uniform_real_distribution<double> angle(-15, 15), scale(10, 12), amplitude(10, 30);
  const cv::Size size(1200, 900);
  double sum_dice_fit = 0, sum_dice_elastix = 0, sum_time_fit = 0, sum_time_elastix = 0;
  for (int i = 0; i < count; ++i) {
    const double um_per_px = scale(random);
    const test::SyntheticCase c = test::make_case(
        egg, test::pose(angle(random), um_per_px, false, Vec2(600, 450)), amplitude(random), size, 5, 0.7, i + 1);
    const fit::FitResult result = fitter.fit(c.image);
    const double dice_fit = test::mean_dice(fit::label_image(fitter, result), c.true_labels, 4);

    // The moving images: the atlas at the nominal pixel size, centred (what a user has).
    fit::FitResult nominal;
    nominal.image_size = size;
    nominal.level = result.level;
    nominal.affine = viz::PixelMap::uniform(c.image.pixel_size_um, Vec2::Zero());
    const Positions level = fitter.hierarchy().positions(egg.mesh.vertices, result.level);
    const Vec2 centre = 0.5 * (level.colwise().minCoeff() + level.colwise().maxCoeff()).transpose();
    nominal.affine.offset = Vec2(size.width / 2.0, size.height / 2.0) - nominal.affine.linear * centre;
    nominal.vertices = viz::to_pixels(egg.mesh.vertices, nominal.affine);
    const cv::Mat moving_labels = fit::label_image(fitter, nominal);
    const fs::path dir = work / fmt::format("case{}", i);
    fs::create_directories(dir / "reg");
    fs::create_directories(dir / "warp");
    cv::imwrite((dir / "fixed.png").string(), c.image.tissue_mask);
    cv::imwrite((dir / "moving.png").string(), cv::Mat(moving_labels != 0));
    cv::imwrite((dir / "labels.png").string(), moving_labels);
    const double elastix_seconds =
        seconds_of(fmt::format("elastix -f {0}/fixed.png -m {0}/moving.png -p {1}/affine.txt -p {1}/bspline.txt "
                               "-out {0}/reg -threads 1 > {0}/elastix.log 2>&1",
                               dir.string(), work.string())) +
        seconds_of(fmt::format("transformix -in {0}/labels.png -tp {0}/reg/TransformParameters.1.txt -out {0}/warp "
                               "-threads 1 > {0}/transformix.log 2>&1",
                               dir.string()));
    const cv::Mat warped = cv::imread((dir / "warp" / "result.png").string(), cv::IMREAD_UNCHANGED);
    cv::Mat warped16;
    warped.convertTo(warped16, CV_16U);
    const double dice_elastix = test::mean_dice(warped16, c.true_labels, 4);
    std::printf("case %d: fit Dice %.4f in %.3f s (error %.4f); elastix Dice %.4f in %.1f s\n", i, dice_fit,
                result.timings.total_ms / 1000, result.error, dice_elastix, elastix_seconds);
    sum_dice_fit += dice_fit, sum_dice_elastix += dice_elastix;
    sum_time_fit += result.timings.total_ms / 1000, sum_time_elastix += elastix_seconds;
  }
  std::printf("mean over %d cases (%d x %d px): fit Dice %.4f, %.3f s; elastix Dice %.4f, %.1f s; time ratio %.0fx\n",
              count, size.width, size.height, sum_dice_fit / count, sum_time_fit / count, sum_dice_elastix / count,
              sum_time_elastix / count, sum_time_elastix / sum_time_fit);
  return 0;
}
