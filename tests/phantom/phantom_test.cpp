#include "geneatlas/phantom/phantom.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "ellipse_atlas.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/core/error.h"
#include "geneatlas/subdiv/locate.h"

namespace geneatlas::phantom {
namespace {

// A 2.4 x 1.4 mm brain at the real pixel size: about 800 x 500 px and 10k cells.
const PhantomGenerator& generator() {
  static const PhantomGenerator g(test::ellipse_atlas());
  return g;
}

PhantomOptions small_options(std::uint64_t seed, std::uint64_t gene_seed, Artefacts artefacts = Artefacts::none()) {
  PhantomOptions o;
  o.seed = seed;
  o.gene_seed = gene_seed;
  o.min_width_px = 64;
  o.min_height_px = 64;
  o.margin_um = 150;
  o.artefacts = artefacts;
  return o;
}

// A gene seed whose gene expresses in a good share of the cells at every level.
std::uint64_t busy_gene() {
  for (std::uint64_t g = 1;; ++g) {
    const Phantom p = generator().generate(small_options(1, g));
    std::array<int, 4> n{};
    for (const Cell& c : p.truth.cells) ++n[static_cast<int>(c.level)];
    if (*std::min_element(n.begin(), n.end()) > 300) return g;
  }
}

std::uint64_t fnv1a(const cv::Mat& image) {
  std::uint64_t h = 1469598103934665603ULL;
  for (int y = 0; y < image.rows; ++y) {
    const uchar* row = image.ptr(y);
    for (std::size_t i = 0; i < image.cols * image.elemSize(); ++i) h = (h ^ row[i]) * 1099511628211ULL;
  }
  return h;
}

int green(const cv::Mat& image, const Vec2& p) {
  return image.at<cv::Vec3b>(static_cast<int>(std::floor(p.y())), static_cast<int>(std::floor(p.x())))[1];
}

int label_of(const PhantomGenerator& g, const char* acronym) {
  return g.atlas().region_index(g.atlas().find_region(acronym)->id) + 1;
}

TEST(Phantom, SameArgumentsGiveTheSameBytesAndOtherSeedsDiffer) {
  const PhantomOptions options = small_options(11, 5, Artefacts::all());
  const Phantom a = generator().generate(options);
  const Phantom b = generator().generate(options);
  EXPECT_EQ(fnv1a(a.image), fnv1a(b.image));
  EXPECT_EQ(fnv1a(a.mask), fnv1a(b.mask));
  EXPECT_EQ(truth_to_json(a).dump(), truth_to_json(b).dump());
  std::vector<uchar> png_a, png_b;
  cv::imencode(".png", a.image, png_a);
  cv::imencode(".png", b.image, png_b);
  EXPECT_EQ(png_a, png_b);
  EXPECT_NE(fnv1a(generator().generate(small_options(12, 5, Artefacts::all())).image), fnv1a(a.image));
  EXPECT_NE(fnv1a(generator().generate(small_options(11, 6, Artefacts::all())).image), fnv1a(a.image));
}

TEST(Phantom, ArtefactsDoNotMoveTheCells) {
  const Phantom plain = generator().generate(small_options(3, 4));
  Artefacts some = Artefacts::none();
  some.stains = some.bubbles = some.dust = some.illumination = true;
  const Phantom dirty = generator().generate(small_options(3, 4, some));
  ASSERT_EQ(plain.truth.cells.size(), dirty.truth.cells.size());
  for (std::size_t i = 0; i < plain.truth.cells.size(); ++i) {
    EXPECT_EQ(plain.truth.cells[i].pixel, dirty.truth.cells[i].pixel);
    EXPECT_EQ(plain.truth.cells[i].level, dirty.truth.cells[i].level);
  }
}

TEST(Phantom, DeformationIsWithinTheStatedBoundsAndTheBrainIsInside) {
  const PhantomGenerator& g = generator();
  const double length = (g.facts().bbox_max - g.facts().bbox_min).maxCoeff();
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const PhantomOptions options = small_options(seed, 1);
    const Phantom p = g.generate(options);
    const PhantomTruth& t = p.truth;
    EXPECT_LE(std::abs(t.affine.rotation_deg), 30.0);
    EXPECT_NEAR(t.affine.scale.x(), 1.0, 1.1 * 1.015 - 1 + 1e-9);  // scale and half the anisotropy
    EXPECT_NEAR(t.affine.scale.y(), 1.0, 1.1 * 1.015 - 1 + 1e-9);
    const Positions& m0 = g.atlas().mesh.vertices;
    double max_warp = 0;
    for (Eigen::Index i = 0; i < m0.rows(); ++i) {
      max_warp = std::max(max_warp, (t.m0_warped_um.row(i) - m0.row(i)).norm());
      const Vec2 deformed = t.affine(t.m0_warped_um.row(i).transpose());
      EXPECT_LT((deformed - t.m0_deformed_um.row(i).transpose()).norm(), 1e-6);
    }
    EXPECT_LE(max_warp, 0.05 * length + 1e-9);
    EXPECT_GT(max_warp, 0.005 * length);  // the warp is really non-trivial
    // Every level-k vertex at least (nearly) the margin away from the image border.
    const Positions px = viz::to_pixels(g.hierarchy().positions(t.m0_deformed_um, g.count_level()), t.pixel_map);
    const double margin_px = options.margin_um / options.pixel_size_um;
    EXPECT_GE(px.col(0).minCoeff(), margin_px - 1);
    EXPECT_GE(px.col(1).minCoeff(), margin_px - 1);
    EXPECT_LE(px.col(0).maxCoeff(), p.image.cols - margin_px + 1);
    EXPECT_LE(px.col(1).maxCoeff(), p.image.rows - margin_px + 1);
  }
}

TEST(Phantom, CellsAreDarkWhereTheTruthSaysAndLevelsAreOrderedByDarkness) {
  const Phantom p = generator().generate(small_options(2, busy_gene()));
  std::array<std::vector<int>, 4> by_level;
  for (const Cell& c : p.truth.cells) by_level[static_cast<int>(c.level)].push_back(green(p.image, c.pixel));
  std::array<double, 4> mean{};
  for (int l = 0; l < 4; ++l) {
    ASSERT_GT(by_level[l].size(), 100u) << level_name(static_cast<ExpressionLevel>(l));
    mean[l] = std::accumulate(by_level[l].begin(), by_level[l].end(), 0.0) / by_level[l].size();
  }
  // Green drops (darkens) with the level: none > low > medium > high, by clear steps.
  EXPECT_GT(mean[0], mean[1] + 25);
  EXPECT_GT(mean[1], mean[2] + 20);
  EXPECT_GT(mean[2], mean[3] + 20);
  // Unstained tissue is far brighter than any expressing cell centre.
  std::vector<int> tissue;
  for (int y = 0; y < p.image.rows; y += 3)
    for (int x = 0; x < p.image.cols; x += 3)
      if (p.mask.at<uchar>(y, x)) tissue.push_back(p.image.at<cv::Vec3b>(y, x)[1]);
  std::nth_element(tissue.begin(), tissue.begin() + tissue.size() * 9 / 10, tissue.end());
  const int bright_tissue = tissue[tissue.size() * 9 / 10];
  for (int l = 1; l < 4; ++l) {
    const auto darker = std::count_if(by_level[l].begin(), by_level[l].end(), [&](int g) { return g < bright_tissue - 40; });
    EXPECT_GT(darker, 0.99 * by_level[l].size()) << level_name(static_cast<ExpressionLevel>(l));
  }
}

TEST(Phantom, PerQuadCountsMatchTheCellListAndBruteForceLocation) {
  const PhantomGenerator& g = generator();
  const Phantom p = g.generate(small_options(4, busy_gene(), Artefacts::all()));
  const int k = g.count_level();
  const auto& level = g.hierarchy().level(k);
  // The level-k mesh rebuilt from the truth's deformed M0 and pixel map.
  const Positions px = viz::to_pixels(g.hierarchy().positions(p.truth.m0_deformed_um, k), p.truth.pixel_map);
  std::vector<std::array<int, 4>> recount(level.num_quads(), {0, 0, 0, 0});
  for (const Cell& c : p.truth.cells) {
    ASSERT_GE(c.quad, 0);
    ++recount[c.quad][3 - static_cast<int>(c.level)];
  }
  EXPECT_EQ(recount, p.truth.quad_counts);
  // Brute force over all quads for a sample of cells: the cell's quad is the only one
  // containing it.
  for (std::size_t i = 0; i < p.truth.cells.size(); i += 37) {
    const Cell& c = p.truth.cells[i];
    std::vector<int> hits;
    for (int q = 0; q < level.num_quads(); ++q)
      if (subdiv::quad_contains(g.hierarchy().quad_corners(px, k, q), c.pixel)) hits.push_back(q);
    ASSERT_EQ(hits.size(), 1u);
    EXPECT_EQ(hits[0], c.quad);
  }
}

TEST(Phantom, MaskIsTheLabelImageWithoutHolesAndRemovedParts) {
  const PhantomGenerator& g = generator();
  const int vs = label_of(g, "VS");
  const Phantom clean = g.generate(small_options(5, 1));
  const cv::Mat expected = (clean.labels > 0) & (clean.labels != vs);
  EXPECT_EQ(cv::countNonZero(expected != clean.mask), 0);
  EXPECT_NEAR(clean.truth.tissue_area_um2, cv::countNonZero(clean.mask) * 3.3 * 3.3, 1e-6);

  Artefacts cut = Artefacts::none();
  cut.tear = cut.missing_piece = true;
  const Phantom torn = g.generate(small_options(5, 1, cut));
  EXPECT_EQ(cv::countNonZero(torn.labels != clean.labels), 0);  // same anatomy
  const cv::Mat tissue = (torn.labels > 0) & (torn.labels != vs);
  const cv::Mat gone = tissue & ~torn.mask;
  EXPECT_EQ(cv::countNonZero(torn.mask & ~tissue), 0);
  const double gone_fraction = static_cast<double>(cv::countNonZero(gone)) / cv::countNonZero(tissue);
  EXPECT_GT(gone_fraction, 0.01);
  EXPECT_LT(gone_fraction, 0.25);
  // Removed tissue is slide background in the picture, and has no cells in the truth.
  EXPECT_GT(cv::mean(torn.image, gone)[1], 200);
  for (const Cell& c : torn.truth.cells)
    EXPECT_TRUE(torn.mask.at<uchar>(static_cast<int>(c.pixel.y()), static_cast<int>(c.pixel.x())) ||
                expected.at<uchar>(static_cast<int>(c.pixel.y()), static_cast<int>(c.pixel.x())) == 0);
  EXPECT_LT(torn.truth.cells.size(), clean.truth.cells.size());
}

TEST(Phantom, LabelImageAgreesWithTheCountingMesh) {
  // The label image is drawn from a coarser level than the counting mesh; both must give
  // the same regions up to boundary pixels.
  const PhantomGenerator& g = generator();
  const Phantom p = g.generate(small_options(8, 1));
  const int k = g.count_level();
  const Positions px = viz::to_pixels(g.hierarchy().positions(p.truth.m0_deformed_um, k), p.truth.pixel_map);
  std::vector<int> ids;
  for (const auto& r : g.atlas().regions) ids.push_back(r.id);
  const cv::Mat fine = viz::rasterize_regions(g.hierarchy().level(k), px, ids, p.labels.size());
  ASSERT_LT(p.truth.raster_level, k);
  for (int label = 1; label <= static_cast<int>(ids.size()); ++label)
    EXPECT_GT(viz::dice(fine, p.labels, label), 0.99) << "label " << label;
  EXPECT_LT(cv::countNonZero(fine != p.labels), 0.003 * cv::countNonZero(fine > 0));
}

TEST(Phantom, CellDensityIsPhysical) {
  const Phantom p = generator().generate(small_options(6, 1));
  const double density = p.truth.cells.size() / (p.truth.tissue_area_um2 * 1e-6);
  // 4000 per mm² less the sparser fibre tracts (0.6 of it, a small share of the area).
  EXPECT_GT(density, 3500);
  EXPECT_LT(density, 4200);
  PhantomOptions dense = small_options(6, 1);
  dense.cell_density_per_mm2 = 8000;
  const double ratio = static_cast<double>(generator().generate(dense).truth.cells.size()) / p.truth.cells.size();
  EXPECT_NEAR(ratio, 2.0, 0.15);
}

TEST(Phantom, DenseLayersArePackedAndTheirMarkersExpressThem) {
  // The test atlas's CB holds the Purkinje and granular layers (150-365 µm deep, 2,700 and
  // 6,400 cells per mm² against 4,000 elsewhere); a gene marking the granular layer
  // expresses in its cells whatever its responsive fraction.
  std::uint64_t marker = 0;
  for (std::uint64_t g = 1; g < 500 && !marker; ++g) {
    const Gene gene = make_gene(g, generator().facts());
    // A marker (appended last) whose other programmes are confined to regions other than CB.
    const bool elsewhere = std::all_of(gene.programmes.begin(), gene.programmes.end() - 1, [&](const Programme& p) {
      return !p.region_indices.empty() && p.region_indices[0] != label_of(generator(), "CB") - 1 &&
             p.kind != ProgrammeKind::kGradient;
    });
    if (marks_layer(gene, DenseLayer::kCerebellarGranule) && gene.programmes.back().amplitude > 0.7 && elsewhere)
      marker = g;
  }
  ASSERT_NE(marker, 0u);
  const Phantom p = generator().generate(small_options(3, marker));
  const int cb = label_of(generator(), "CB"), fibres = label_of(generator(), "fiber tracts");
  double cb_cells = 0, cb_expressing = 0, other_cells = 0, other_expressing = 0;
  for (const Cell& c : p.truth.cells) {
    const int l = p.labels.at<std::uint16_t>(static_cast<int>(c.pixel.y()), static_cast<int>(c.pixel.x()));
    if (l == fibres) continue;
    (l == cb ? cb_cells : other_cells) += 1;
    (l == cb ? cb_expressing : other_expressing) += c.level != ExpressionLevel::kNone;
  }
  const double cb_area = cv::countNonZero(p.labels == cb), other_area = cv::countNonZero((p.labels != cb) & (p.labels != fibres) & (p.mask > 0));
  EXPECT_GT(cb_cells / cb_area, 1.15 * other_cells / other_area);
  EXPECT_GT(cb_expressing / cb_cells, 0.3);
  EXPECT_GT(cb_expressing / cb_cells, other_expressing / other_cells + 0.2);
}

TEST(Phantom, ACropIsAPhantomOfItsOwn) {
  const Phantom full = generator().generate(small_options(4, busy_gene()));
  const cv::Rect rect = region_crop_rect(full, "CB", cv::Size(200, 150));
  const Phantom crop = crop_phantom(full, rect);
  EXPECT_EQ(fnv1a(crop.image), fnv1a(full.image(rect).clone()));
  std::size_t inside = 0;
  for (const Cell& c : full.truth.cells) inside += rect.contains(cv::Point(static_cast<int>(c.pixel.x()), static_cast<int>(c.pixel.y())));
  EXPECT_EQ(crop.truth.cells.size(), inside);
  long counted = 0;
  for (const auto& q : crop.truth.quad_counts) counted += q[0] + q[1] + q[2] + q[3];
  EXPECT_EQ(counted, static_cast<long>(inside));
  // The pixel map follows: a crop cell lies in its quad of the deformed mesh in crop pixels.
  const auto& level = generator().hierarchy().level(generator().count_level());
  const Positions px = viz::to_pixels(generator().hierarchy().positions(crop.truth.m0_deformed_um, generator().count_level()),
                                      crop.truth.pixel_map);
  for (std::size_t i = 0; i < crop.truth.cells.size(); i += 97) {
    const Cell& c = crop.truth.cells[i];
    std::array<Vec2, 4> corners;
    for (int k = 0; k < 4; ++k) corners[k] = px.row(level.quads[c.quad][k]).transpose();
    EXPECT_TRUE(subdiv::quad_contains(corners, c.pixel)) << i;
  }
  EXPECT_THROW(crop_phantom(full, cv::Rect(-1, 0, 10, 10)), Error);
  EXPECT_THROW(region_crop_rect(full, "no such region", cv::Size(10, 10)), Error);
}

TEST(Phantom, AGeneKeepsItsAnatomicalPatternAcrossMice) {
  const std::uint64_t gene = busy_gene();
  auto fractions = [&](std::uint64_t seed) {
    const Phantom p = generator().generate(small_options(seed, gene));
    std::vector<double> on(generator().facts().num_regions, 0), all(on.size(), 0);
    for (const Cell& c : p.truth.cells) {
      const int r = generator().atlas().region_index(generator().hierarchy().level(generator().count_level()).quad_regions[c.quad]);
      all[r] += 1;
      on[r] += c.level != ExpressionLevel::kNone;
    }
    for (std::size_t r = 0; r < on.size(); ++r) on[r] = all[r] > 0 ? on[r] / all[r] : 0;
    return on;
  };
  const std::vector<double> a = fractions(21), b = fractions(22);
  for (std::size_t r = 0; r < a.size(); ++r) EXPECT_NEAR(a[r], b[r], 0.08) << "region " << r;
}

TEST(Phantom, BadModeLosesAboutHalfTheBrainAndIsHeavilyContaminated) {
  const PhantomGenerator& g = generator();
  const int vs = label_of(g, "VS");
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const Phantom normal = g.generate(small_options(seed, 1, Artefacts{}));
    Artefacts bad_artefacts;
    bad_artefacts.bad = true;
    const Phantom bad = g.generate(small_options(seed, 1, bad_artefacts));
    const cv::Mat tissue = (bad.labels > 0) & (bad.labels != vs);
    const double kept = static_cast<double>(cv::countNonZero(bad.mask)) / cv::countNonZero(tissue);
    EXPECT_GT(kept, 0.3);
    EXPECT_LT(kept, 0.7);
    // Stained (dark-green) pixels off the tissue: contamination.
    auto stained_off_tissue = [](const Phantom& p) {
      cv::Mat channels[3];
      cv::split(p.image, channels);
      return cv::countNonZero((channels[1] < 200) & (p.labels == 0));
    };
    EXPECT_GT(stained_off_tissue(bad), 20 * std::max(1, stained_off_tissue(normal)));
    EXPECT_TRUE(truth_to_json(bad)["bad"].get<bool>());
  }
}

