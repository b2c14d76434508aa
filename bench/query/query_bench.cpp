// Query latency on the default atlas's section 6 at level 5 with synthetic genes
// (synthetic_section.h), one core:
// full scan against exact multi-resolution search for
//   (a) a uniform target (high) over the thalamus,
//   (b) a painted hot spot (high in a disc at the thalamus's lower-left, none elsewhere),
//   (c) genes similar to a cortical-layer gene over the isocortex,
// with 110 and 30,000 genes, read from packed memory-mapped files (generated on the first
// run into --data, default ./query_bench_data). Prints a table with medians, ratios, the
// memory-bandwidth floors of a full scan (bytes it must read, sparse and one byte per quad,
// / streaming-read bandwidth measured here), bytes read per query and peak RSS.
//
//   query_bench [--genes=110,30000] [--data=DIR] [--multi-only] [--store] [--benchmark_... flags]
// --multi-only runs no full scan (neither the check nor the timing), so that the peak RSS
// printed is that of the multi-resolution search alone. --store reads the genes from a
// SQLite expression database instead (generated through the store's API, one ok image per
// gene, query summaries stored), through query::DatabaseStore as `geneatlas query` and the
// server do.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numeric>
#include <sstream>

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/query/packed_file.h"
#include "geneatlas/query/query.h"
#include "geneatlas/query/store_source.h"
#include "geneatlas/store/hash.h"
#include "synthetic_section.h"

namespace geneatlas::query::bench {
namespace {

using Clock = std::chrono::steady_clock;

struct Library {
  int genes = 0;
  bool with_counts = false;
  std::filesystem::path file;
  std::unique_ptr<PackedFileSource> packed;  // one of these two holds the data
  std::unique_ptr<DatabaseStore> database;
  const ExpressionSource* source = nullptr;
};

std::unique_ptr<PackedFileSource> open_or_generate(const SyntheticSection& section, const std::filesystem::path& file,
                                                   int genes, bool with_counts) {
  const atlas::Atlas& atlas = section.atlas;
  try {
    auto source = std::make_unique<PackedFileSource>(atlas, file);
    if (source->num_genes() == genes) return source;
  } catch (const geneatlas::Error&) {  // absent or unreadable: generate it
  }
  std::filesystem::create_directories(file.parent_path());
  std::vector<std::string> names;
  for (int g = 0; g < genes; ++g) names.push_back(synthetic_gene_name(g));
  const auto start = Clock::now();
  {
    PackedFileWriter writer(file, atlas, names, {0, 1, 2}, with_counts);
    std::vector<QuadCounts> finest;
    for (int g = 0; g < genes; ++g) {
      synthetic_gene(section, g, finest);
      writer.write(g, finest);
      if ((g + 1) % 2000 == 0) fmt::print(stderr, "  {} / {} genes\n", g + 1, genes);
    }
    writer.finish();
    fmt::print(stderr, "generated {} ({:.2f} GB) in {:.0f} s\n", file.string(), writer.file_bytes() / 1e9,
               std::chrono::duration<double>(Clock::now() - start).count());
  }
  return std::make_unique<PackedFileSource>(atlas, file);
}

// A database of `genes` synthetic genes at the section, one ok image each, with the query
// summaries stored so that it opens without reading level 5.
std::unique_ptr<DatabaseStore> open_or_generate_database(const SyntheticSection& section,
                                                         const std::filesystem::path& file, int genes) {
  try {
    auto store = std::make_unique<DatabaseStore>(file);
    if (store->section(kSection).num_genes() == genes) return store;
  } catch (const geneatlas::Error&) {  // absent or unreadable: generate it
  }
  std::filesystem::create_directories(file.parent_path());
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(file.string() + suffix);
  const auto start = Clock::now();
  {
    store::Database db = store::Database::open(file, store::OpenMode::read_write);
    db.add_section(section.atlas);
    std::vector<QuadCounts> finest;
    for (int g = 0; g < genes; ++g) {
      synthetic_gene(section, g, finest);
      store::ImageEntry e;
      e.gene = synthetic_gene_name(g);
      e.path = e.gene + ".png";
      e.sha256 = store::sha256_hex({reinterpret_cast<const std::uint8_t*>(e.path.data()), e.path.size()});
      e.section = kSection;
      e.status = store::ImageStatus::ok;
      e.fit_error = 0.01;
      store::CountGrid grid{store::kFineLevel, std::vector<store::CellCounts>(finest.size())};
      for (std::size_t q = 0; q < finest.size(); ++q)
        grid.quads[q] = {finest[q].high, finest[q].medium, finest[q].low, finest[q].none};
      e.counts = std::move(grid);
      db.add_image(e);
      if ((g + 1) % 1000 == 0) fmt::print(stderr, "  {} / {} genes\n", g + 1, genes);
    }
    store_query_summaries(db);
  }
  fmt::print(stderr, "generated {} ({:.2f} GB) in {:.0f} s\n", file.string(), std::filesystem::file_size(file) / 1e9,
             std::chrono::duration<double>(Clock::now() - start).count());
  return std::make_unique<DatabaseStore>(file);
}

// Streaming read bandwidth of one core: the best of several sums over a 512 MiB buffer.
double read_bandwidth() {
  const std::size_t n = (std::size_t{1} << 29) / sizeof(std::uint64_t);
  std::vector<std::uint64_t> buffer(n);
  std::iota(buffer.begin(), buffer.end(), 0);
  double best = 0;
  for (int pass = 0; pass < 5; ++pass) {
    const auto start = Clock::now();
    std::uint64_t s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    for (std::size_t i = 0; i < n; i += 4) {
      s0 += buffer[i];
      s1 += buffer[i + 1];
      s2 += buffer[i + 2];
      s3 += buffer[i + 3];
    }
    benchmark::DoNotOptimize(s0 + s1 + s2 + s3);
    best = std::max(best, n * sizeof(std::uint64_t) / std::chrono::duration<double>(Clock::now() - start).count());
  }
  return best;
}

std::string proc_status(const char* key) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key, 0) == 0) {
      std::istringstream fields(line.substr(std::strlen(key) + 1));
      long kb = 0;
      fields >> kb;
      return fmt::format("{:.0f} MB", kb / 1024.0);
    }
  return "?";
}

