#include "geneatlas/pipeline/cluster.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>

#include "geneatlas/core/error.h"
#include "geneatlas/pipeline/cluster_messages.h"
#include "geneatlas/pipeline/progress.h"

namespace geneatlas::pipeline {

namespace {

using store::ImageEntry;

enum Tag : int {
  kSections = 1,  // 0 -> worker: the atlas sections; empty: cancelled
  kHello,         // worker -> 0: ready, {"pid", "host"}
  kJob,           // 0 -> worker: one image
  kStop,          // 0 -> worker: no more images
  kResult,        // worker -> 0: one image's entry; also asks for the next
  kFatal,         // worker -> 0: it cannot work (the message)
};

// Polling with sleeps that grow from 20 µs to 1 ms while nothing happens: an idle rank
// costs about a thousandth of a core, and a message waits at most a millisecond. MPI's
// blocking calls spin, which would take a core from a worker on the same node.
class Backoff {
 public:
  void idle() {
    std::this_thread::sleep_for(delay_);
    delay_ = std::min(delay_ * 2, std::chrono::microseconds(1000));
  }
  void reset() { delay_ = std::chrono::microseconds(20); }

 private:
  std::chrono::microseconds delay_{20};
};

struct Received {
  int source = 0;
  int tag = 0;
  std::vector<std::uint8_t> bytes;
};

// A message that has arrived (from `source`, any tag), or nothing.
std::optional<Received> try_receive(MPI_Comm comm, int source) {
  int found = 0;
  MPI_Message message;
  MPI_Status status;
  MPI_Improbe(source, MPI_ANY_TAG, comm, &found, &message, &status);
  if (!found) return std::nullopt;
  int count = 0;
  MPI_Get_count(&status, MPI_BYTE, &count);
  Received out{status.MPI_SOURCE, status.MPI_TAG, std::vector<std::uint8_t>(static_cast<std::size_t>(count))};
  MPI_Mrecv(out.bytes.data(), count, MPI_BYTE, &message, MPI_STATUS_IGNORE);
  return out;
}

Received receive(MPI_Comm comm, int source) {
  Backoff backoff;
  for (;;) {
    if (auto m = try_receive(comm, source)) return std::move(*m);
    backoff.idle();
  }
}

int byte_count(std::size_t n, const std::string& what) {
  if (n > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw Error(fmt::format("{}: {} bytes is more than one MPI message carries (2 GiB)", what, n));
  return static_cast<int>(n);
}

void wait_gently(MPI_Request& request) {
  Backoff backoff;
  for (int done = 0;;) {
    MPI_Test(&request, &done, MPI_STATUS_IGNORE);
    if (done) return;
    backoff.idle();
  }
}

void send_and_wait(MPI_Comm comm, int dest, Tag tag, const std::vector<std::uint8_t>& bytes) {
  MPI_Request request;
  MPI_Isend(bytes.data(), byte_count(bytes.size(), "ingest message"), MPI_BYTE, dest, tag, comm, &request);
  wait_gently(request);
}

// What rank 0 says when SIGTERM or SIGINT stops it. A launcher that ends a job sends SIGTERM
// and then SIGKILL a few milliseconds later (OpenMPI 4.1: 3 ms here), too soon for the main
// loop to notice a flag, so the handler itself writes the report and exits, as a kill would
// (each commit is one transaction: the database stays whole). It reads only what the
// coordinator keeps current here, with async-signal-safe calls: no allocation, no locks.
struct InFlightSlot {
  std::atomic<int> rank{0};  // 0: no image in flight
  int pid = 0;
  bool same_node = false;
  char node[256] = {};
  char file[1024] = {};
};
std::vector<InFlightSlot>* in_flight_slots = nullptr;
std::atomic<int> stored_this_run{0};

class SignalText {
 public:
  void add(const char* text) {
    for (; *text != '\0' && size_ + 1 < sizeof(buffer_); ++text) buffer_[size_++] = *text;
  }
  void add(long value) {
    char digits[24];
    int n = 0;
    do {
      digits[n++] = static_cast<char>('0' + value % 10);
      value /= 10;
    } while (value > 0 && n < 24);
    while (n > 0 && size_ + 1 < sizeof(buffer_)) buffer_[size_++] = digits[--n];
  }
  void write_out() const {
    for (std::size_t at = 0; at < size_;) {
      const ssize_t n = ::write(STDERR_FILENO, buffer_ + at, size_ - at);
      if (n <= 0) return;
      at += static_cast<std::size_t>(n);
    }
  }

 private:
  char buffer_[16384];
  std::size_t size_ = 0;
};

// Writes the report and exits with status 1; `cause` says what stopped the ingest.
// Async-signal-safe: called by the signal handler and by the coordinator's loop.
[[noreturn]] void report_stop_and_exit(const char* cause) {
  static SignalText text;  // static: a handler's stack may be small
  text.add("\ngeneatlas: error: ingest stopped by ");
  text.add(cause);
  text.add(": ");
  bool any = false;
  for (InFlightSlot& slot : *in_flight_slots) {
    const int rank = slot.rank.load(std::memory_order_acquire);
    if (rank == 0 || !slot.same_node || slot.pid <= 0 || kill(slot.pid, 0) == 0 || errno != ESRCH) continue;
    text.add("rank ");
    text.add(static_cast<long>(rank));
    text.add(" (pid ");
    text.add(static_cast<long>(slot.pid));
    text.add(" on ");
    text.add(slot.node);
    text.add(") has died; it had ");
    text.add(slot.file);
    text.add(". ");
  }
  for (InFlightSlot& slot : *in_flight_slots) {
    const int rank = slot.rank.load(std::memory_order_acquire);
    if (rank == 0) continue;
    text.add(any ? ", " : "in flight, not stored: ");
    text.add(slot.file);
    text.add(" (rank ");
    text.add(static_cast<long>(rank));
    text.add(")");
    any = true;
  }
  if (!any) text.add("no image was in flight");
  text.add("; ");
  text.add(static_cast<long>(stored_this_run.load()));
  text.add(" images stored by this run; run the same command again to ingest the rest\n");
  text.write_out();
  _exit(1);
}

extern "C" void on_stop_signal(int signal) {
  report_stop_and_exit(signal == SIGINT ? "SIGINT (a launcher ends the whole job when a rank dies or its time is up)"
                                        : "SIGTERM (a launcher ends the whole job when a rank dies or its time is up)");
}

// A worker on rank 0's node that has died while it held an image: rank 0 reports at once
// instead of waiting for the launcher's SIGTERM, which under load can come too late for the
// handler to run before the SIGKILL that follows it.
bool a_local_worker_died(const std::vector<InFlightSlot>& slots) {
  for (const InFlightSlot& slot : slots)
    if (slot.rank.load(std::memory_order_acquire) != 0 && slot.same_node && slot.pid > 0 && kill(slot.pid, 0) != 0 &&
        errno == ESRCH)
      return true;
  return false;
}

// SIGTERM and SIGINT report and end rank 0 while this lives; the old handlers come back
// after.
class StopSignals {
 public:
  explicit StopSignals(std::vector<InFlightSlot>& slots) {
    in_flight_slots = &slots;
    stored_this_run = 0;
    struct sigaction action{};
    action.sa_handler = on_stop_signal;
    sigfillset(&action.sa_mask);  // one report, whichever signal comes first
    sigaction(SIGTERM, &action, &old_term_);
    sigaction(SIGINT, &action, &old_int_);
  }
  ~StopSignals() {
    sigaction(SIGTERM, &old_term_, nullptr);
    sigaction(SIGINT, &old_int_, nullptr);
    in_flight_slots = nullptr;
  }

 private:
  struct sigaction old_term_{}, old_int_{};
};

// Reads and hashes the jobs' files in order on a thread of its own, ahead of the workers,
// and tells which are already stored (or repeat an earlier file's content).
class FileReader {
 public:
  struct Item {
    std::size_t index = 0;
    ImageFile file;
    bool skipped = false;
  };

  FileReader(const std::vector<IngestJob>& jobs, std::unordered_set<std::string> stored, std::size_t capacity)
      : jobs_(jobs), claimed_(std::move(stored)), capacity_(std::max<std::size_t>(1, capacity)),
        thread_([this] { run(); }) {}
  ~FileReader() {
    {
      std::lock_guard lock(mutex_);
      stopped_ = true;
    }
    not_full_.notify_all();
    thread_.join();
  }

  std::optional<Item> try_pop() {
    std::lock_guard lock(mutex_);
    if (items_.empty()) return std::nullopt;
    Item item = std::move(items_.front());
    items_.pop_front();
    ++popped_;
    not_full_.notify_one();
    return item;
  }
  // Every job's item has been popped.
  bool finished() {
    std::lock_guard lock(mutex_);
    return popped_ == jobs_.size();
  }

 private:
  void run() {
    for (std::size_t i = 0; i < jobs_.size(); ++i) {
      Item item{i, read_image_file(jobs_[i]), false};
      item.skipped = !claimed_.insert(item.file.sha256).second;
      if (item.skipped) item.file.bytes.clear();
      std::unique_lock lock(mutex_);
      not_full_.wait(lock, [&] { return items_.size() < capacity_ || stopped_; });
      if (stopped_) return;
      items_.push_back(std::move(item));
    }
  }

  const std::vector<IngestJob>& jobs_;
  std::unordered_set<std::string> claimed_;
  const std::size_t capacity_;
  std::mutex mutex_;
  std::condition_variable not_full_;
  std::deque<Item> items_;
  std::size_t popped_ = 0;
  bool stopped_ = false;
  std::thread thread_;
};

struct Worker {
  int rank = 0;
  bool ready = false;  // said hello
  int pid = 0;
  std::string host;
  std::optional<std::size_t> job;  // the image it has
  std::vector<std::uint8_t> outgoing;
  MPI_Request send = MPI_REQUEST_NULL;
  bool stopped = false;
};

std::string processor_name() {
  char name[MPI_MAX_PROCESSOR_NAME];
  int length = 0;
  MPI_Get_processor_name(name, &length);
  return std::string(name, static_cast<std::size_t>(length));
}

void cancel_workers(MPI_Comm comm) {
  int size = 1;
  MPI_Comm_size(comm, &size);
  const std::vector<std::uint8_t> none;
  std::vector<MPI_Request> requests(static_cast<std::size_t>(std::max(0, size - 1)));
  for (int r = 1; r < size; ++r) MPI_Isend(none.data(), 0, MPI_BYTE, r, kSections, comm, &requests[r - 1]);
  for (MPI_Request& request : requests) wait_gently(request);
}

}  // namespace

bool MpiSession::launched_by_mpi() {
  for (const char* variable : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (std::getenv(variable) != nullptr) return true;
  return false;
}

std::unique_ptr<MpiSession> MpiSession::join_if_launched() {
  if (!launched_by_mpi()) return nullptr;
  return std::unique_ptr<MpiSession>(new MpiSession());
}

MpiSession::MpiSession() {
  int provided = 0;
  // Rank 0's file reader is a thread that never calls MPI.
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
  // A failing rank exits without the collective finalise; its launcher ends the others.
  if (std::uncaught_exceptions() == 0) MPI_Finalize();
}

void cancel_ingest(MPI_Comm comm) { cancel_workers(comm); }

IngestSummary coordinate_ingest(MPI_Comm comm, store::Database& db, const std::vector<IngestJob>& jobs,
                                const ClusterOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  int size = 1;
  MPI_Comm_size(comm, &size);
  std::vector<std::uint8_t> sections_message;
  try {
    if (size < 2) throw Error("ingest under MPI: no worker ranks (launch at least 2 processes)");
    check_jobs(jobs, db.sections());
    std::vector<atlas::Atlas> sections;
    for (const auto& info : db.sections()) sections.push_back(db.section_atlas(info.number));
    sections_message = pack_sections(sections);
  } catch (...) {
    cancel_workers(comm);
    throw;
  }
  std::vector<Worker> workers(static_cast<std::size_t>(size - 1));
  std::vector<MPI_Request> section_sends(workers.size());
  for (std::size_t w = 0; w < workers.size(); ++w) {
    workers[w].rank = static_cast<int>(w) + 1;
    MPI_Isend(sections_message.data(), byte_count(sections_message.size(), "atlas sections"), MPI_BYTE,
              workers[w].rank, kSections, comm, &section_sends[w]);
  }

  const std::string here = processor_name();
  std::vector<InFlightSlot> slots(workers.size());
  const StopSignals signals(slots);
  IngestSummary summary;
  summary.jobs = static_cast<int>(jobs.size());
  Progress progress(options.progress, summary.jobs, "images");
  FileReader reader(jobs, db.image_hashes(), static_cast<std::size_t>(std::max(1, options.read_ahead)));
  std::vector<ImageEntry> batch;
  std::vector<std::size_t> batch_jobs;

  const auto give_work = [&](Worker& w) {
    while (auto item = reader.try_pop()) {
      const std::string name = jobs[item->index].file.filename().string();
      if (item->skipped) {
        ++summary.skipped;
        progress.advance(name + ": already stored", false);
        continue;
      }
      if (!item->file.error.empty()) {  // unreadable: nothing for a worker to do
        batch.push_back(process_image(jobs[item->index], item->file, {}));
        batch_jobs.push_back(item->index);
        continue;
      }
      if (w.send != MPI_REQUEST_NULL) wait_gently(w.send);  // done: the worker answered it
      w.outgoing = pack_job({item->index, jobs[item->index], item->file.sha256, std::move(item->file.bytes)});
      MPI_Isend(w.outgoing.data(), byte_count(w.outgoing.size(), jobs[item->index].file.string()), MPI_BYTE, w.rank,
                kJob, comm, &w.send);
      w.job = item->index;
      InFlightSlot& slot = slots[static_cast<std::size_t>(w.rank - 1)];
      slot.rank.store(0, std::memory_order_release);
      const std::string file = jobs[item->index].file.string();
      std::snprintf(slot.file, sizeof(slot.file), "%s", file.c_str());
      slot.pid = w.pid;
      slot.same_node = w.host == here;
      std::snprintf(slot.node, sizeof(slot.node), "%s", w.host.c_str());
      slot.rank.store(w.rank, std::memory_order_release);
      return;
    }
    if (reader.finished()) {
      if (w.send != MPI_REQUEST_NULL) wait_gently(w.send);
      w.outgoing.clear();
      MPI_Isend(w.outgoing.data(), 0, MPI_BYTE, w.rank, kStop, comm, &w.send);
      w.stopped = true;
    }
  };

  Backoff backoff;
  auto next_liveness_check = std::chrono::steady_clock::now();
  for (;;) {
    if (const auto now = std::chrono::steady_clock::now(); now >= next_liveness_check) {
      next_liveness_check = now + std::chrono::milliseconds(5);
      if (a_local_worker_died(slots)) {
        sigset_t stop;
        sigemptyset(&stop);
        sigaddset(&stop, SIGTERM);
        sigaddset(&stop, SIGINT);
        sigprocmask(SIG_BLOCK, &stop, nullptr);  // one report, not a second from the handler
        report_stop_and_exit("the death of a worker");
      }
    }
    bool progressed = false;
    while (auto message = try_receive(comm, MPI_ANY_SOURCE)) {
      progressed = true;
      Worker& w = workers[static_cast<std::size_t>(message->source - 1)];
      if (message->tag == kFatal)
        throw Error(fmt::format("ingest: rank {} cannot process images: {}", w.rank,
                                std::string(message->bytes.begin(), message->bytes.end())));
      if (message->tag == kHello) {
        const nlohmann::json hello = nlohmann::json::parse(message->bytes.begin(), message->bytes.end());
        w.pid = hello.value("pid", 0);
        w.host = hello.value("host", std::string());
        w.ready = true;
      } else if (message->tag == kResult) {
        ResultMessage result = unpack_result(message->bytes);
        if (!w.job || *w.job != result.index)
          throw Error(fmt::format("ingest: rank {} answered image {}, which it was not given", w.rank, result.index + 1));
        w.job.reset();
        slots[static_cast<std::size_t>(w.rank - 1)].rank.store(0, std::memory_order_release);
        batch.push_back(std::move(result.entry));
        batch_jobs.push_back(result.index);
      }
    }
    // Hand out before committing, so the workers work while rank 0 writes.
    for (Worker& w : workers)
      if (w.ready && !w.job && !w.stopped) give_work(w);
    if (!batch.empty()) {
      db.add_images(batch);
      stored_this_run += static_cast<int>(batch.size());
      for (std::size_t i = 0; i < batch.size(); ++i) {
        summary.record(batch[i]);
        progress.advance(jobs[batch_jobs[i]].file.filename().string() + ": " + describe_outcome(batch[i]));
      }
      batch.clear();
      batch_jobs.clear();
      progressed = true;
    }
    bool all_stopped = true;
    for (const Worker& w : workers) all_stopped = all_stopped && w.stopped;
    if (all_stopped) break;
    if (progressed) {
      backoff.reset();
    } else {
      backoff.idle();
    }
  }
  for (MPI_Request& request : section_sends) wait_gently(request);
  for (Worker& w : workers) wait_gently(w.send);
  progress.finish();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

void serve_ingest(MPI_Comm comm, const ProcessorFactory& make_processor) {
  const Received sections = receive(comm, 0);
  if (sections.bytes.empty()) return;  // cancelled
  ImageProcessor processor;
  try {
    processor = make_processor(unpack_sections(sections.bytes));
  } catch (const std::exception& e) {
    const std::string what = e.what();
    send_and_wait(comm, 0, kFatal, std::vector<std::uint8_t>(what.begin(), what.end()));
    throw;
  }
  cv::setNumThreads(1);
  const std::string hello = nlohmann::json{{"pid", ::getpid()}, {"host", processor_name()}}.dump();
  send_and_wait(comm, 0, kHello, std::vector<std::uint8_t>(hello.begin(), hello.end()));
  for (;;) {
    Received message = receive(comm, 0);
    if (message.tag == kStop) return;
    const auto start = std::chrono::steady_clock::now();
    JobMessage job = unpack_job(message.bytes);
    const ImageFile file{std::move(job.bytes), job.sha256, {}};
    ImageEntry entry = process_image(job.job, file, processor);
    if (entry.counts) {
      entry.encoded_counts = store::encode_levels(*entry.counts);
      entry.counts.reset();
    }
    entry.timings["total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    send_and_wait(comm, 0, kResult, pack_result({job.index, std::move(entry)}));
  }
}

}  // namespace geneatlas::pipeline