TEST(Phantom, TruthJsonHasTheDocumentedKeys) {
  const Phantom p = generator().generate(small_options(7, 3, Artefacts::all()));
  const nlohmann::json j = truth_to_json(p, "x.png");
  for (const char* key : {"format", "version", "section", "atlas", "seed", "gene_seed", "image", "pixel_map", "affine",
                          "warp", "m0", "mask", "regions", "gene", "artefacts", "bad", "stain_strength", "levels",
                          "cells", "quad_counts"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["cells"]["x"].size(), p.truth.cells.size());
  EXPECT_EQ(j["m0"]["deformed_px"].size(), static_cast<std::size_t>(generator().atlas().mesh.num_vertices()));
  long listed = 0;
  for (const auto& c : j["quad_counts"]["counts"]) listed += c[0].get<int>() + c[1].get<int>() + c[2].get<int>() + c[3].get<int>();
  EXPECT_EQ(listed, static_cast<long>(p.truth.cells.size()));
  // The pixel map sends the deformed M0 onto the listed pixel positions.
  const Vec2 first(j["m0"]["deformed_um"][0][0].get<double>(), j["m0"]["deformed_um"][0][1].get<double>());
  const Vec2 first_px = p.truth.pixel_map(first);
  EXPECT_NEAR(first_px.x(), j["m0"]["deformed_px"][0][0].get<double>(), 1e-9);
}

TEST(Phantom, WritesFilesAndALibrary) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "geneatlas_phantom_test";
  std::filesystem::remove_all(dir);
  LibraryOptions library;
  library.genes = 2;
  const auto manifest = write_library(generator(), small_options(1, 1), library, dir);
  std::ifstream in(manifest);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("file,gene,section", 0), 0u);
  int rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    const std::string file = line.substr(0, line.find(','));
    const cv::Mat image = cv::imread((dir / file).string());
    EXPECT_FALSE(image.empty()) << file;
  }
  EXPECT_EQ(rows, 2);
  EXPECT_THROW(write_phantom(generator().generate(small_options(1, 1)), dir / "no" / "such.png", dir / "t.json"), Error);
  std::filesystem::remove_all(dir);
}

