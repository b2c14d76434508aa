// Test and benchmark helper: an MPI ingest of fake images (fake_processor.h) with the
// library's coordinator and workers, for a test to run under mpirun and SIGKILL part-way.
// Usage (under mpirun): pipeline_cluster_helper DB DELAY_MS GRID PID_DIR FILE...
// Section 1 is a GRID x GRID quad grid (20: 400 level-0 quads, about the default atlas's
// 399, so counts and commits are of the real size). Each rank writes its pid to
// PID_DIR/rank<R>.pid before it starts.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>

#include <unistd.h>

#include "fake_processor.h"
#include "geneatlas/core/error.h"
#include "geneatlas/pipeline/cluster.h"
#include "support/shapes.h"

int main(int argc, char** argv) {
  using namespace geneatlas;
  if (argc < 6) {
    std::fprintf(stderr, "usage: %s DB DELAY_MS GRID PID_DIR FILE...\n", argv[0]);
    return 2;
  }
  try {
    const auto mpi = pipeline::MpiSession::join_if_launched();
    if (!mpi) throw Error("run me under mpirun");
    const int side = std::atoi(argv[3]);
    std::ofstream(std::filesystem::path(argv[4]) / ("rank" + std::to_string(mpi->rank()) + ".pid")) << ::getpid() << '\n';
    if (mpi->rank() != 0) {
      const auto delay = std::chrono::milliseconds(std::atoi(argv[2]));
      pipeline::serve_ingest(mpi->world(), [&](std::vector<atlas::Atlas>) {
        return test::fake_processor({{1, side * side}}, delay);
      });
      return 0;
    }
    store::Database db = store::Database::open(argv[1], store::OpenMode::read_write);
    atlas::Atlas section = test::as_atlas(test::grid(side, side), "test grid");
    section.section = 1;
    db.add_section(section);
    const std::vector<std::filesystem::path> files(argv + 5, argv + argc);
    const auto summary = pipeline::coordinate_ingest(mpi->world(), db, pipeline::jobs_from_files(files, 1), {stdout});
    std::fputs(pipeline::format_summary(summary, db.status_counts()).c_str(), stdout);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pipeline_cluster_helper: %s\n", e.what());
    return 1;
  }
  return 0;
}
