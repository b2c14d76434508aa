// An MPI ingest (cluster.h) under `mpirun --oversubscribe -n 3`, with a rank SIGKILLed
// part-way: a worker while it processes an image, and rank 0 while it writes a commit. The
// job must end with a message naming the dead rank and its image (worker) and leave a
// consistent database that the same command completes.
#include <poll.h>
#include <signal.h>
#include <sys/inotify.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "geneatlas/store/database.h"
#include "store/store_fakes.h"

namespace geneatlas::pipeline {
namespace {

namespace fs = std::filesystem;
using namespace store;

struct MpiRun {
  fs::path dir;
  int grid = 4;
  int delay_ms = 0;
  std::vector<std::string> files;

  fs::path db() const { return dir / "atlas.db"; }
  fs::path pids() const { return dir / "pids"; }

  pid_t start(const fs::path& log) const {
    fs::remove_all(pids());
    fs::create_directories(pids());
    std::vector<std::string> args = {GENEATLAS_MPIEXEC, "--oversubscribe", "-n", "3", GENEATLAS_CLUSTER_HELPER,
                                     db().string(), std::to_string(delay_ms), std::to_string(grid), pids().string()};
    args.insert(args.end(), files.begin(), files.end());
    const pid_t pid = fork();
    if (pid == 0) {
      // CI runs as root; OpenMPI refuses root without these.
      setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
      setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
      std::vector<char*> argv;
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      if (!std::freopen(log.c_str(), "w", stdout) || dup2(fileno(stdout), STDERR_FILENO) < 0) _exit(126);
      execv(argv[0], argv.data());
      _exit(127);
    }
    return pid;
  }

