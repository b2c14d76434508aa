// `fit`: deform an atlas section onto a section image (paper sec. 3) and write the fit as
// JSON, optionally an overlay of the fitted crease network and a 16-bit label image.
#include <fstream>
#include <iostream>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "commands.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/large_buffers.h"
#include "geneatlas/fit/image_fit.h"
#include "geneatlas/fit/output.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"

namespace geneatlas::cli {

namespace {

struct FitArguments {
  std::string image, section, atlas, out, overlay, labels;
  double pixel_size_um = image::kDefaultPixelSizeUm;
  double internal_weight = 0;
  double interior_weight = 0;
  image::DecodeLimits limits;
};

cv::Mat as_bgr8(const cv::Mat& picture) {
  cv::Mat eight = picture;
  if (picture.depth() == CV_16U) picture.convertTo(eight, CV_8U, 1.0 / 257);
  return eight;
}

void write_image(const std::string& file, const cv::Mat& picture) {
  if (!cv::imwrite(file, picture)) throw Error(fmt::format("{}: cannot write the image", file));
}

void run_fit(const FitArguments& args) {
  const cv::Mat picture = image::load_image(args.image, args.limits);
  image::AnalysisOptions analysis_options;
  analysis_options.pixel_size_um = args.pixel_size_um;
  analysis_options.find_internal_edges = args.internal_weight > 0;
  const image::ImageAnalysis analysis = image::analyze_image(picture, analysis_options);
  fit::FitOptions options;
  options.internal_weight = args.internal_weight;
  options.interior_weight = args.interior_weight;
  const std::vector<fit::Fitter> fitters =
      fit::section_fitters(atlas::atlas_set_or_default(args.atlas), args.section, options);
  const fit::ImageFit fitted = fit::fit_analysed_image(fitters, analysis, args.image);
  const fit::FitResult& result = fitted.result;
  if (fitters.size() > 1)
    std::cerr << fmt::format("section {} ({} {}) chosen: affine error {:.2f}%, {:.2f} points below the next section\n",
                             result.section, atlas::plane_name(result.plane),
                             result.plane_index ? std::to_string(*result.plane_index) : "-", 100 * result.error_affine,
                             100 * fitted.choice.margin);
  std::ofstream file(args.out);
  file << fitted.record.dump(2) << '\n';
  if (!file) throw Error(fmt::format("{}: cannot write the fit", args.out));
  const fit::Fitter& fitter = fitters[fitted.fitter_index];
  if (!args.overlay.empty()) write_image(args.overlay, fit::draw_overlay(fitter, result, as_bgr8(picture)));
  if (!args.labels.empty()) write_image(args.labels, fit::label_image(fitter, result));
  std::cerr << fmt::format("section {}: error {:.2f}% (affine {:.2f}%){}; wrote {}\n", result.section,
                           100 * result.error, 100 * result.error_affine, result.flagged ? ", FLAGGED" : "", args.out);
  for (const std::string& reason : result.reasons) std::cerr << "  " << reason << '\n';
}

void add_fit_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("fit", "Deform an atlas section onto a section image (PCA alignment + local fit)");
  static FitArguments args;
  cmd->add_option("image", args.image, "Section image (PNG, JPEG or TIFF)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--section", args.section, "Atlas section number, or 'auto' to rank every section (sagittal and coronal) by its outline and keep the best")
      ->required();
  cmd->add_option("--atlas", args.atlas, "Atlas file or folder (default: the embedded default set)");
  cmd->add_option("--out", args.out, "Fit JSON file (docs/fitting.md)")->required();
  cmd->add_option("--overlay", args.overlay, "PNG of the fitted crease network on the image");
  cmd->add_option("--labels-out", args.labels, "16-bit PNG: 1 + region index in the atlas's region table, 0 outside");
  add_pixel_size_option(cmd, args.pixel_size_um, "Micrometres per pixel");
  add_max_pixels_option(cmd, args.limits);
  cmd->add_option("--internal-weight", args.internal_weight,
                  "Weight of detected internal edges in the fit (0: outer boundary only, as the paper)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--interior-weight", args.interior_weight,
                  "Weight of the interior term: internal crease curves matched to the unstained tissue's anatomy "
                  "(0: off, the default; docs/fitting.md: measured worse than the outline fit on 30 of 100 phantoms)")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([] {
    keep_large_buffers_in_the_heap();
    run_fit(args);
  });
}

const CommandRegistrar fit_registrar{40, add_fit_command};

}  // namespace
}  // namespace geneatlas::cli
