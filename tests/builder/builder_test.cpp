// Atlas builder: synthetic label images with known answers, bad input, and one plane of
// the shared CCFv3 volume (skipped when ../shared/data is absent).
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <zlib.h>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/builder/build.h"
#include "geneatlas/builder/labels.h"
#include "geneatlas/builder/nrrd.h"
#include "geneatlas/core/error.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "geneatlas/viz/raster.h"
#include "geneatlas_test_config.h"

namespace geneatlas::builder {
namespace {

constexpr double kPixel = 10;  // µm per pixel in the synthetic images

std::vector<atlas::Region> plain_regions(int count) {
  std::vector<atlas::Region> regions;
  for (int i = 1; i <= count; ++i) regions.push_back({i, fmt::format("region {}", i), fmt::format("R{}", i), "#808080", std::nullopt, {}});
  return regions;
}

BuildOptions synthetic_options() {
  BuildOptions options;
  options.pixel_um = kPixel;
  options.min_chain_um = 50;
  options.corner_window_um = 40;
  options.corner_angle_deg = 60;
  options.max_quads = 300;
  return options;
}

// The level-5 atlas drawn into an image like `labels` (value = region id).
cv::Mat drawn(const atlas::Atlas& a, const cv::Mat& labels) {
  const subdiv::Hierarchy h(a.mesh, 5);
  const viz::PixelMap map = viz::PixelMap::uniform(kPixel, Vec2(0, labels.rows * kPixel));
  std::vector<int> ids;
  for (const auto& r : a.regions) ids.push_back(r.id);
  cv::Mat index = viz::rasterize_regions(h.level(5), viz::to_pixels(h.positions(a.mesh.vertices, 5), map), ids, labels.size());
  cv::Mat out(labels.size(), CV_32S, cv::Scalar(0));
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c)
      if (index.at<std::uint16_t>(r, c) > 0) out.at<int>(r, c) = ids[index.at<std::uint16_t>(r, c) - 1];
  return out;
}

// Synthetic regions are 30-60 pixels across, so half a pixel of boundary error costs a few
// percent of Dice; the CCF plane test holds the real goals.
void expect_good(const BuildResult& result, double min_dice) {
  EXPECT_NO_THROW(atlas::validate(result.atlas));
  EXPECT_EQ(result.quality.inverted_quads, 0);
  EXPECT_LE(result.quality.quads, 300);
  for (const auto& r : result.quality.regions) EXPECT_GE(r.dice, min_dice) << r.acronym;
  EXPECT_LE(result.quality.mean_curve_um, kPixel);
}

bool has_crease_vertex_near(const atlas::Atlas& a, const Vec2& p, double radius) {
  for (int v : a.mesh.crease_vertices)
    if ((a.mesh.vertex(v) - p).norm() <= radius) return true;
  return false;
}

TEST(BuilderSynthetic, DiscSplitInTwo) {
  cv::Mat labels(80, 80, CV_32S, cv::Scalar(0));
  cv::circle(labels, {40, 40}, 30, cv::Scalar(1), cv::FILLED);
  for (int r = 0; r < 80; ++r)
    for (int c = 40; c < 80; ++c)
      if (labels.at<int>(r, c) == 1) labels.at<int>(r, c) = 2;
  const BuildResult result = build_atlas(labels, plain_regions(2), synthetic_options());
  expect_good(result, 0.95);
  EXPECT_EQ(result.atlas.regions.size(), 2u);
  // The split line meets the outline (two regions and the outside) at top and bottom.
  EXPECT_TRUE(has_crease_vertex_near(result.atlas, {400, 800 - 400 + 300}, 2 * kPixel));
  EXPECT_TRUE(has_crease_vertex_near(result.atlas, {400, 800 - 400 - 300}, 2 * kPixel));
  // Region 1 is on the left (smaller x) of region 2.
  const cv::Mat image = drawn(result.atlas, labels);
  EXPECT_EQ(image.at<int>(40, 20), 1);
  EXPECT_EQ(image.at<int>(40, 60), 2);
}

TEST(BuilderSynthetic, ThreeRegionsMeetAtTJunction) {
  cv::Mat labels(80, 80, CV_32S, cv::Scalar(0));
  cv::rectangle(labels, cv::Rect(10, 10, 60, 30), cv::Scalar(1), cv::FILLED);
  cv::rectangle(labels, cv::Rect(10, 40, 30, 30), cv::Scalar(2), cv::FILLED);
  cv::rectangle(labels, cv::Rect(40, 40, 30, 30), cv::Scalar(3), cv::FILLED);
  const BuildResult result = build_atlas(labels, plain_regions(3), synthetic_options());
  expect_good(result, 0.92);
  // The T point: pixel corner (40, 40) = atlas (400, 400).
  EXPECT_TRUE(has_crease_vertex_near(result.atlas, {400, 400}, 1e-6));
  // The square's corners are sharp corners.
  EXPECT_TRUE(has_crease_vertex_near(result.atlas, {100, 700}, 1e-6));
  EXPECT_TRUE(has_crease_vertex_near(result.atlas, {700, 100}, 1e-6));
}

TEST(BuilderSynthetic, RegionWithAHole) {
  cv::Mat labels(90, 90, CV_32S, cv::Scalar(0));
  cv::circle(labels, {45, 45}, 38, cv::Scalar(1), cv::FILLED);
  cv::rectangle(labels, cv::Rect(45, 0, 45, 90), cv::Scalar(0), cv::FILLED);
  cv::Mat right(90, 90, CV_32S, cv::Scalar(0));
  cv::circle(right, {45, 45}, 38, cv::Scalar(2), cv::FILLED);
  right(cv::Rect(0, 0, 45, 90)).setTo(0);
  labels += right;
  cv::circle(labels, {45, 45}, 14, cv::Scalar(0), cv::FILLED);  // the hole
  const BuildResult result = build_atlas(labels, plain_regions(2), synthetic_options());
  expect_good(result, 0.92);
  const cv::Mat image = drawn(result.atlas, labels);
  EXPECT_EQ(image.at<int>(45, 45), 0) << "the hole must stay outside the atlas";
  EXPECT_EQ(image.at<int>(45, 15), 1);
}

TEST(BuilderSynthetic, TwoDisconnectedPieces) {
  cv::Mat labels(60, 100, CV_32S, cv::Scalar(0));
  cv::circle(labels, {20, 30}, 14, cv::Scalar(1), cv::FILLED);  // an island of region 1
  cv::rectangle(labels, cv::Rect(45, 10, 25, 40), cv::Scalar(1), cv::FILLED);
  cv::rectangle(labels, cv::Rect(70, 10, 20, 40), cv::Scalar(2), cv::FILLED);
  const BuildResult result = build_atlas(labels, plain_regions(2), synthetic_options());
  expect_good(result, 0.92);
  cv::Mat pieces;
  const int count = cv::connectedComponents(drawn(result.atlas, labels) == 1, pieces, 4);
  EXPECT_EQ(count - 1, 2) << "region 1 keeps both pieces";
}

TEST(BuilderLabels, SmallIslandsJoinTheirNeighbour) {
  cv::Mat labels(40, 40, CV_32S, cv::Scalar(1));
  labels.at<int>(20, 20) = 2;  // one stray pixel
  const cv::Mat cleaned = clean_labels(labels, 4);
  EXPECT_EQ(cleaned.at<int>(20, 20), 1);
}

TEST(BuilderLabels, ThinStructuresTakeTheNearestGreyRegion) {
  cv::Mat rolled(10, 10, CV_32S, cv::Scalar(1));
  rolled(cv::Rect(6, 0, 4, 10)).setTo(2);
  rolled(cv::Rect(4, 0, 2, 10)).setTo(-1);  // a fiber tract between the two
  const cv::Mat merged = merge_unassigned(rolled);
  EXPECT_EQ(merged.at<int>(5, 4), 1);
  EXPECT_EQ(merged.at<int>(5, 5), 2);
}

TEST(BuilderErrors, BadInputIsRejectedClearly) {
  const cv::Mat empty(20, 20, CV_32S, cv::Scalar(0));
  EXPECT_THROW(build_atlas(empty, plain_regions(1), synthetic_options()), Error);
  cv::Mat one(20, 20, CV_32S, cv::Scalar(0));
  cv::circle(one, {10, 10}, 6, cv::Scalar(1), cv::FILLED);
  try {
    build_atlas(one, plain_regions(1), synthetic_options());
    FAIL() << "one region must be rejected";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("only one region"), std::string::npos) << e.what();
  }
  const Ontology ontology({{997, "root", "root", "#ffffff", -1}, {8, "grey", "Basic cell groups", "#bfdae3", 997}});
  try {
    make_grouping(ontology, {"grey", "NoSuchThing"});
    FAIL() << "unknown acronym must be rejected";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("NoSuchThing"), std::string::npos) << e.what();
  }
}

