// Re-counting an image of the small demo database (CTest fixture demo_database) after a
// corrected fit: the same vertices give the ingest's counts back, a moved vertex moves the
// cells to the quads a brute-force point-in-quad search finds, and a failure stores nothing.
#include "geneatlas/pipeline/recount.h"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <vector>

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::pipeline {
namespace {

using namespace store;

namespace fs = std::filesystem;

// A private copy of the demo database (with its write-ahead log), removed afterwards.
class RecountTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path demo = GENEATLAS_DEMO_DB;
    if (!fs::exists(demo)) GTEST_SKIP() << demo << " is missing (CTest fixture demo_database)";
    dir_ = fs::temp_directory_path() / fmt::format("geneatlas_recount_{}_{}", ::getpid(),
                                                   ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    file_ = dir_ / "demo.db";
    fs::copy_file(demo, file_);
    if (fs::exists(demo.string() + "-wal")) fs::copy_file(demo.string() + "-wal", file_.string() + "-wal");
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  Database open(OpenMode mode = OpenMode::read_write) const { return Database::open(file_, mode); }

  // The first image of the database with this status.
  static ImageRecord first_with_status(const Database& db, ImageStatus status) {
    for (const ImageRecord& r : db.images())
      if (r.status == status) return r;
    throw Error("the demo database has no image with that status");
  }

  fs::path dir_, file_;
};

bool inside_quad(const std::array<Vec2, 4>& c, const Vec2& p) {
  bool in = false;  // crossing number: either orientation, any simple quad
  for (int i = 0, j = 3; i < 4; j = i++)
    if ((c[i].y() > p.y()) != (c[j].y() > p.y()) &&
        p.x() < (c[j].x() - c[i].x()) * (p.y() - c[i].y()) / (c[j].y() - c[i].y()) + c[i].x())
      in = !in;
  return in;
}

// The expressing cells of the image per level-5 quad of the mesh of `vertices`, by
// testing every cell against the quads of each level-0 block whose bounding box holds it.
std::vector<CellCounts> brute_force_counts(const image::ImageAnalysis& analysis, const atlas::Atlas& section,
                                           const Positions& vertices) {
  const subdiv::Hierarchy h(section.mesh, kFineLevel);
  const Positions p = h.positions(vertices, kFineLevel);
  const int n = h.level(kFineLevel).num_quads(), block = n / section.mesh.num_quads();
  std::vector<std::array<Vec2, 4>> corners(n);
  std::vector<Eigen::AlignedBox2d> boxes(section.mesh.num_quads());
  for (int q = 0; q < n; ++q) {
    corners[q] = h.quad_corners(p, kFineLevel, q);
    for (const Vec2& c : corners[q]) boxes[q / block].extend(c);
  }
  std::vector<CellCounts> out(n, CellCounts{});
  for (const image::Cell& cell : analysis.cells.cells) {
    if (cell.level == image::CellLevel::none) continue;
    const Vec2 point = cell.position + Vec2(0.5, 0.5);  // image analysis frame -> fit frame
    for (int b = 0; b < static_cast<int>(boxes.size()); ++b) {
      if (!boxes[b].contains(point)) continue;
      for (int q = b * block; q < (b + 1) * block; ++q)
        if (inside_quad(corners[q], point)) ++out[q][3 - static_cast<int>(cell.level)];  // high 3 .. low 1 -> ExpressionLevel 0 .. 2
    }
  }
  return out;
}

TEST_F(RecountTest, SameVerticesGiveTheIngestCountsBack) {
  Database db = open();
  const ImageRecord before = first_with_status(db, ImageStatus::ok);
  std::vector<CountGrid> counts;
  for (int level = 0; level <= kFineLevel; ++level) counts.push_back(db.image_counts(before.id, level));

  const RecountResult result = recount_image(db, before.id, fit_vertices(before.fit, "test"));
  for (int level = 0; level <= kFineLevel; ++level) EXPECT_EQ(db.image_counts(before.id, level), counts[level]) << level;
  EXPECT_EQ(result.image.status, ImageStatus::ok);
  EXPECT_NEAR(*result.image.fit_error, *before.fit_error, 1e-12);
  EXPECT_EQ(result.image.fit.at("corrected").at("by"), "technician");
  EXPECT_EQ(result.image.fit.at("cells_outside"), before.fit.at("cells_outside"));
  EXPECT_EQ(fit_vertices(result.image.fit, "after"), fit_vertices(before.fit, "before"));
  db.check_integrity();
}

// An image flagged only for its automatic alignment is unflagged by a correction that
// fits within 8%, and becomes the one the queries use.
TEST_F(RecountTest, CorrectionWithinEightPercentUnflagsAndIsUsed) {
  Database db = open();
  ImageRecord flagged;
  for (const ImageRecord& r : db.images())
    if (r.status == ImageStatus::flagged && r.fit_error && *r.fit_error < 0.08) flagged = r;
  if (flagged.id == 0) GTEST_SKIP() << "the demo database has no flagged image with a good final fit";
  const GeneId gene = db.find_gene(flagged.gene)->id;
  ASSERT_FALSE(db.chosen_image(gene, *flagged.section).has_value() &&
               db.chosen_image(gene, *flagged.section)->image_id == flagged.id);

  const RecountResult result = recount_image(db, flagged.id, fit_vertices(flagged.fit, "test"));
  EXPECT_EQ(result.image.status, ImageStatus::ok);
  EXPECT_TRUE(result.image.flags.empty());
  EXPECT_EQ(result.image.fit.at("reasons").size(), 0u);
  const auto chosen = db.chosen_image(gene, *flagged.section);
  ASSERT_TRUE(chosen.has_value());
  EXPECT_EQ(chosen->image_id, flagged.id);
}

TEST_F(RecountTest, MovedVertexMovesCellsAsBruteForceFinds) {
  Database db = open();
  const ImageRecord before = first_with_status(db, ImageStatus::ok);
  const atlas::Atlas section = db.section_atlas(*before.section);
  const CountGrid old_counts = db.image_counts(before.id, kFineLevel);
  Positions vertices = fit_vertices(before.fit, "test");
  // Move the level-0 vertex nearest the mesh's centroid right and down by a fifth of its
  // distance to the nearest other vertex: far from the outline and small enough that no
  // quad folds over another (a point in two quads would be counted twice by the brute force).
  const Eigen::RowVector2d centre = vertices.colwise().mean();
  Eigen::Index moved = 0;
  (vertices.rowwise() - centre).rowwise().squaredNorm().minCoeff(&moved);
  Eigen::VectorXd distance = (vertices.rowwise() - vertices.row(moved)).rowwise().norm();
  distance(moved) = std::numeric_limits<double>::infinity();
  const double step = 0.2 * distance.minCoeff() / std::sqrt(2.0);
  vertices.row(moved) += Eigen::RowVector2d(step, step);

  recount_image(db, before.id, vertices);
  const CountGrid counts = db.image_counts(before.id, kFineLevel);
  const image::ImageAnalysis analysis = image::analyze_image(image::load_image(before.path));
  const std::vector<CellCounts> expected = brute_force_counts(analysis, section, vertices);
  const std::vector<CellCounts> expected_before = brute_force_counts(analysis, section, fit_vertices(before.fit, "before"));
  ASSERT_EQ(counts.num_quads(), static_cast<int>(expected.size()));
  int changed = 0, mismatched = 0, mismatched_before = 0, differ_from_before = 0;
  for (int q = 0; q < counts.num_quads(); ++q) {
    for (int l = 0; l < 3; ++l) {
      mismatched += counts.quads[q][l] != expected[q][l];
      mismatched_before += old_counts.quads[q][l] != expected_before[q][l];
      differ_from_before += expected[q][l] != expected_before[q][l];
    }
    changed += counts.quads[q] != old_counts.quads[q];
  }
  EXPECT_EQ(mismatched, 0);
  EXPECT_EQ(mismatched_before, 0);  // the ingest's own counts, by the same brute force
  EXPECT_GT(differ_from_before, 10) << "the move must carry cells across quad edges";
  EXPECT_GT(changed, 0);

  // Quads whose corners did not move keep their expressing cells; their "none" (split
  // from each level-0 quad's estimate, processor.h) changes only inside a level-0 quad
  // where some quad moved.
  const subdiv::Hierarchy h(section.mesh, kFineLevel);
  const Positions p_old = h.positions(fit_vertices(before.fit, "before"), kFineLevel);
  const Positions p_new = h.positions(vertices, kFineLevel);
  const int per_level0 = 1 << (2 * kFineLevel);
  std::vector<std::uint8_t> level0_moved(counts.num_quads() / per_level0, 0), quad_still(counts.num_quads(), 0);
  for (int q = 0; q < counts.num_quads(); ++q) {
    const auto a = h.quad_corners(p_old, kFineLevel, q), b = h.quad_corners(p_new, kFineLevel, q);
    bool same = true;
    for (int k = 0; k < 4; ++k) same = same && (a[k] - b[k]).norm() < 1e-9;
    quad_still[q] = same;
    if (!same) level0_moved[q / per_level0] = 1;
  }
  int still = 0, still_changed = 0, untouched = 0, untouched_changed = 0;
  for (int q = 0; q < counts.num_quads(); ++q) {
    if (!quad_still[q]) continue;
    ++still;
    for (int l = 0; l < 3; ++l) still_changed += counts.quads[q][l] != old_counts.quads[q][l];
    if (level0_moved[q / per_level0]) continue;
    ++untouched;
    untouched_changed += counts.quads[q] != old_counts.quads[q];
  }
  EXPECT_EQ(still_changed, 0);
  EXPECT_EQ(untouched_changed, 0);
  EXPECT_GT(still, counts.num_quads() / 2);
  EXPECT_GT(untouched, counts.num_quads() / 2);
}

TEST_F(RecountTest, FailureStoresNothing) {
  const ImageRecord before = first_with_status(open(), ImageStatus::ok);
  const CountGrid counts = open().image_counts(before.id, kFineLevel);
  Positions vertices = fit_vertices(before.fit, "test");
  {
    Database db = open();
    EXPECT_THROW(recount_image(db, before.id, vertices.topRows(vertices.rows() - 1)), Error);
    Positions bad = vertices;
    bad(0, 0) = std::nan("");
    EXPECT_THROW(recount_image(db, before.id, bad), Error);
    EXPECT_THROW(recount_image(db, 999999, vertices), Error);
  }
  // The write itself fails (a read-only connection) after the whole re-analysis.
  vertices.row(0) += Eigen::RowVector2d(5, 0);
  Database read_only = open(OpenMode::read_only);
  EXPECT_THROW(recount_image(read_only, before.id, vertices), Error);
  Database db = open();
  EXPECT_EQ(db.image_counts(before.id, kFineLevel), counts);
  EXPECT_EQ(db.image(before.id).fit, before.fit);
  EXPECT_EQ(db.image(before.id).status, ImageStatus::ok);
}

}  // namespace
}  // namespace geneatlas::pipeline
