#include "geneatlas/query/region.h"

#include <algorithm>
#include <cctype>
#include <numeric>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::query {
namespace {

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

std::string section_label(const atlas::Atlas& atlas) {
  return atlas.section > 0 ? fmt::format("section {}", atlas.section)
                           : fmt::format("atlas \"{}\"", atlas.name);
}

}  // namespace

Runs merge_runs(Runs runs) {
  std::sort(runs.begin(), runs.end(),
            [](const QuadRange& a, const QuadRange& b) { return a.first < b.first; });
  Runs out;
  for (const QuadRange& r : runs) {
    if (r.count <= 0) continue;
    if (!out.empty() && r.first <= out.back().first + out.back().count) {
      const std::int64_t end = std::max(out.back().first + out.back().count, r.first + r.count);
      out.back().count = end - out.back().first;
    } else {
      out.push_back(r);
    }
  }
  return out;
}

Runs intersect_runs(const Runs& a, const Runs& b) {
  Runs out;
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const std::int64_t a_end = a[i].first + a[i].count, b_end = b[j].first + b[j].count;
    const std::int64_t first = std::max(a[i].first, b[j].first);
    const std::int64_t end = std::min(a_end, b_end);
    if (first < end) out.push_back({first, end - first});
    if (a_end < b_end) ++i; else ++j;
  }
  return out;
}

std::int64_t run_quads(const Runs& runs) {
  std::int64_t n = 0;
  for (const QuadRange& r : runs) n += r.count;
  return n;
}

Runs finest_runs(const QuadSet& set, int num_level0_quads, const std::string& what) {
  if (set.level < 0 || set.level > kFinestLevel)
    throw Error(fmt::format("{}: level {} is outside 0..{}", what, set.level, kFinestLevel));
  const std::int64_t n = quads_at_level(num_level0_quads, set.level);
  const int shift = 2 * (kFinestLevel - set.level);
  Runs runs;
  runs.reserve(set.quads.size());
  for (std::int64_t q : set.quads) {
    if (q < 0 || q >= n)
      throw Error(fmt::format("{}: quad {} is outside level {}, which has quads 0..{}", what, q,
                              set.level, n - 1));
    runs.push_back({q << shift, std::int64_t{1} << shift});
  }
  return merge_runs(std::move(runs));
}

std::vector<int> regions_named(const atlas::Atlas& atlas, const std::string& name) {
  if (const atlas::Region* r = atlas.find_region(name);
      r && (iequals(r->name, name) || iequals(r->acronym, name)))
    return {r->id};
  std::vector<int> ids;
  for (const atlas::Region& r : atlas.regions)
    for (const atlas::OntologyStructure& s : r.covers)
      if (iequals(s.name, name) || iequals(s.acronym, name)) {
        ids.push_back(r.id);
        break;
      }
  if (ids.empty())
    throw Error(fmt::format("{} has no region named \"{}\"", section_label(atlas), name));
  return ids;
}

Runs resolve_region(const atlas::Atlas& atlas, std::span<const std::string> names,
                    std::span<const QuadSet> painted) {
  if (names.empty() && painted.empty())
    throw Error("query: give a region name or a painted set of quads");
  const int n0 = atlas.mesh.num_quads();
  const int level0_run = 1 << (2 * kFinestLevel);
  Runs named;
  for (const std::string& name : names) {
    const std::vector<int> ids = regions_named(atlas, name);
    for (int q = 0; q < n0; ++q)
      if (std::find(ids.begin(), ids.end(), atlas.mesh.quad_regions[q]) != ids.end())
        named.push_back({std::int64_t{q} * level0_run, level0_run});
  }
  named = merge_runs(std::move(named));
  Runs paint;
  for (std::size_t i = 0; i < painted.size(); ++i) {
    const std::string what = fmt::format("painted set {} (level {})", i + 1, painted[i].level);
    if (painted[i].quads.empty()) throw Error(fmt::format("{}: no quads are painted", what));
    const Runs r = finest_runs(painted[i], n0, what);
    paint.insert(paint.end(), r.begin(), r.end());
  }
  paint = merge_runs(std::move(paint));
  if (names.empty()) return paint;
  if (painted.empty()) {
    if (named.empty())
      throw Error(fmt::format("{}: the named regions have no quads", section_label(atlas)));
    return named;
  }
  Runs both = intersect_runs(named, paint);
  if (both.empty())
    throw Error(fmt::format("{}: the painted quads lie outside the named regions",
                            section_label(atlas)));
  return both;
}

std::vector<std::int32_t> region_grouped_order(const atlas::Atlas& atlas) {
  const std::vector<int>& region = atlas.mesh.quad_regions;
  std::vector<std::int32_t> order(region.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::int32_t a, std::int32_t b) { return region[a] < region[b]; });
  return order;
}

}  // namespace geneatlas::query