  pid_t rank_pid(int rank) const {
    const fs::path file = pids() / ("rank" + std::to_string(rank) + ".pid");
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    pid_t pid = 0;
    while (pid == 0 && std::chrono::steady_clock::now() < deadline) {
      std::ifstream(file) >> pid;
      if (pid == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return pid;
  }

  int stored() const {
    if (!fs::exists(db())) return 0;
    try {
      return static_cast<int>(Database::open(db(), OpenMode::read_only).images().size());
    } catch (const Error&) {
      return 0;  // not initialised yet
    }
  }

  bool wait_for_stored(int n) const {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (stored() < n && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return stored() >= n;
  }

  // The same run again to its end: every image stored once, with its counts.
  void complete_and_check(const std::string& log_name) const {
    const pid_t again = start(dir / log_name);
    int status = 0;
    ASSERT_EQ(waitpid(again, &status, 0), again);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << read(dir / log_name);
    const Database d = Database::open(db(), OpenMode::read_only);
    d.check_integrity();
    const auto listed = d.expressions(1);
    ASSERT_EQ(listed.size(), files.size());
    for (const auto& r : listed) {
      const unsigned seed = static_cast<unsigned>(std::stoi(r.gene_name.substr(1)));
      ASSERT_EQ(d.image_counts(r.image_id, 5), test::fake_counts(grid * grid, seed)) << r.gene_name;
      ASSERT_EQ(d.image_counts(r.image_id, 1), coarsen(test::fake_counts(grid * grid, seed), 1)) << r.gene_name;
    }
  }

  static std::string read(const fs::path& file) {
    std::ostringstream text;
    text << std::ifstream(file).rdbuf();
    return text.str();
  }
};

MpiRun make_run(const std::string& tag, int images, int grid, int delay_ms) {
  MpiRun run{test::fresh_temp_dir(tag), grid, delay_ms, {}};
  for (int i = 0; i < images; ++i) {
    const fs::path f = run.dir / ("G" + std::to_string(i) + "_x.png");
    test::write_text_file(f, "FAKE 1 " + std::to_string(i));
    run.files.push_back(f.string());
  }
  return run;
}

int wait_exit(pid_t pid) {
  int status = 0;
  EXPECT_EQ(waitpid(pid, &status, 0), pid);
  return status;
}

TEST(ClusterKillTest, AWorkerKilledMidImageEndsTheJobNamingItsRankAndImageAndARerunCompletes) {
  // 800 ms per image: a worker is between images (about a millisecond) rarely.
  const MpiRun run = make_run("worker", 12, 4, 800);
  const pid_t mpirun = run.start(run.dir / "first.log");
  ASSERT_GT(mpirun, 0);
  const pid_t worker = run.rank_pid(1);
  ASSERT_GT(worker, 0);
  ASSERT_TRUE(run.wait_for_stored(2)) << MpiRun::read(run.dir / "first.log");
  ASSERT_EQ(kill(worker, SIGKILL), 0);
  const int status = wait_exit(mpirun);
  const std::string log = MpiRun::read(run.dir / "first.log");
  ASSERT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << log;
  EXPECT_NE(log.find(fmt::format("rank 1 (pid {} on ", worker)), std::string::npos) << log;
  EXPECT_NE(log.find("has died; it had " + run.dir.string() + "/G"), std::string::npos) << log;
  EXPECT_NE(log.find("run the same command again"), std::string::npos) << log;

  const int after_kill = run.stored();
  EXPECT_GE(after_kill, 2);
  EXPECT_LT(after_kill, 12);
  Database::open(run.db(), OpenMode::read_only).check_integrity();
  run.complete_and_check("second.log");
  fs::remove_all(run.dir);
}

// Frames of the write-ahead log after its last commit: a transaction that was being written
// when the writer died (https://www.sqlite.org/fileformat.html#the_write_ahead_log).
int uncommitted_wal_frames(const fs::path& wal) {
  std::ifstream in(wal, std::ios::binary);
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto u32 = [&](std::size_t at) {
    return std::uint32_t{bytes[at]} << 24 | std::uint32_t{bytes[at + 1]} << 16 | std::uint32_t{bytes[at + 2]} << 8 |
           bytes[at + 3];
  };
  if (bytes.size() < 32) return 0;
  const std::size_t page = u32(8);
  const std::uint32_t salt1 = u32(16), salt2 = u32(20);
  int since_commit = 0;
  for (std::size_t at = 32; at + 24 + page <= bytes.size(); at += 24 + page) {
    if (u32(at + 8) != salt1 || u32(at + 12) != salt2) break;  // an older generation's frames
    since_commit = u32(at + 4) != 0 ? 0 : since_commit + 1;
  }
  return since_commit;
}

TEST(ClusterKillTest, Rank0KilledMidCommitLeavesAConsistentDatabaseAndARerunCompletes) {
  // Counts of the real size (400 level-0 quads), no delay: rank 0 commits most of the time.
  // A transaction's ~170 pages reach the WAL within about a millisecond, so the kill, sent
  // when the first of them is written, lands inside it only on some attempts (3 attempts
  // missed on a quiet machine): up to 10, each storing a few of the 80 images.
  const MpiRun run = make_run("rank0", 80, 20, 0);
  bool mid_commit = false;
  for (int attempt = 0; attempt < 10 && !mid_commit; ++attempt) {
    const fs::path log = run.dir / fmt::format("attempt{}.log", attempt);
    const int before = run.stored();
    const pid_t mpirun = run.start(log);
    ASSERT_GT(mpirun, 0);
    const pid_t rank0 = run.rank_pid(0);
    ASSERT_GT(rank0, 0);
    ASSERT_TRUE(run.wait_for_stored(before + 2)) << MpiRun::read(log);
    // SIGKILL on rank 0's next write to the log: inside a transaction of ~170 pages.
    const int watch = inotify_init1(IN_CLOEXEC);
    ASSERT_GE(watch, 0);
    ASSERT_GE(inotify_add_watch(watch, (run.db().string() + "-wal").c_str(), IN_MODIFY), 0);
    pollfd ready{watch, POLLIN, 0};
    ASSERT_EQ(poll(&ready, 1, 60000), 1) << "rank 0 wrote nothing for a minute";
    ASSERT_EQ(kill(rank0, SIGKILL), 0);
    close(watch);
    wait_exit(mpirun);
    mid_commit = uncommitted_wal_frames(run.db().string() + "-wal") > 0;
    // Opening runs SQLite's recovery: the torn transaction is dropped, the rest is intact.
    Database::open(run.db(), OpenMode::read_only).check_integrity();
    EXPECT_LT(run.stored(), 80);
  }
  EXPECT_TRUE(mid_commit) << "ten kills, none inside a transaction";
  run.complete_and_check("final.log");
  fs::remove_all(run.dir);
}

}  // namespace
}  // namespace geneatlas::pipeline
