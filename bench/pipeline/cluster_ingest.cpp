// The MPI ingest (pipeline/cluster.h), measured (docs/cluster.md). Run it under MPI with
// three processes (rank 0 and two workers); rank 0 runs the benchmarks, the workers serve:
//
//   mpirun --oversubscribe -n 3 build/bench/pipeline/pipeline_cluster_ingest
//
// - BM_WriterCeiling/B: images per second rank 0 reads (B bytes per file), hashes, sends,
//   receives and commits, its workers answering at once with a precomputed result of the
//   real size: section 6's 408,576 level-5 quads, encoded at every level (~260 KB), and
//   the query's summaries of them.
// - BM_CommitOnly/N: the database alone, N such images per transaction (no MPI).
// - BM_PhantomScaling/W: the real processor on the same 32 phantom images (section 6,
//   3.3 µm per pixel) with W = 1 and 2 workers; BM_ThreadedScaling/J, the baseline: the
//   same images ingested by J threads of one process without MPI (ingest.h), which is what
//   this machine's cores give when nothing coordinates.
// - BM_QuerySummaryOnWorker: what a worker adds per image for the query's summaries
//   (query::ingest_summaries), which it sends with the counts, so rank 0 does not compute
//   them.
// At the end every rank prints its peak resident memory.
#include <sys/resource.h>

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <random>
#include <thread>

#include <mpi.h>
#include <opencv2/core/utility.hpp>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/large_buffers.h"
#include "geneatlas/phantom/phantom.h"
#include "geneatlas/pipeline/cluster.h"
#include "geneatlas/pipeline/processor.h"
#include "geneatlas/query/store_source.h"
#include "geneatlas/store/database.h"
#include "geneatlas/store/hash.h"

