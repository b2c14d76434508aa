// Test helper: ingests fake images with the library's engine, slowly, so that a test can
// SIGKILL it part-way. Usage: store_ingest_helper DB DELAY_MS FILE...
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "fake_processor.h"
#include "geneatlas/pipeline/ingest.h"

int main(int argc, char** argv) {
  using namespace geneatlas;
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s DB DELAY_MS FILE...\n", argv[0]);
    return 2;
  }
  try {
    store::Database db = store::Database::open(argv[1], store::OpenMode::read_write);
    db.add_section(test::test_section(1));
    const std::vector<std::filesystem::path> files(argv + 3, argv + argc);
    const auto processor = test::fake_processor({{1, 4}}, std::chrono::milliseconds(std::atoi(argv[2])));
    const auto summary = pipeline::ingest(db, pipeline::jobs_from_files(files, 1), processor, {2, stdout});
    std::fputs(pipeline::format_summary(summary, db.status_counts()).c_str(), stdout);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "store_ingest_helper: %s\n", e.what());
    return 1;
  }
  return 0;
}
