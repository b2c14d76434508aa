// Encoding size and speed of per-quad counts, and database cost per gene image, on
// synthetic counts shaped like a real section at level 5: about 2 cells per quad (4,000
// cells/mm², ~24 µm quads), expression in spatially coherent patches covering a quarter
// of the section. The real figures from phantom images come from the demo.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>

#include "geneatlas/store/database.h"
#include "geneatlas/store/encoding.h"
#include "geneatlas/store/hash.h"

namespace geneatlas::store {
namespace {

constexpr int kLevel0Quads = 100;  // about the default atlas's M0 (102,400 level-5 quads)

CountGrid section_like(unsigned seed) {
  std::mt19937 rng(seed);
  std::poisson_distribution<int> none(2.0), expressing(1.5);
  std::bernoulli_distribution patch(0.25);
  CountGrid g{kFineLevel, std::vector<CellCounts>(static_cast<std::size_t>(kLevel0Quads) << (2 * kFineLevel))};
  // Patches are level-2 blocks (64 level-5 quads), so expression is coherent in space.
  const std::size_t block = 64;
  for (std::size_t first = 0; first < g.quads.size(); first += block) {
    const bool expressed = patch(rng);
    const int level = static_cast<int>(rng() % 3);
    for (std::size_t q = first; q < first + block; ++q) {
      g.quads[q][3] = none(rng);
      if (expressed) g.quads[q][level] = expressing(rng);
    }
  }
  return g;
}

void BM_EncodeLevel5(benchmark::State& state) {
  const CountGrid g = section_like(1);
  std::size_t bytes = 0;
  for (auto _ : state) bytes = encode_counts(g).size();
  state.counters["bytes"] = static_cast<double>(bytes);
  state.counters["bytes_per_quad"] = static_cast<double>(bytes) / g.quads.size();
}
BENCHMARK(BM_EncodeLevel5)->Unit(benchmark::kMillisecond);

void BM_DecodeLevel5(benchmark::State& state) {
  const auto bytes = encode_counts(section_like(2));
  for (auto _ : state) benchmark::DoNotOptimize(decode_counts(bytes));
}
BENCHMARK(BM_DecodeLevel5)->Unit(benchmark::kMillisecond);

// A database of `state.range(0)` gene images: bytes per image on disk, all levels.
void BM_DatabaseBytesPerImage(benchmark::State& state) {
  const auto dir = std::filesystem::temp_directory_path() / "geneatlas_store_bench";
  const int images = static_cast<int>(state.range(0));
  atlas::Atlas section;
  section.section = 1;
  section.name = "bench grid";
  section.regions.push_back({0, "region", "R", "#808080", {}, {}});
  section.mesh.vertices.resize(11 * 11, 2);
  for (int j = 0; j <= 10; ++j)
    for (int i = 0; i <= 10; ++i) section.mesh.vertices.row(j * 11 + i) << i, j;
  for (int j = 0; j < 10; ++j)
    for (int i = 0; i < 10; ++i) section.mesh.quads.push_back({j * 11 + i, j * 11 + i + 1, (j + 1) * 11 + i + 1, (j + 1) * 11 + i});
  section.mesh.quad_regions.assign(100, 0);
  for (int i = 0; i < 10; ++i) {
    section.mesh.crease_edges.push_back({i, i + 1});
    section.mesh.crease_edges.push_back({110 + i, 110 + i + 1});
    section.mesh.crease_edges.push_back({i * 11, (i + 1) * 11});
    section.mesh.crease_edges.push_back({i * 11 + 10, (i + 1) * 11 + 10});
  }
  section.mesh.crease_vertices = {0, 10, 110, 120};
  double per_image = 0, level5 = 0;
  for (auto _ : state) {
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const auto file = dir / "bench.db";
    {
      Database db = Database::open(file, OpenMode::read_write);
      db.add_section(section);
      for (int i = 0; i < images; ++i) {
        ImageEntry e;
        e.path = "gene" + std::to_string(i) + ".png";
        e.sha256 = sha256_hex(std::span(reinterpret_cast<const std::uint8_t*>(e.path.data()), e.path.size()));
        e.gene = "Gene" + std::to_string(i);
        e.section = 1;
        e.status = ImageStatus::ok;
        e.counts = section_like(100 + i);
        const auto id = db.add_image(e);
        level5 += static_cast<double>(db.counts_bytes(id, kFineLevel));
      }
    }  // closing checkpoints the WAL into the file
    per_image = static_cast<double>(std::filesystem::file_size(file)) / images;
  }
  state.counters["file_bytes_per_image"] = per_image;
  state.counters["level5_blob_bytes"] = level5 / images / static_cast<double>(state.iterations());
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_DatabaseBytesPerImage)->Arg(50)->Iterations(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace geneatlas::store

BENCHMARK_MAIN();
