#include "geneatlas/query/region.h"

#include <random>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "query/fixtures.h"

namespace geneatlas::query {
namespace {

std::set<std::int64_t> as_set(const Runs& runs) {
  std::set<std::int64_t> s;
  for (const QuadRange& r : runs)
    for (std::int64_t q = r.first; q < r.first + r.count; ++q) s.insert(q);
  return s;
}

void expect_canonical(const Runs& runs) {
  for (std::size_t i = 0; i < runs.size(); ++i) {
    EXPECT_GT(runs[i].count, 0);
    if (i > 0) {
      EXPECT_GT(runs[i].first, runs[i - 1].first + runs[i - 1].count);  // not adjacent
    }
  }
}

TEST(Runs, MergeAndIntersectAgreeWithSets) {
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> start(0, 60), length(0, 6), count(0, 8);
  for (int trial = 0; trial < 2000; ++trial) {
    Runs a, b;
    for (int i = count(rng); i > 0; --i) a.push_back({start(rng), length(rng)});
    for (int i = count(rng); i > 0; --i) b.push_back({start(rng), length(rng)});
    const Runs ma = merge_runs(a), mb = merge_runs(b);
    expect_canonical(ma);
    EXPECT_EQ(as_set(ma), as_set(a));
    std::set<std::int64_t> both;
    const auto sa = as_set(a), sb = as_set(b);
    std::set_intersection(sa.begin(), sa.end(), sb.begin(), sb.end(), std::inserter(both, both.end()));
    const Runs inter = intersect_runs(ma, mb);
    EXPECT_EQ(as_set(inter), both);
    EXPECT_EQ(run_quads(inter), static_cast<std::int64_t>(both.size()));
  }
}

TEST(FinestRuns, QuadsCoverTheirLevel5Subtrees) {
  const Runs r = finest_runs({3, {5, 4, 63}}, 1, "set");
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].first, 4 * 16);
  EXPECT_EQ(r[0].count, 32);  // quads 4 and 5 are adjacent
  EXPECT_EQ(r[1].first, 63 * 16);
  EXPECT_EQ(r[1].count, 16);
  EXPECT_EQ(run_quads(finest_runs({5, {7, 7, 7}}, 2, "set")), 1);
  EXPECT_THROW(finest_runs({6, {0}}, 1, "set"), Error);
  EXPECT_THROW(finest_runs({-1, {0}}, 1, "set"), Error);
  EXPECT_THROW(finest_runs({1, {8}}, 2, "set"), Error);  // level 1 of 2 quads has 0..7
  EXPECT_THROW(finest_runs({1, {-1}}, 2, "set"), Error);
}

TEST(RegionsNamed, NameAcronymCaseAndCoveredStructures) {
  const atlas::Atlas a = test::strip_atlas({0, 1, 2, 1});
  EXPECT_THAT(regions_named(a, "region 1"), testing::ElementsAre(1));
  EXPECT_THAT(regions_named(a, "r2"), testing::ElementsAre(2));
  EXPECT_THAT(regions_named(a, "REGION 0"), testing::ElementsAre(0));
  EXPECT_THAT(regions_named(a, "structure 0"), testing::ElementsAre(0, 2));  // covered by two
  EXPECT_THAT(regions_named(a, "s1"), testing::ElementsAre(1));
  try {
    regions_named(a, "thalamus");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr("section 3 has no region named \"thalamus\""));
  }
}

TEST(ResolveRegion, NamesPaintingAndTheirIntersection) {
  const atlas::Atlas a = test::strip_atlas({0, 1, 2, 1});
  const std::vector<std::string> r1{"R1"};
  EXPECT_EQ(as_set(resolve_region(a, r1, {})), as_set({{1024, 1024}, {3072, 1024}}));
  const std::vector<std::string> r01{"R0", "R1"};
  EXPECT_EQ(run_quads(resolve_region(a, r01, {})), 3 * 1024);
  // Painting at level 1 (quads 4..7 are level-0 quad 1) and level 5, a cut through quad 2.
  const std::vector<QuadSet> paint{{1, {3, 4}}, {5, {2048, 2049, 3100}}};
  EXPECT_EQ(as_set(resolve_region(a, {}, paint)),
            as_set({{768, 512}, {2048, 2}, {3100, 1}}));
  // Both: the painted part of the named regions.
  EXPECT_EQ(as_set(resolve_region(a, r1, paint)), as_set({{1024, 256}, {3100, 1}}));
}

TEST(ResolveRegion, ClearErrors) {
  const atlas::Atlas a = test::strip_atlas({0, 1});
  const std::vector<std::string> r0{"R0"}, unknown{"nowhere"};
  EXPECT_THROW(resolve_region(a, {}, {}), Error);
  EXPECT_THROW(resolve_region(a, unknown, {}), Error);
  const std::vector<QuadSet> empty{{2, {}}};
  try {
    resolve_region(a, {}, empty);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr("no quads are painted"));
  }
  const std::vector<QuadSet> in_r1{{0, {1}}};
  try {
    resolve_region(a, r0, in_r1);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr("outside the named regions"));
  }
}

}  // namespace
}  // namespace geneatlas::query
