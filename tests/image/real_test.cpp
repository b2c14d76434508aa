// The image analysis on real Allen ISH crops against Allen's own expression masks (issue
// 15). Reads ../shared/data/allen_ish; skips with a message where it is absent.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"
#include "real_score.h"
#include "geneatlas_test_config.h"

namespace geneatlas::image {
namespace {

const std::filesystem::path kCrops =
    std::filesystem::path(geneatlas::test::kSharedDataDir) / "allen_ish" / "crops";

struct Scored {
  test::CropScore score;
  ImageAnalysis analysis;
};

Scored analyse_crop(const std::string& gene) {
  const auto crops = test::read_allen_crops(kCrops);
  const auto crop = std::find_if(crops.begin(), crops.end(),
                                 [&](const test::AllenCrop& c) { return c.gene == gene; });
  if (crop == crops.end()) ADD_FAILURE() << gene << " is not in " << kCrops;
  const cv::Mat image = load_image(crop->image), mask = load_image(crop->mask);
  AnalysisOptions options;
  options.pixel_size_um = crop->pixel_size_um;
  Scored s{{}, analyze_image(image, options)};
  s.score = test::score_crop(s.analysis, mask, test::register_mask(image, mask));
  std::printf("%s: %d cells (%d estimated), %.1f per mm², block r %.3f, precision %.3f, mask %.2f%% "
              "offset (%d, %d)\n",
              gene.c_str(), s.score.cells, s.score.estimated, s.score.cells_per_mm2,
              s.score.block_r, s.score.precision, 100 * s.score.mask_fraction,
              s.score.mask_offset.x, s.score.mask_offset.y);
  return s;
}

class RealCrops : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kCrops / "manifest.csv"))
      GTEST_SKIP() << "real ISH crops not found at " << kCrops << " (../shared/data is absent)";
  }
};

TEST_F(RealCrops, CropsWithoutGlassHaveTissue) {
  for (const char* gene : {"Ehd1", "Cdh9"}) {  // 0.1% and 1.5% of their pixels are glass-pale
    const auto s = analyse_crop(gene);
    EXPECT_FALSE(s.analysis.segmentation.quality.has(QualityFlag::no_tissue)) << gene;
    EXPECT_GE(s.score.tissue_mm2, 0.9 * s.analysis.width * s.analysis.height *
                                      s.analysis.pixel_size_um * s.analysis.pixel_size_um * 1e-6)
        << gene;
  }
}

TEST_F(RealCrops, ExpressingCellsAgreeWithAllensMasks) {
  // A dense dentate band, a Purkinje layer with stained dendrites, a pale slide.
  for (const char* gene : {"Dsp", "Calb1", "Cck"}) {
    const auto s = analyse_crop(gene);
    EXPECT_EQ(s.score.mask_offset, cv::Point(5, 0)) << gene << ": the shared set's known offset";
    EXPECT_GE(s.score.block_r, 0.6) << gene;
    EXPECT_GE(s.score.precision, 0.7) << gene;
  }
}

TEST_F(RealCrops, UnexpressedGenesGiveAlmostNoCells) {
  // Ccdc71l: its granule layers carry the non-specific tint of every cell-dense layer.
  for (const char* gene : {"Ccdc71l", "Ebf2"}) {
    const auto s = analyse_crop(gene);
    EXPECT_LT(s.score.mask_fraction, 0.003) << gene;
    EXPECT_LE(s.score.cells_per_mm2, 20) << gene;
  }
}

}  // namespace
}  // namespace geneatlas::image