std::filesystem::path write_nrrd(const std::string& header, const std::vector<std::uint32_t>& values) {
  const auto file = std::filesystem::temp_directory_path() / fmt::format("geneatlas_builder_{}.nrrd", std::hash<std::string>{}(header));
  std::ofstream out(file, std::ios::binary);
  out << header << "\n";
  std::vector<unsigned char> packed(compressBound(values.size() * 4) + 64);
  z_stream stream{};
  deflateInit2(&stream, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);  // gzip wrapper
  stream.next_in = reinterpret_cast<unsigned char*>(const_cast<std::uint32_t*>(values.data()));
  stream.avail_in = static_cast<uInt>(values.size() * 4);
  stream.next_out = packed.data();
  stream.avail_out = static_cast<uInt>(packed.size());
  deflate(&stream, Z_FINISH);
  packed.resize(stream.total_out);
  deflateEnd(&stream);
  out.write(reinterpret_cast<const char*>(packed.data()), static_cast<std::streamsize>(packed.size()));
  return file;
}

TEST(BuilderNrrd, ReadsGzipUint32AndOrientsSagittalPlanes) {
  // 2 x 3 x 4 volume; value = 100*i + 10*j + k.
  std::vector<std::uint32_t> values;
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 2; ++i) values.push_back(100 * i + 10 * j + k);
  const auto file = write_nrrd("NRRD0005\ntype: uint32\ndimension: 3\nsizes: 2 3 4\nspace directions: (25,0,0) (0,25,0) (0,0,25)\nendian: little\nencoding: gzip\n", values);
  const LabelVolume volume = read_nrrd(file);
  EXPECT_EQ(volume.sizes[1], 3);
  EXPECT_DOUBLE_EQ(volume.spacing_um[2], 25.0);
  EXPECT_EQ(volume.at(1, 2, 3), 123u);
  const cv::Mat slice = sagittal_slice(volume, 1);
  ASSERT_EQ(slice.rows, 4);
  ASSERT_EQ(slice.cols, 3);
  EXPECT_EQ(slice.at<int>(0, 0), 123);  // top left: largest j (anterior), largest k (dorsal)
  EXPECT_EQ(slice.at<int>(3, 2), 100);
  EXPECT_THROW(sagittal_slice(volume, 2), Error);
  // Coronal plane j = 2: columns run toward decreasing i, rows toward decreasing k.
  const cv::Mat coronal = coronal_slice(volume, 2);
  ASSERT_EQ(coronal.rows, 4);
  ASSERT_EQ(coronal.cols, 2);
  EXPECT_EQ(coronal.at<int>(0, 0), 123);
  EXPECT_EQ(coronal.at<int>(0, 1), 23);
  EXPECT_EQ(coronal.at<int>(3, 0), 120);
  EXPECT_THROW(coronal_slice(volume, 3), Error);
  EXPECT_THROW(coronal_slice(volume, -1), Error);
  EXPECT_EQ(cv::countNonZero(plane_slice(volume, atlas::Plane::coronal, 2) != coronal), 0);
  EXPECT_EQ(cv::countNonZero(plane_slice(volume, atlas::Plane::sagittal, 1) != slice), 0);
  EXPECT_THROW(plane_slice(volume, atlas::Plane::unknown, 0), Error);
}

