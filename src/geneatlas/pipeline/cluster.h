#pragma once
// `geneatlas ingest` under MPI (docs/cluster.md): rank 0 coordinates and is the only
// process that opens the database; every other rank decodes, analyses, fits and counts.
//
// - Work is handed out one image at a time: a worker gets its next image when it returns
//   the last one's result, so slow images do not stall the run.
// - Nothing shared but the job: rank 0 reads each file and hashes it (ahead of the workers,
//   on a thread of its own), skips what the database holds (resume by content hash, as the
//   threaded ingest), and sends the bytes. Workers need neither the database nor the image
//   files, only the binary.
// - Workers send back what ingest.h's process_image makes of the image, with its counts
//   already coarsened and encoded (store::encode_levels), and rank 0 commits every result
//   that has arrived in one transaction (store::Database::add_images: each image whole), so
//   one writer keeps up with hundreds of workers.
// - A launcher (mpirun, srun --kill-on-bad-exit) ends the whole job when a rank dies, with
//   SIGTERM and SIGKILL milliseconds later: rank 0 writes at once which images were in
//   flight, which rank had each, and which rank died where it can tell (a rank on its own
//   node), and exits. What was committed stays; the same command again ingests the rest.
// Rank 0 and the idle workers wait by polling with short sleeps, never spinning, so the
// coordinator does not take a core from the workers.
#include <cstdio>
#include <functional>
#include <memory>
#include <vector>

#include <mpi.h>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/pipeline/ingest.h"
#include "geneatlas/store/database.h"

namespace geneatlas::pipeline {

// MPI for this process, initialised only when an MPI launcher started it (mpirun, mpiexec,
// srun with PMI/PMIx set one of OMPI_COMM_WORLD_SIZE, PMIX_RANK, PMI_RANK, PMI_SIZE), so a
// plain run never touches MPI. Finalised on destruction, except while an exception unwinds
// (the process is failing: its launcher ends the other ranks).
class MpiSession {
 public:
  static bool launched_by_mpi();
  // nullptr when launched_by_mpi() is false.
  static std::unique_ptr<MpiSession> join_if_launched();
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  MPI_Comm world() const { return MPI_COMM_WORLD; }
  int rank() const { return rank_; }
  int size() const { return size_; }

 private:
  MpiSession();
  int rank_ = 0;
  int size_ = 1;
};

struct ClusterOptions {
  std::FILE* progress = stderr;  // as IngestOptions::progress
  // Files read and hashed ahead of the workers on rank 0 (the memory it holds is about
  // this many image files).
  int read_ahead = 16;
};

// Rank 0 of `comm`: ingests `jobs` into `db` with the other ranks of `comm`, each running
// serve_ingest, and returns what the run did (as ingest() does; `seconds` from the start).
// Throws geneatlas::Error when a job is refused (check_jobs; the workers are told to
// return), the database cannot be written or a worker cannot start. SIGTERM or SIGINT
// during the run end the process with status 1 after the report above on stderr. What was
// committed stays.
IngestSummary coordinate_ingest(MPI_Comm comm, store::Database& db, const std::vector<IngestJob>& jobs,
                                const ClusterOptions& options = {});

// Rank 0 when it cannot even start (bad arguments, a database it cannot open): the
// workers waiting in serve_ingest return.
void cancel_ingest(MPI_Comm comm);

// The processor a worker runs, made from the database's sections (rank 0 sends them).
using ProcessorFactory = std::function<ImageProcessor(std::vector<atlas::Atlas> sections)>;

// Every rank but 0 of `comm`: processes images for coordinate_ingest, one at a time, until
// rank 0 has no more (or cancels). Runs OpenCV on one thread: one rank per core. Throws
// geneatlas::Error, having told rank 0, when the processor cannot be made.
void serve_ingest(MPI_Comm comm, const ProcessorFactory& make_processor);

}  // namespace geneatlas::pipeline