struct Case {
  std::string label;  // "(a) uniform, thalamus"
  Query query;
};

double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Wall-clock and thread CPU time per query: on a shared machine the wall clock also counts
// time the benchmark was not running.
struct Record {
  std::vector<double> ms, cpu_ms;
  QueryStats stats;
  std::vector<Match> matches;
};

// A disc of level-5 quads at the lower-left (anterior, ventral) part of the thalamus.
PaintedTarget thalamus_hot_spot(const SyntheticSection& section) {
  const atlas::Atlas& atlas = section.atlas;
  const int thalamus = atlas.find_region("thalamus")->id;
  float x_min = 1e9f, y_min = 1e9f, x_max = -1e9f, y_max = -1e9f;
  for (std::size_t q = 0; q < section.x.size(); ++q)
    if (atlas.mesh.quad_regions[q >> 10] == thalamus) {
      x_min = std::min(x_min, section.x[q]), x_max = std::max(x_max, section.x[q]);
      y_min = std::min(y_min, section.y[q]), y_max = std::max(y_max, section.y[q]);
    }
  const float cx = x_min + 0.25f * (x_max - x_min), cy = y_min + 0.3f * (y_max - y_min);
  const float r = 0.3f * std::min(x_max - x_min, y_max - y_min);
  PaintStroke spot{{kFinestLevel, {}}, Level::high};
  for (std::size_t q = 0; q < section.x.size(); ++q)
    if ((section.x[q] - cx) * (section.x[q] - cx) + (section.y[q] - cy) * (section.y[q] - cy) < r * r)
      spot.quads.quads.push_back(static_cast<std::int64_t>(q));
  return PaintedTarget{{spot}, Level::none};
}

std::vector<Case> cases(const SyntheticSection& section, bool with_chi2) {
  int layer_gene = 0;
  std::vector<QuadCounts> finest;
  while (synthetic_gene(section, layer_gene, finest) != Pattern::layer) ++layer_gene;
  std::vector<Case> out;
  for (Norm norm : {Norm::l1, Norm::chi2}) {
    if (norm == Norm::chi2 && !with_chi2) continue;
    const char* n = norm == Norm::l1 ? "l1" : "chi2";
    Query a;
    a.regions = {"thalamus"};
    a.target = UniformTarget{Level::high};
    a.norm = norm;
    out.push_back({fmt::format("(a) uniform high, thalamus, {}", n), a});
    Query b = a;
    b.target = thalamus_hot_spot(section);
    out.push_back({fmt::format("(b) painted hot spot, thalamus, {}", n), b});
    Query c = a;
    c.regions = {"isocortex"};
    c.target = GeneTarget{synthetic_gene_name(layer_gene)};
    out.push_back({fmt::format("(c) like {}, isocortex, {}", synthetic_gene_name(layer_gene), n), c});
  }
  return out;
}

