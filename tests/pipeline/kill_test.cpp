// SIGKILLs an ingest part-way and checks that the database is intact and that running the
// same ingest again completes it, with every image stored exactly once.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "fake_processor.h"
#include "geneatlas/core/error.h"
#include "geneatlas/store/database.h"

namespace geneatlas::pipeline {
namespace {

using namespace store;

namespace fs = std::filesystem;

pid_t start_helper(const std::vector<std::string>& args, const fs::path& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    FILE* out = std::freopen(log.c_str(), "w", stdout);
    (void)out;
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

int stored_images(const fs::path& db_file) {
  if (!fs::exists(db_file)) return 0;
  try {
    const Database db = Database::open(db_file, OpenMode::read_only);
    return static_cast<int>(db.images().size());
  } catch (const Error&) {
    return 0;  // not initialised yet
  }
}

TEST(KillTest, SigkillMidIngestLosesOnlyImagesInFlightAndReRunCompletes) {
  const fs::path dir = fs::temp_directory_path() / ("geneatlas_store_kill_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  constexpr int kImages = 30;
  std::vector<std::string> args = {GENEATLAS_INGEST_HELPER, (dir / "atlas.db").string(), "150"};
  for (int i = 0; i < kImages; ++i) {
    const fs::path f = dir / ("G" + std::to_string(i) + "_x.png");
    test::write_text_file(f, "FAKE 1 " + std::to_string(i));
    args.push_back(f.string());
  }

  const pid_t pid = start_helper(args, dir / "first.log");
  ASSERT_GT(pid, 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (stored_images(dir / "atlas.db") < 5 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(kill(pid, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the ingest finished before it was killed";

  const int after_kill = stored_images(dir / "atlas.db");
  EXPECT_GE(after_kill, 5);
  EXPECT_LT(after_kill, kImages);
  {
    const Database db = Database::open(dir / "atlas.db", OpenMode::read_only);
    db.check_integrity();
    for (const auto& r : db.expressions(1)) ASSERT_EQ(db.image_counts(r.image_id, 5).num_quads(), 4096);
  }

  const pid_t again = start_helper(args, dir / "second.log");
  ASSERT_EQ(waitpid(again, &status, 0), again);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);
  const Database db = Database::open(dir / "atlas.db", OpenMode::read_only);
  db.check_integrity();
  const auto listed = db.expressions(1);
  ASSERT_EQ(listed.size(), static_cast<std::size_t>(kImages));
  for (const auto& r : listed) {
    const unsigned seed = static_cast<unsigned>(std::stoi(r.gene_name.substr(1)));
    ASSERT_EQ(db.image_counts(r.image_id, 5), test::fake_counts(4, seed)) << r.gene_name;
    ASSERT_EQ(db.image_counts(r.image_id, 0), coarsen(test::fake_counts(4, seed), 0)) << r.gene_name;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace geneatlas::pipeline
