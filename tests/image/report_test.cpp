#include "geneatlas/image/report.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "geneatlas/image/decode.h"
#include "geneatlas_test_config.h"
#include "synthetic_section.h"

namespace geneatlas::image {
namespace {

TEST(Report, WritesOverlaysCellListAndSummary) {
  const auto section = test::draw_section(test::typical_section(500, 320, 60));
  const AnalysisOptions options;
  const ImageAnalysis a = analyze_image(section.image, options);
  const std::filesystem::path dir =
      std::filesystem::path(geneatlas::test::kBinaryDir) / "image_report_test";
  std::filesystem::remove_all(dir);
  write_analysis(dir, section.image, a, options);

  const cv::Mat mask = load_image(dir / "mask.png");
  EXPECT_EQ(cv::norm(mask, a.segmentation.mask, cv::NORM_INF), 0);
  for (const char* overlay : {"boundary.png", "cells.png"}) {
    const cv::Mat picture = load_image(dir / overlay);
    EXPECT_EQ(picture.size(), section.image.size()) << overlay;
    EXPECT_GT(cv::norm(picture, section.image, cv::NORM_L1), 0) << overlay << " draws something";
  }

  std::ifstream csv(dir / "cells.csv");
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  EXPECT_EQ(line, "x,y,level,estimated");
  std::size_t rows = 0;
  while (std::getline(csv, line)) {
    const auto last = line.rfind(','), before = line.rfind(',', last - 1);
    const std::string level = line.substr(before + 1, last - before - 1);
    EXPECT_TRUE(level == "high" || level == "medium" || level == "low") << line;
    const Cell& cell = a.cells.cells[rows++];
    EXPECT_NEAR(std::stod(line.substr(0, line.find(','))), cell.position.x(), 0.01);
    EXPECT_EQ(level, to_string(cell.level));
    EXPECT_EQ(line.substr(last + 1), cell.estimated ? "1" : "0");
  }
  EXPECT_EQ(rows, a.cells.cells.size());

  std::ifstream json_file(dir / "summary.json");
  const auto summary = nlohmann::json::parse(json_file);
  EXPECT_EQ(summary["quality"]["ok"], true);
  EXPECT_EQ(summary["image"]["width"], 500);
  EXPECT_NEAR(summary["segmentation"]["area_um2"].get<double>(), a.segmentation.area_um2, 1e-6);
  EXPECT_EQ(summary["cells"]["high"], a.counts[3]);
}

}  // namespace
}  // namespace geneatlas::image
