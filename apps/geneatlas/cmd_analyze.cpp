// `analyze`: segmentation, boundary with normals and cells of one section image.
#include <fmt/format.h>

#include <iostream>
#include <string>

#include "commands.h"
#include "geneatlas/core/large_buffers.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"
#include "geneatlas/image/report.h"

namespace geneatlas::cli {

namespace {

// Far above any brain's (about 4,000 cells per mm² of a section); 1e308 overflowed the
// none estimate to -9223372036854775808.
constexpr double kMaxDensityPerMm2 = 100000;

void add_analyze_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "analyze", "Segment a section image, find its boundary normals and stained cells");
  static std::string input, out_dir;
  static image::AnalysisOptions options;
  cmd->add_option("image", input, "Section image: PNG, JPEG or TIFF, 8 or 16 bit")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out-dir", out_dir,
                  "Folder for mask.png, boundary.png, cells.png, cells.csv, summary.json")
      ->required();
  static image::DecodeLimits limits;
  add_pixel_size_option(cmd, options.pixel_size_um, "Pixel size in µm");
  add_max_pixels_option(cmd, limits);
  cmd->add_option("--density", options.cells.density_per_mm2,
                  "Cells per mm² of section, for the none estimate")
      ->check(number_in(0, kMaxDensityPerMm2));
  cmd->add_option("--expected-area", options.segmentation.expected_area_mm2,
                  "Expected section area in mm² (flags a section far from it)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--internal-edges", options.find_internal_edges,
                "Also find long internal intensity edges");
  cmd->callback([] {
    keep_large_buffers_in_the_heap();
    const cv::Mat picture = image::load_image(input, limits);
    const image::ImageAnalysis analysis = image::analyze_image(picture, options);
    image::write_analysis(out_dir, picture, analysis, options);
    const auto& quality = analysis.segmentation.quality;
    std::cerr << fmt::format(
        "{}: tissue {:.2f} mm², {} boundary points, cells high {} medium {} low {} (none ~{}), "
        "{:.3f} s\n",
        input, analysis.segmentation.area_um2 * 1e-6, analysis.boundary.size(), analysis.counts[3],
        analysis.counts[2], analysis.counts[1], analysis.counts[0], analysis.times.total());
    for (const auto& issue : quality.issues)
      std::cerr << fmt::format("  quality: {}: {}\n", image::to_string(issue.flag), issue.reason);
    std::cerr << "wrote " << out_dir << '\n';
  });
}

const CommandRegistrar analyze_registrar{30, add_analyze_command};

}  // namespace
}  // namespace geneatlas::cli