TEST(PhantomOnDefaultAtlas, EverySectionMakesAConsistentPhantom) {
  std::vector<atlas::Atlas> sections;
  try {
    sections = atlas::default_atlas_set();
  } catch (const Error&) {
    GTEST_SKIP() << "this build embeds no default atlas";
  }
  for (const atlas::Atlas& section : sections) {
    const PhantomGenerator g(section);
    PhantomOptions options = small_options(section.section, 7, Artefacts::all());
    options.pixel_size_um = 6.6;  // a quarter of the pixels: this checks geometry, not looks
    const Phantom p = g.generate(options);
    std::vector<std::array<int, 4>> recount(p.truth.quad_counts.size(), {0, 0, 0, 0});
    for (const Cell& c : p.truth.cells) ++recount[c.quad][3 - static_cast<int>(c.level)];
    EXPECT_EQ(recount, p.truth.quad_counts) << section.name;
    const double density = p.truth.cells.size() / (p.truth.tissue_area_um2 * 1e-6);
    EXPECT_GT(density, 3000) << section.name;
    EXPECT_LT(density, 4300) << section.name;
    EXPECT_EQ(cv::countNonZero(p.mask & (p.labels == 0)), 0) << section.name;
    // The tissue stays clear of the image border.
    EXPECT_EQ(cv::countNonZero(p.labels.row(0)) + cv::countNonZero(p.labels.row(p.labels.rows - 1)) +
                  cv::countNonZero(p.labels.col(0)) + cv::countNonZero(p.labels.col(p.labels.cols - 1)),
              0)
        << section.name;
  }
}

TEST(Artefacts, ParseAndPrint) {
  EXPECT_EQ(Artefacts::parse("none", 1).to_string(), "none");
  EXPECT_EQ(Artefacts::parse("tear,dust", 1).to_string(), "dust,tear");
  EXPECT_EQ(Artefacts::parse("all", 1).to_string(), "illumination,dust,stains,bubbles,tear,missing");
  EXPECT_THROW(Artefacts::parse("dust,smudge", 1), Error);
  EXPECT_EQ(Artefacts::random(5).to_string(), Artefacts::random(5).to_string());
}

}  // namespace
}  // namespace geneatlas::phantom
