#include "geneatlas/phantom/expression.h"

#include <algorithm>
#include <set>

#include <gtest/gtest.h>

#include "ellipse_atlas.h"
#include "geneatlas/phantom/phantom.h"

namespace geneatlas::phantom {
namespace {

Gene one_programme(Programme p) {
  Gene gene;
  gene.programmes = {std::move(p)};
  return gene;
}

TEST(ExpressionLevel, FollowsPropensity) {
  Gene gene;
  gene.responsive_fraction = 1;
  EXPECT_EQ(expression_level(gene, 0.0, 0.0, 0.0), ExpressionLevel::kNone);
  EXPECT_EQ(expression_level(gene, 0.1, 0.0, 0.0), ExpressionLevel::kNone);
  EXPECT_EQ(expression_level(gene, 0.25, 0.0, 0.0), ExpressionLevel::kLow);
  EXPECT_EQ(expression_level(gene, 0.5, 0.0, 0.0), ExpressionLevel::kMedium);
  EXPECT_EQ(expression_level(gene, 0.9, 0.0, 0.0), ExpressionLevel::kHigh);
  EXPECT_EQ(expression_level(gene, 0.5, 2.0, 0.0), ExpressionLevel::kHigh);  // a strong cell
  gene.responsive_fraction = 0.5;
  EXPECT_EQ(expression_level(gene, 0.9, 0.0, 0.7), ExpressionLevel::kNone);  // an unresponsive cell
}

TEST(Propensity, LaminarBandFollowsCorticalDepth) {
  Programme p;
  p.kind = ProgrammeKind::kLaminar;
  p.amplitude = 1;
  p.region_indices = {0};
  p.depth_min_um = 300;
  p.depth_max_um = 420;
  const Gene gene = one_programme(p);
  auto at_depth = [&](double d, int region = 0) {
    AnatomicalPoint a;
    a.region_index = region;
    a.cortical_depth_um = d;
    return propensity(gene, a, 0);
  };
  EXPECT_NEAR(at_depth(360), 1.0, 1e-12);
  EXPECT_EQ(at_depth(100), 0.0);
  EXPECT_EQ(at_depth(600), 0.0);
  EXPECT_GT(at_depth(300), 0.3);  // soft edges
  EXPECT_LT(at_depth(300), 0.7);
  EXPECT_EQ(at_depth(360, 1), 0.0);  // only in the cortex region
}

TEST(Propensity, GradientHotspotAndSparse) {
  Programme ramp;
  ramp.kind = ProgrammeKind::kGradient;
  ramp.amplitude = 1;
  ramp.direction = Vec2(1, 0);
  ramp.ramp_start = 0;
  ramp.ramp_end = 100;
  AnatomicalPoint a;
  a.region_index = 0;
  double last = -1;
  for (double x = -50; x <= 150; x += 10) {
    a.atlas_um = Vec2(x, 7);
    const double v = propensity(one_programme(ramp), a, 0);
    EXPECT_GE(v, last);
    last = v;
  }
  EXPECT_EQ(last, 1.0);

  Programme spot;
  spot.kind = ProgrammeKind::kHotspot;
  spot.amplitude = 0.9;
  spot.centre = Vec2(10, 20);
  spot.radius_um = 50;
  a.atlas_um = spot.centre;
  EXPECT_NEAR(propensity(one_programme(spot), a, 0), 0.9, 1e-12);
  a.atlas_um = spot.centre + Vec2(200, 0);
  EXPECT_LT(propensity(one_programme(spot), a, 0), 0.01);

  Programme sparse;
  sparse.kind = ProgrammeKind::kSparse;
  sparse.amplitude = 1;
  sparse.fraction = 0.05;
  int on = 0;
  for (std::uint64_t key = 0; key < 20000; ++key) on += propensity(one_programme(sparse), a, mix64(key)) > 0;
  EXPECT_NEAR(on / 20000.0, 0.05, 0.006);
}

TEST(MakeGene, EveryProgrammeKindOccursAndSeedsAreDeterministic) {
  const PhantomGenerator generator(test::ellipse_atlas(), 2);
  std::set<ProgrammeKind> kinds;
  int mixes = 0;
  for (std::uint64_t seed = 1; seed <= 300; ++seed) {
    const Gene gene = make_gene(seed, generator.facts());
    for (const Programme& p : gene.programmes) kinds.insert(p.kind);
    mixes += gene.programmes.size() > 1;
    EXPECT_EQ(to_json(gene, generator.facts().region_acronyms),
              to_json(make_gene(seed, generator.facts()), generator.facts().region_acronyms));
  }
  EXPECT_EQ(kinds.size(), 8u);  // the six programmes, absent, and layer (the test atlas has CB)
  EXPECT_GT(mixes, 60);
}

TEST(MakeGene, PicksRegionsByNameWhateverTheirOrderInTheTable) {
  atlas::Atlas shuffled = test::ellipse_atlas();
  std::reverse(shuffled.regions.begin(), shuffled.regions.end());
  const PhantomGenerator a(test::ellipse_atlas(), 2), b(shuffled, 2);
  int differences = 0;
  for (std::uint64_t seed = 1; seed <= 100; ++seed)
    differences += to_json(make_gene(seed, a.facts()), a.facts().region_acronyms) !=
                   to_json(make_gene(seed, b.facts()), b.facts().region_acronyms);
  EXPECT_EQ(differences, 0);
}

}  // namespace
}  // namespace geneatlas::phantom