std::vector<int> parse_args(int& argc, char** argv, std::filesystem::path& data, bool& multi_only, bool& from_store) {
  std::vector<int> genes{110, 30000};
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--genes=", 0) == 0) {
      genes.clear();
      std::istringstream list(arg.substr(8));
      for (std::string item; std::getline(list, item, ',');) genes.push_back(std::stoi(item));
    } else if (arg == "--multi-only") {
      multi_only = true;
    } else if (arg == "--store") {
      from_store = true;
    } else if (arg.rfind("--data=", 0) == 0) {
      data = arg.substr(7);
    } else {
      argv[kept++] = argv[i];
    }
  }
  argc = kept;
  return genes;
}

}  // namespace
}  // namespace geneatlas::query::bench

int main(int argc, char** argv) {
  using namespace geneatlas::query;
  using namespace geneatlas::query::bench;
  std::filesystem::path data = "query_bench_data";
  bool multi_only = false, from_store = false;
  const std::vector<int> gene_counts = parse_args(argc, argv, data, multi_only, from_store);
  benchmark::Initialize(&argc, argv);
  const auto setup = Clock::now();
  const SyntheticSection section = synthetic_section();
  fmt::print(stderr, "section {} at level 5: {} level-5 quads, set up in {:.1f} s\n", kSection, section.x.size(),
             std::chrono::duration<double>(Clock::now() - setup).count());

  std::vector<std::unique_ptr<Library>> libraries;
  for (int genes : gene_counts) {
    auto lib = std::make_unique<Library>();
    lib->genes = genes;
    if (from_store) {
      lib->with_counts = true;  // the store keeps every count
      lib->file = data / fmt::format("synthetic_s{}_genes{}.db", kSection, genes);
      const auto open_start = Clock::now();
      lib->database = open_or_generate_database(section, lib->file, genes);
      lib->source = &lib->database->section(kSection);
      fmt::print(stderr, "opened section {} of {} in {:.1f} s\n", kSection, lib->file.string(),
                 std::chrono::duration<double>(Clock::now() - open_start).count());
    } else {
      lib->with_counts = genes <= 1000;  // counts take 8 bytes per level-5 quad
      lib->file = data / fmt::format("synthetic_v4_s{}_genes{}{}.pack", kSection, genes, lib->with_counts ? "_counts" : "");
      lib->packed = open_or_generate(section, lib->file, genes, lib->with_counts);
      lib->source = lib->packed.get();
    }
    fmt::print(stderr, "opened {}: RSS {} (anonymous {})\n", lib->file.string(), proc_status("VmRSS:"), proc_status("RssAnon:"));
    libraries.push_back(std::move(lib));
  }
  const double bandwidth = read_bandwidth();
  // Peak RSS from here on: that of the queries, not of the bandwidth buffer (freed).
  std::ofstream("/proc/self/clear_refs") << "5";
  const std::vector<Case> all_cases = cases(section, true);

  std::map<std::string, Record> records;
  for (const auto& lib : libraries) {
    for (const Case& c : all_cases) {
      if (c.query.norm == Norm::chi2 && !lib->with_counts) continue;
      // Both engines must agree before anything is timed.
      Query full = c.query, multi = c.query;
      full.exhaustive = true;
      const QueryResult rm = run_query(*lib->source, multi);
      const QueryResult rf = multi_only ? rm : run_query(*lib->source, full);
      bool same = rf.matches.size() == rm.matches.size();
      for (std::size_t i = 0; same && i < rf.matches.size(); ++i)
        same = rf.matches[i].gene == rm.matches[i].gene && rf.matches[i].error == rm.matches[i].error;
      if (!same) {
        fmt::print(stderr, "MISMATCH between full scan and multi-resolution: {} genes, {}\n", lib->genes, c.label);
        return 1;
      }
      for (const auto& [engine, query] : {std::pair{"full", full}, std::pair{"multi", multi}}) {
        if (multi_only && query.exhaustive) continue;
        const std::string name = fmt::format("{} genes/{}/{}", lib->genes, c.label, engine);
        Record* record = &records[name];
        const ExpressionSource* source = lib->source;
        const bool slow = from_store || (query.exhaustive && (lib->genes > 1000 || query.norm == Norm::chi2));
        benchmark::RegisterBenchmark(name.c_str(), [record, source, query](benchmark::State& state) {
          for (auto _ : state) {
            const auto start = Clock::now();
            const double cpu_start = thread_cpu_ms();
            QueryResult r = run_query(*source, query);
            record->cpu_ms.push_back(thread_cpu_ms() - cpu_start);
            record->ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
            record->stats = r.stats;
            record->matches = std::move(r.matches);
            benchmark::DoNotOptimize(record->matches.data());
          }
          state.counters["L5_MB_read"] = record->stats.finest_bytes_read / 1e6;
        })->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(slow ? 9 : 41);
      }
    }
  }
  benchmark::RunSpecifiedBenchmarks();

  fmt::print("\nread bandwidth (streaming sum, one core): {:.1f} GB/s\n", bandwidth / 1e9);
  fmt::print("median ms per query, wall clock (thread CPU time)\n");
  fmt::print("floor: bytes a full scan reads (sparse level 5 as stored; dense: one byte per quad, counts 8) / bandwidth\n");
  fmt::print("{:>6} | {:<36} | {:>17} | {:>17} | {:>13} | {:>15} | {:>9} | {:>10} | {:>10} | {}\n", "genes", "query",
             "full scan", "multi-resolution", "ratio", "floor sp/dense", "full L5", "multi L5", "multi sum", "genes at levels 0,1,2,5 (multi)");
  const auto megabytes = [](std::int64_t b) { return fmt::format("{:.3f} MB", b / 1e6); };
  for (const auto& lib : libraries)
    for (const Case& c : all_cases) {
      const std::string key = fmt::format("{} genes/{}/", lib->genes, c.label);
      if (!records.count(key + "multi") || records[key + "multi"].ms.empty()) continue;
      if (records[key + "full"].ms.empty()) records[key + "full"].ms = records[key + "full"].cpu_ms = {NAN};
      const Record& f = records[key + "full"];
      const Record& m = records[key + "multi"];
      const double floor_ms = f.stats.finest_bytes_read / bandwidth * 1e3;
      const double dense_bytes = static_cast<double>(m.stats.region_quads) * (lib->genes - 1) * (c.query.norm == Norm::l1 ? 1 : 8);
      const double dense_floor_ms = dense_bytes / bandwidth * 1e3;
      const auto& at = m.stats.genes_at_level;
      const double fw = median(f.ms), fc = median(f.cpu_ms), mw = median(m.ms), mc = median(m.cpu_ms);
      fmt::print("{:>6} | {:<36} | {:>7.3f} ({:>7.3f}) | {:>7.3f} ({:>7.3f}) | {:>5.1f}x ({:>4.1f}x) | {:>6.2f} / {:>6.1f} | {:>9} | {:>10} | {:>10} | {},{},{},{}\n",
                 lib->genes, c.label, fw, fc, mw, mc, fw / mw, fc / mc, floor_ms, dense_floor_ms,
                 megabytes(f.stats.finest_bytes_read), megabytes(m.stats.finest_bytes_read),
                 megabytes(m.stats.summary_bytes_read), at[0], at[1], at[2], at[5]);
      fmt::print("{:>6} | {:<36} | best: {}\n", "", "", m.matches.empty() ? "" : fmt::format("{} {:.3f}, {} region quads",
                 m.matches.front().gene, m.matches.front().error, m.stats.region_quads));
    }
  fmt::print("peak RSS {} (now: anonymous {}, mapped file pages {}); files:", proc_status("VmHWM:"),
             proc_status("RssAnon:"), proc_status("RssFile:"));
  for (const auto& lib : libraries)
    fmt::print(" {} {:.2f} GB", lib->file.filename().string(), std::filesystem::file_size(lib->file) / 1e9);
  fmt::print("\n");
  return 0;
}