TEST(BuilderNrrd, WrongHeadersGetClearErrors) {
  const std::vector<std::uint32_t> values(24, 1);
  auto message = [&](const std::string& header) {
    try {
      read_nrrd(write_nrrd(header, values));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("NRRD0005\ntype: float\ndimension: 3\nsizes: 2 3 4\nencoding: gzip\n").find("type \"float\""), std::string::npos);
  EXPECT_NE(message("NRRD0005\ntype: uint32\ndimension: 2\nsizes: 2 3\nencoding: gzip\n").find("dimension"), std::string::npos);
  EXPECT_NE(message("NRRD0005\ntype: uint32\ndimension: 3\nsizes: 2 3 5\nencoding: gzip\n").find("gzip data"), std::string::npos);
  EXPECT_NE(message("P5 not a nrrd\n").find("not a NRRD"), std::string::npos);
  EXPECT_NE(message("NRRD0005\ntype: uint32\ndimension: 3\nsizes: 2 3 4\n").find("encoding"), std::string::npos);
}

TEST(BuilderCcf, PlaneOfTheSharedVolume) {
  const std::filesystem::path data = std::filesystem::path(test::kSharedDataDir) / "allen_ccf2017";
  if (!std::filesystem::exists(data / "annotation_25.nrrd")) GTEST_SKIP() << "no shared CCFv3 data at " << data;
  const LabelVolume volume = read_nrrd(data / "annotation_25.nrrd");
  const Ontology ontology = Ontology::load(data / "structures.json");
  const cv::Mat ids = sagittal_slice(volume, 150);
  const Grouping grouping = make_grouping(ontology, {});
  const cv::Mat regions = region_labels(ids, grouping);

  // Orientation (the data README: y grows anterior, z dorsal): olfactory bulb left of
  // the cerebellum, isocortex above the hypothalamus. Centroids in image pixels (y down).
  auto centroid = [&](const std::string& acronym) {
    const std::int64_t id = ontology.by_acronym(acronym).id;
    cv::Point2d sum(0, 0);
    double n = 0;
    for (int r = 0; r < ids.rows; ++r)
      for (int c = 0; c < ids.cols; ++c)
        if (ids.at<int>(r, c) != 0 && ontology.is_within(ids.at<int>(r, c), id)) {
          sum += cv::Point2d(c, r);
          ++n;
        }
    EXPECT_GT(n, 0) << acronym;
    return sum / std::max(n, 1.0);
  };
  EXPECT_LT(centroid("MOB").x, centroid("CB").x) << "olfactory bulb must be anterior (left)";
  EXPECT_LT(centroid("Isocortex").y, centroid("HY").y) << "isocortex must be dorsal (up)";

  BuildOptions options;
  options.try_variants = false;
  const BuildResult result = build_atlas(regions, grouping.regions, options);
  EXPECT_NO_THROW(atlas::validate(result.atlas));
  EXPECT_EQ(result.atlas.regions.size(), 12u);
  EXPECT_LE(result.quality.quads, 400);
  EXPECT_GE(result.quality.mean_dice, 0.92);
  EXPECT_GE(result.quality.min_dice_large, 0.8);
  EXPECT_LE(result.quality.mean_curve_um, 25.0);
  EXPECT_EQ(result.quality.inverted_quads, 0);
  EXPECT_NE(result.atlas.find_region("CA1"), nullptr) << "regions answer to the structures they cover";
}

std::vector<atlas::Atlas> default_sections(atlas::Plane plane) {
  std::vector<atlas::Atlas> out;
  for (const atlas::Atlas& a : atlas::default_atlas_set())
    if (a.plane == plane) out.push_back(a);
  return out;
}

TEST(BuilderDefaultSet, ElevenSectionsFromLateralToMedial) {
  const auto set = default_sections(atlas::Plane::sagittal);
  ASSERT_EQ(set.size(), 11u);
  int previous_x = -1;
  for (std::size_t i = 0; i < set.size(); ++i) {
    const atlas::Atlas& a = set[i];
    EXPECT_EQ(a.section, static_cast<int>(i) + 1);
    EXPECT_EQ(a.plane_index, a.metadata.at("source").at("x_index").get<int>());
    EXPECT_LE(a.mesh.num_quads(), 400) << a.name;
    EXPECT_GE(a.regions.size(), 12u) << a.name;
    EXPECT_EQ(a.metadata.at("quality").at("inverted_quads_up_to_level_6").get<int>(), 0) << a.name;
    EXPECT_LE(a.regions.size(), 15u) << a.name;
    EXPECT_NE(a.attribution.find("Allen Institute"), std::string::npos) << a.name;
    // Numbered from lateral (small x index) toward the midline (x = 228), never on it.
    const int x = a.metadata.at("source").at("x_index").get<int>();
    EXPECT_GT(x, previous_x);
    EXPECT_LT(x, 228);
    previous_x = x;
    // Anterior left: the olfactory bulb region lies left of the cerebellum.
    auto mean_x = [&](const std::string& acronym) {
      const int id = a.find_region(acronym)->id;
      double sum = 0;
      int n = 0;
      for (int q = 0; q < a.mesh.num_quads(); ++q)
        if (a.mesh.quad_regions[q] == id) {
          sum += a.mesh.vertex(a.mesh.quads[q][0]).x();
          ++n;
        }
      return sum / n;
    };
    EXPECT_LT(mean_x("OLF"), mean_x("CB")) << a.name;
  }
}

// Area-weighted centroid x of a region's quads and its area on either side of x = mid.
struct Halves {
  double left = 0, right = 0;
};
Halves region_halves(const atlas::Atlas& a, int region_id, double mid) {
  Halves h;
  for (int q = 0; q < a.mesh.num_quads(); ++q) {
    if (a.mesh.quad_regions[q] != region_id) continue;
    const auto& quad = a.mesh.quads[q];
    double area = 0, cx = 0;
    for (int i = 0; i < 4; ++i) {
      const Vec2 p = a.mesh.vertex(quad[i]), n = a.mesh.vertex(quad[(i + 1) % 4]);
      area += (p.x() * n.y() - n.x() * p.y()) / 2;
      cx += p.x() / 4;
    }
    (cx < mid ? h.left : h.right) += area;
  }
  return h;
}

TEST(BuilderDefaultSet, CoronalSectionsFromTheOlfactoryBulbToTheCerebellum) {
  const auto set = default_sections(atlas::Plane::coronal);
  ASSERT_EQ(set.size(), 25u);
  for (std::size_t i = 0; i < set.size(); ++i) {
    const atlas::Atlas& a = set[i];
    // Numbered 101.. from anterior (y = 446; y grows anterior) in 450 um steps, apart from 1..11.
    EXPECT_EQ(a.section, 101 + static_cast<int>(i));
    EXPECT_EQ(a.plane_index, 446 - 18 * static_cast<int>(i)) << a.name;
    EXPECT_EQ(a.plane_index, a.metadata.at("source").at("y_index").get<int>());
    EXPECT_LE(a.mesh.num_quads(), 400) << a.name;
    EXPECT_GE(a.regions.size(), 2u) << a.name;
    EXPECT_EQ(a.metadata.at("quality").at("inverted_quads_up_to_level_6").get<int>(), 0) << a.name;
    EXPECT_NE(a.attribution.find("Allen Institute"), std::string::npos) << a.name;
    // Both hemispheres: the atlas spans the 456-voxel width symmetrically about the
    // midline (x = 228 voxels), and every region larger than 2% of the section lies on
    // both sides of it in nearly equal parts.
    const double mid = 228 * 25.0;
    const auto xs = a.mesh.vertices.col(0);
    EXPECT_NEAR((xs.minCoeff() + xs.maxCoeff()) / 2, mid, 100) << a.name;
    double total = 0;
    std::vector<Halves> halves;
    for (const atlas::Region& r : a.regions) {
      halves.push_back(region_halves(a, r.id, mid));
      total += halves.back().left + halves.back().right;
    }
    for (std::size_t r = 0; r < halves.size(); ++r) {
      const double area = halves[r].left + halves[r].right;
      if (area < 0.02 * total) continue;
      EXPECT_NEAR(halves[r].left / area, 0.5, 0.1) << a.name << " " << a.regions[r].acronym;
    }
  }
  // The olfactory bulbs and the frontal pole first, the cerebellum last.
  EXPECT_NE(set.front().find_region("OLF"), nullptr);
  EXPECT_NE(set.front().find_region("Isocortex"), nullptr);
  EXPECT_NE(set.back().find_region("CB"), nullptr);
  EXPECT_EQ(set.front().find_region("CB"), nullptr);
}

TEST(BuilderCcf, CoronalPlaneOfTheSharedVolume) {
  const std::filesystem::path data = std::filesystem::path(test::kSharedDataDir) / "allen_ccf2017";
  if (!std::filesystem::exists(data / "annotation_25.nrrd")) GTEST_SKIP() << "no shared CCFv3 data at " << data;
  const LabelVolume volume = read_nrrd(data / "annotation_25.nrrd");
  const Ontology ontology = Ontology::load(data / "structures.json");
  const cv::Mat regions = region_labels(coronal_slice(volume, 266), make_grouping(ontology, {}));
  ASSERT_EQ(regions.cols, 456);
  ASSERT_EQ(regions.rows, 320);
  auto row_of = [&](const std::string& acronym) {
    const int id = ontology.by_acronym(acronym).id;
    const auto& groups = default_groups();
    const int label = static_cast<int>(std::find(groups.begin(), groups.end(), acronym) - groups.begin()) + 1;
    double sum = 0, n = 0;
    for (int r = 0; r < regions.rows; ++r)
      for (int c = 0; c < regions.cols; ++c)
        if (regions.at<int>(r, c) == label) sum += r, ++n;
    EXPECT_GT(n, 0) << acronym << " " << id;
    return sum / std::max(n, 1.0);
  };
  EXPECT_LT(row_of("Isocortex"), row_of("TH")) << "isocortex must be dorsal (up)";
  EXPECT_LT(row_of("TH"), row_of("HY")) << "thalamus dorsal of the hypothalamus";
  // Both hemispheres, mirror images of each other about the midline.
  cv::Mat mirrored;
  cv::flip(regions, mirrored, 1);
  const int brain = cv::countNonZero(regions);
  EXPECT_GT(brain, 60000);
  EXPECT_LT(cv::countNonZero(regions != mirrored), 0.05 * brain);
}

}  // namespace
}  // namespace geneatlas::builder
