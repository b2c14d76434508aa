#pragma once
// An in-memory ExpressionBackend over the server test atlas (test_atlas.h), with genes of
// known patterns, so that the page and the API can be tested end to end without the store:
//   Npy      high in the lower-left corner of the thalamus (x < 5.5, y < 1.5 cells), none elsewhere
//   Gad1     high over the whole thalamus, none elsewhere
//   Neurod6  high along the top of the isocortex (y > 7 cells), low in the rest of it
//   Epha4    high where y > 6.75 cells, low below (so the closest to Neurod6 over the cortex)
//   Calb1    medium everywhere
//   Zic1     none anywhere (no expression detected)
// Every level-5 quad holds 4 cells, all at the quad's level. One image per gene at section
// 6 (Zic1's is flagged, so queries leave Zic1 out, as the store does); the fit is the
// atlas at 10 um per pixel. Queries are answered by brute force at level 5 (L1 of average
// levels; chi-squared of counts).
#include <map>
#include <set>
#include <mutex>

#include "geneatlas/server/expression_backend.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::test {

// The genes above, by name: the expression level (0 none .. 3 high) of every level-5 quad
// of section 6, in quad-tree order.
struct TestGene {
  std::string name;
  std::vector<std::uint8_t> level5;
};
std::vector<TestGene> test_genes();
inline constexpr int kTestCellsPerQuad = 4;
// The test image of every gene: a grey disc; the fit maps atlas µm to it at 10 µm/pixel.
inline constexpr int kTestImageSize = 420;
cv::Mat test_image_pixels();
viz::PixelMap test_atlas_to_pixels();

class FakeBackend final : public server::ExpressionBackend {
 public:
  FakeBackend();

  std::vector<server::GeneSummary> genes_with_prefix(std::string_view prefix, int limit) const override;
  server::ExpressionMap expression(const std::string& gene, int section, int level) const override;
  std::vector<server::ImageSummary> images(const std::optional<std::string>& gene, std::optional<int> section) const override;
  server::ImageSummary image(std::int64_t id) const override;
  cv::Mat image_pixels(std::int64_t id) const override;
  Positions fitted_control_points(std::int64_t id) const override;
  server::ImageSummary save_fit(std::int64_t id, const Positions& control_points) override;
  server::QueryAnswer query(const server::QueryRequest& request) const override;

  static constexpr int kImageSize = kTestImageSize;

 private:
  using Gene = TestGene;
  const Gene& gene(const std::string& name) const;
  std::int64_t cells_inside(const Positions& control_points) const;

  atlas::Atlas atlas_;
  std::vector<int> level5_regions_;
  std::vector<Gene> genes_;  // sorted by name
  mutable std::mutex mutex_;
  std::map<std::int64_t, Positions> fits_;  // image id (1 + gene index) -> control points
  std::set<std::int64_t> corrected_;        // images whose fit was saved
  std::map<std::int64_t, std::int64_t> cells_;
};

}  // namespace geneatlas::test
