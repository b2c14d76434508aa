// The real processor (image analysis, fit, counting) on a phantom against the phantom's
// true per-quad counts: issue 7's goals where the pipeline meets them (per-quad error at
// mesh levels 0-2, per-region totals). bench/store/ingest_accuracy.cpp measures all levels
// over many phantoms.
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/phantom/phantom.h"
#include "geneatlas/store/processor.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::store {
namespace {

constexpr int kSection = 6;
constexpr double kGoal = 0.20;

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

CountGrid truth_grid(const std::vector<std::array<int, 4>>& truth) {
  CountGrid grid{kFineLevel, std::vector<CellCounts>(truth.size())};
  for (std::size_t q = 0; q < truth.size(); ++q)
    for (int l = 0; l < kNumLevels; ++l) grid.quads[q][l] = static_cast<std::uint32_t>(truth[q][l]);
  return grid;
}

// Median over quads with >= 5 true cells of sum_l |est_l - true_l| / true total.
double median_quad_error(const CountGrid& estimate, const CountGrid& truth, int level) {
  const CountGrid e = coarsen(estimate, level), t = coarsen(truth, level);
  std::vector<double> errors;
  for (int q = 0; q < t.num_quads(); ++q) {
    const double n = static_cast<double>(total(t.quads[q]));
    if (n < 5) continue;
    double diff = 0;
    for (int l = 0; l < kNumLevels; ++l) diff += std::abs(double(e.quads[q][l]) - t.quads[q][l]);
    errors.push_back(diff / n);
  }
  return median(errors);
}

class ProcessorAccuracy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    for (const atlas::Atlas& a : atlas::atlas_set_or_default(""))
      if (a.section == kSection) section_ = new atlas::Atlas(a);
    ASSERT_NE(section_, nullptr);
    const phantom::PhantomGenerator generator(*section_, kFineLevel);
    phantom::PhantomOptions options;
    options.seed = 1000;
    options.gene_seed = 1;  // illumination and dust (the defaults)
    phantom_ = new phantom::Phantom(generator.generate(options));
    std::vector<std::uint8_t> png;
    ASSERT_TRUE(cv::imencode(".png", phantom_->image, png));
    entry_ = new ImageEntry(make_image_processor({*section_})({"phantom.png", "gene0001", kSection}, png));
  }
  static void TearDownTestSuite() {
    delete entry_;
    delete phantom_;
    delete section_;
  }

  static atlas::Atlas* section_;
  static phantom::Phantom* phantom_;
  static ImageEntry* entry_;
};
atlas::Atlas* ProcessorAccuracy::section_ = nullptr;
phantom::Phantom* ProcessorAccuracy::phantom_ = nullptr;
ImageEntry* ProcessorAccuracy::entry_ = nullptr;

TEST_F(ProcessorAccuracy, PerQuadCountsAtLevels0To2WithinTheGoal) {
  ASSERT_EQ(entry_->status, ImageStatus::ok) << entry_->error;
  ASSERT_TRUE(entry_->counts.has_value());
  const CountGrid truth = truth_grid(phantom_->truth.quad_counts);
  ASSERT_EQ(entry_->counts->num_quads(), truth.num_quads());
  for (int level = 0; level <= 2; ++level)
    EXPECT_LE(median_quad_error(*entry_->counts, truth, level), kGoal) << "level " << level;
}

// Regions whose true density is the store's assumed one (cells per mm² of tissue, within
// 10%) hold their true number of cells within 5%. A region of another density (the
// phantom's fibre tracts: 0.6 of it) is off by that ratio: the images do not show the
// non-expressing cells (docs/store.md, "Measured").
TEST_F(ProcessorAccuracy, RegionTotalsWithinFivePercentWhereTheDensityIsTheAssumedOne) {
  ASSERT_TRUE(entry_->counts.has_value());
  const subdiv::Hierarchy fine(section_->mesh, kFineLevel);
  const Positions true_px =
      fine.positions(viz::to_pixels(phantom_->truth.m0_deformed_um, phantom_->truth.pixel_map), kFineLevel);
  const double um2_per_px2 = phantom_->truth.pixel_size_um * phantom_->truth.pixel_size_um;
  const int per_level0 = 1 << (2 * kFineLevel);
  struct Totals {
    double estimated = 0, truth = 0, area_um2 = 0;
  };
  std::map<int, Totals> regions;
  for (int q = 0; q < entry_->counts->num_quads(); ++q) {
    Totals& t = regions[section_->mesh.quad_regions[q / per_level0]];
    t.estimated += static_cast<double>(total(entry_->counts->quads[q]));
    const auto& c = phantom_->truth.quad_counts[q];
    t.truth += c[0] + c[1] + c[2] + c[3];
    const auto corners = fine.quad_corners(true_px, kFineLevel, q);
    t.area_um2 += std::abs(signed_quad_area(corners[0], corners[1], corners[2], corners[3])) * um2_per_px2;
  }
  const double assumed_per_um2 = image::CellOptions{}.density_per_mm2 * 1e-6;
  int checked = 0;
  for (const auto& [region, t] : regions) {
    if (t.truth < 1000 || std::abs(t.truth / t.area_um2 / assumed_per_um2 - 1) > 0.1) continue;
    ++checked;
    EXPECT_NEAR(t.estimated / t.truth, 1.0, 0.05) << "region " << section_->regions[section_->region_index(region)].acronym;
  }
  EXPECT_GE(checked, 8);  // most of the section's major divisions
}

}  // namespace
}  // namespace geneatlas::store