namespace geneatlas::pipeline {
namespace {

namespace fs = std::filesystem;

constexpr int kSection = 6;
constexpr int kRoundTag = 99;  // rank 0 -> worker: {workers in the round, kind}; workers <= 0: quit
enum Kind : int { kSynthetic = 0, kPhantom = 1 };

// Counts shaped like a phantom's at section 6 (docs/store.md: 260-268 KB per image, all
// levels): none about 0.7 per quad, expression in patches of level-2 blocks.
store::CountGrid section_like_counts() {
  const int level0 = atlas::default_section(kSection).mesh.num_quads();
  std::mt19937 rng(1);
  std::poisson_distribution<int> none(0.7), expressing(0.4);
  std::bernoulli_distribution patch(0.25);
  store::CountGrid g{store::kFineLevel,
                     std::vector<store::CellCounts>(static_cast<std::size_t>(level0) << (2 * store::kFineLevel))};
  for (std::size_t first = 0; first < g.quads.size(); first += 64) {
    const bool expressed = patch(rng);
    const int level = static_cast<int>(rng() % 3);
    for (std::size_t q = first; q < first + 64; ++q) {
      g.quads[q][3] = none(rng);
      if (expressed) g.quads[q][level] = expressing(rng);
    }
  }
  return g;
}

// A counted image as a worker sends it: counts encoded, with their summaries.
store::ImageEntry section_like_entry() {
  const store::CountGrid counts = section_like_counts();
  store::ImageEntry e;
  e.status = store::ImageStatus::ok;
  e.section = kSection;
  e.encoded_counts = store::encode_levels(counts);
  e.summaries = query::ingest_summaries(counts, "synthetic counts");
  return e;
}

ImageProcessor synthetic_processor() {
  auto entry = std::make_shared<store::ImageEntry>(section_like_entry());
  // A fit record of the real size: one fitted vertex per atlas vertex.
  nlohmann::json vertices = nlohmann::json::array();
  for (Eigen::Index v = 0; v < atlas::default_section(kSection).mesh.vertices.rows(); ++v)
    vertices.push_back({1000.0 + v / 3.0, 2000.0 - v / 7.0});
  entry->fit = {{"vertices", vertices}, {"error", 0.01}};
  entry->fit_error = 0.01;
  return [entry](const IngestJob&, std::span<const std::uint8_t>) { return *entry; };
}

fs::path bench_dir() {
  const fs::path dir = fs::temp_directory_path() / ("geneatlas_cluster_bench_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

store::Database fresh_database(const fs::path& file) {
  fs::remove(file);
  fs::remove(file.string() + "-wal");
  fs::remove(file.string() + "-shm");
  store::Database db = store::Database::open(file, store::OpenMode::read_write);
  db.add_section(atlas::default_section(kSection));
  return db;
}

// Ranks 0..workers as one communicator (rank 0 tells those workers to join first).
MPI_Comm round_comm(int workers, Kind kind) {
  for (int r = 1; r <= workers; ++r) {
    const int message[2] = {workers, kind};
    MPI_Send(message, 2, MPI_INT, r, kRoundTag, MPI_COMM_WORLD);
  }
  MPI_Group world, members;
  MPI_Comm_group(MPI_COMM_WORLD, &world);
  const int range[1][3] = {{0, workers, 1}};
  MPI_Group_range_incl(world, 1, const_cast<int(*)[3]>(range), &members);
  MPI_Comm comm;
  MPI_Comm_create_group(MPI_COMM_WORLD, members, kRoundTag, &comm);
  MPI_Group_free(&members);
  MPI_Group_free(&world);
  return comm;
}

int world_workers() {
  int size = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  return size - 1;
}

std::vector<IngestJob> synthetic_jobs(const fs::path& dir, int images, std::size_t bytes) {
  std::vector<IngestJob> jobs;
  std::mt19937 rng(7);
  for (int i = 0; i < images; ++i) {
    const fs::path file = dir / fmt::format("G{}_synthetic.bin", i);
    std::vector<char> content(std::max<std::size_t>(bytes, 16));
    for (char& c : content) c = static_cast<char>(rng());
    std::FILE* out = std::fopen(file.c_str(), "wb");
    std::fwrite(content.data(), 1, content.size(), out);
    std::fclose(out);
    jobs.push_back({file, fmt::format("G{}", i), kSection});
  }
  return jobs;
}

void BM_WriterCeiling(benchmark::State& state) {
  const int workers = world_workers();
  const fs::path dir = bench_dir();
  const auto jobs = synthetic_jobs(dir, 400, static_cast<std::size_t>(state.range(0)));
  double images = 0;
  for (auto _ : state) {
    state.PauseTiming();
    store::Database db = fresh_database(dir / "writer.db");
    MPI_Comm comm = round_comm(workers, kSynthetic);
    state.ResumeTiming();
    images += coordinate_ingest(comm, db, jobs, {nullptr}).processed();
    MPI_Comm_free(&comm);
  }
  state.counters["images_per_s"] = benchmark::Counter(images, benchmark::Counter::kIsRate);
  state.counters["db_bytes_per_image"] = static_cast<double>(fs::file_size(dir / "writer.db")) / jobs.size();
  fs::remove_all(dir);
}
BENCHMARK(BM_WriterCeiling)->Arg(0)->Arg(1 << 20)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(2);

void BM_CommitOnly(benchmark::State& state) {
  const fs::path dir = bench_dir();
  const store::ImageEntry counted = section_like_entry();
  const auto batch_size = static_cast<std::size_t>(state.range(0));
  store::Database db = fresh_database(dir / "commit.db");
  std::size_t next = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::vector<store::ImageEntry> batch(batch_size, counted);
    for (store::ImageEntry& e : batch) {
      e.path = fmt::format("G{}.png", next);
      e.sha256 = fmt::format("{:064}", next++);
      e.gene = e.path.substr(0, e.path.size() - 4);
    }
    state.ResumeTiming();
    db.add_images(batch);
  }
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(next), benchmark::Counter::kIsRate);
  std::size_t bytes = 0;
  for (const auto& level : counted.encoded_counts->levels) bytes += level.size();
  state.counters["count_bytes_per_image"] = static_cast<double>(bytes);
  state.counters["summary_bytes_per_image"] = static_cast<double>(counted.summaries.front().bytes.size());
  fs::remove_all(dir);
}
BENCHMARK(BM_CommitOnly)->Arg(1)->Arg(8)->Arg(32)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

struct PhantomSet {
  fs::path dir;
  std::vector<IngestJob> jobs;
};

const PhantomSet& phantoms() {
  static const PhantomSet set = [] {
    PhantomSet s{bench_dir() / "phantoms", {}};
    const phantom::PhantomGenerator generator(atlas::default_section(kSection));
    phantom::LibraryOptions library;
    library.genes = 32;  // fewer lets the last images' tail weigh on the 2-worker time
    const fs::path manifest = phantom::write_library(generator, {}, library, s.dir);
    s.jobs = read_manifest(manifest);
    return s;
  }();
  return set;
}

void BM_PhantomScaling(benchmark::State& state) {
  const int workers = static_cast<int>(state.range(0));
  const PhantomSet& set = phantoms();
  double images = 0;
  for (auto _ : state) {
    state.PauseTiming();
    store::Database db = fresh_database(set.dir / "scaling.db");
    MPI_Comm comm = round_comm(workers, kPhantom);
    state.ResumeTiming();
    images += coordinate_ingest(comm, db, set.jobs, {nullptr}).processed();
    MPI_Comm_free(&comm);
  }
  state.counters["images_per_s"] = benchmark::Counter(images, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PhantomScaling)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

ProcessorOptions as_the_cli_processes() {
  ProcessorOptions processing;
  processing.summarize = query::ingest_summaries;
  return processing;
}

void BM_ThreadedScaling(benchmark::State& state) {
  const PhantomSet& set = phantoms();
  cv::setNumThreads(1);  // one core per job, as each worker rank runs
  const ImageProcessor processor = make_image_processor({atlas::default_section(kSection)}, as_the_cli_processes());
  double images = 0;
  for (auto _ : state) {
    state.PauseTiming();
    store::Database db = fresh_database(set.dir / "threaded.db");
    state.ResumeTiming();
    images += ingest(db, set.jobs, processor, {static_cast<int>(state.range(0)), nullptr}).processed();
  }
  state.counters["images_per_s"] = benchmark::Counter(images, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ThreadedScaling)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

void BM_QuerySummaryOnWorker(benchmark::State& state) {
  const store::CountGrid counts = section_like_counts();
  for (auto _ : state) benchmark::DoNotOptimize(query::ingest_summaries(counts, "synthetic counts"));
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_QuerySummaryOnWorker)->Unit(benchmark::kMillisecond)->MinTime(1.0);

// A worker rank: joins each round rank 0 announces, until told to quit.
void serve_rounds(int rank) {
  const ProcessorFactory synthetic = [](std::vector<atlas::Atlas>) { return synthetic_processor(); };
  const ProcessorFactory real = [](std::vector<atlas::Atlas> sections) {
    return make_image_processor(std::move(sections), as_the_cli_processes());
  };
  for (;;) {
    int arrived = 0;
    while (!arrived) {  // poll gently: an idle worker must not take a core from a busy one
      MPI_Iprobe(0, kRoundTag, MPI_COMM_WORLD, &arrived, MPI_STATUS_IGNORE);
      if (!arrived) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    int message[2];
    MPI_Recv(message, 2, MPI_INT, 0, kRoundTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (message[0] <= 0) return;
    if (rank > message[0]) continue;  // not in this round
    MPI_Group world, members;
    MPI_Comm_group(MPI_COMM_WORLD, &world);
    const int range[1][3] = {{0, message[0], 1}};
    MPI_Group_range_incl(world, 1, const_cast<int(*)[3]>(range), &members);
    MPI_Comm comm;
    MPI_Comm_create_group(MPI_COMM_WORLD, members, kRoundTag, &comm);
    serve_ingest(comm, message[1] == kSynthetic ? synthetic : real);
    MPI_Comm_free(&comm);
    MPI_Group_free(&members);
    MPI_Group_free(&world);
  }
}

}  // namespace
}  // namespace geneatlas::pipeline

int main(int argc, char** argv) {
  using namespace geneatlas;
  keep_large_buffers_in_the_heap();  // as `geneatlas ingest` runs, on every rank
  const auto mpi = pipeline::MpiSession::join_if_launched();
  if (!mpi || mpi->size() < 3) {
    std::fprintf(stderr, "run under MPI with 3 processes: mpirun --oversubscribe -n 3 %s\n", argv[0]);
    return 2;
  }
  if (mpi->rank() == 0) {
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    const int quit[2] = {0, 0};
    for (int r = 1; r < mpi->size(); ++r) MPI_Send(quit, 2, MPI_INT, r, pipeline::kRoundTag, MPI_COMM_WORLD);
  } else {
    pipeline::serve_rounds(mpi->rank());
  }
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  MPI_Barrier(MPI_COMM_WORLD);
  std::fprintf(stderr, "rank %d: peak resident memory %.0f MB\n", mpi->rank(), usage.ru_maxrss / 1024.0);
  return 0;
}
