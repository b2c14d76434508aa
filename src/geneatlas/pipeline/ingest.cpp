#include "geneatlas/pipeline/ingest.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <sstream>
#include <set>
#include <thread>
#include <unordered_map>
#include <unordered_set>

#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/core/file_input.h"
#include "geneatlas/core/text.h"
#include "geneatlas/pipeline/progress.h"
#include "geneatlas/store/hash.h"

namespace geneatlas::pipeline {

using store::Database;
using store::ImageEntry;
using store::ImageStatus;
using store::SectionInfo;
using store::sha256_hex;

namespace {

// Splits one CSV line (RFC 4180 quoting; no newlines inside fields).
std::vector<std::string> split_csv_line(const std::string& line, const std::string& where) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        fields.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      fields.emplace_back();
    } else if (c != '\r') {
      fields.back() += c;
    }
  }
  if (quoted) throw Error(fmt::format("{}: unterminated quote", where));
  for (auto& f : fields) {
    const auto b = f.find_first_not_of(" \t");
    const auto e = f.find_last_not_of(" \t");
    f = b == std::string::npos ? std::string() : f.substr(b, e - b + 1);
  }
  return fields;
}

std::optional<int> parse_section(const std::string& text, const std::string& where) {
  if (text.empty()) return std::nullopt;
  try {
    std::size_t used = 0;
    const int value = std::stoi(text, &used);
    if (used == text.size()) return value;
  } catch (const std::exception&) {
  }
  throw Error(fmt::format("{}: section '{}' is not a number", where, text));
}

double parse_pixel_size(const std::string& text, double default_um, const std::string& where) {
  if (text.empty()) return default_um;
  try {
    std::size_t used = 0;
    const double value = std::stod(text, &used);
    if (used == text.size() && value >= image::kMinPixelSizeUm && value <= image::kMaxPixelSizeUm) return value;
  } catch (const std::exception&) {
  }
  throw Error(fmt::format("{}: pixel size '{}' is not a number of micrometres in [{}, {}]", where, text,
                          image::kMinPixelSizeUm, image::kMaxPixelSizeUm));
}

// A gene name as stored and served: UTF-8 (the API's JSON must carry it), 1 to 200 bytes.
void check_gene_name(const std::string& gene, const std::string& where) {
  if (gene.empty() || gene.size() > kMaxGeneNameBytes)
    throw Error(fmt::format("{}: the gene name must have 1 to {} bytes", where, kMaxGeneNameBytes));
  if (!is_valid_utf8(gene)) throw Error(fmt::format("{}: the gene name is not valid UTF-8 text", where));
}

// One worker's result, handed to the writer.
struct Outcome {
  std::size_t job = 0;
  bool skipped = false;
  ImageEntry entry;
};

// A bounded hand-off from the workers to the single writer, so finished images wait in
// memory only a little while the database is busy.
class OutcomeQueue {
 public:
  explicit OutcomeQueue(std::size_t capacity) : capacity_(capacity) {}

  // False when the writer has stopped (the outcome is dropped).
  bool push(Outcome outcome) {
    std::unique_lock lock(mutex_);
    not_full_.wait(lock, [&] { return queue_.size() < capacity_ || stopped_; });
    if (stopped_) return false;
    queue_.push_back(std::move(outcome));
    not_empty_.notify_one();
    return true;
  }
  std::optional<Outcome> pop() {
    std::unique_lock lock(mutex_);
    not_empty_.wait(lock, [&] { return !queue_.empty() || producers_ == 0; });
    if (queue_.empty()) return std::nullopt;
    Outcome out = std::move(queue_.front());
    queue_.pop_front();
    not_full_.notify_one();
    return out;
  }
  void set_producers(int n) { producers_ = n; }
  void producer_done() {
    std::lock_guard lock(mutex_);
    --producers_;
    not_empty_.notify_all();
  }
  void stop() {
    std::lock_guard lock(mutex_);
    stopped_ = true;
    not_full_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable not_full_, not_empty_;
  std::deque<Outcome> queue_;
  std::size_t capacity_;
  int producers_ = 0;
  bool stopped_ = false;
};

// Hashes already stored plus those claimed by a worker in this run, so two copies of one
// image are processed once.
class HashClaims {
 public:
  explicit HashClaims(std::unordered_set<std::string> stored) : claimed_(std::move(stored)) {}
  bool claim(const std::string& hash) {
    std::lock_guard lock(mutex_);
    return claimed_.insert(hash).second;
  }

 private:
  std::mutex mutex_;
  std::unordered_set<std::string> claimed_;
};

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Outcome process_job(std::size_t index, const IngestJob& job, const ImageProcessor& processor, HashClaims& claims) {
  Outcome out{index, false, {}};
  const auto start = std::chrono::steady_clock::now();
  const ImageFile file = read_image_file(job);
  if (!claims.claim(file.sha256)) {
    out.skipped = true;
    return out;
  }
  out.entry = process_image(job, file, processor);
  out.entry.timings["total"] = seconds_since(start);
  return out;
}

}  // namespace

ImageFile read_image_file(const IngestJob& job) {
  ImageFile file;
  try {
    file.bytes = read_file_bytes(job.file);
    file.sha256 = sha256_hex(file.bytes);
  } catch (const Error& e) {
    file.sha256 = "unreadable:" + job.file.string();
    file.error = e.what();
  }
  return file;
}

ImageEntry process_image(const IngestJob& job, const ImageFile& file, const ImageProcessor& processor) {
  ImageEntry entry;
  if (!file.error.empty()) {
    entry.error = file.error;
  } else {
    try {
      entry = processor(job, file.bytes);
    } catch (const std::exception& e) {
      entry = ImageEntry{};
      entry.status = ImageStatus::failed;
      entry.error = e.what();
    }
  }
  entry.sha256 = file.sha256;
  entry.path = job.file.string();
  entry.pixel_size_um = job.pixel_size_um;
  if (entry.gene.empty()) entry.gene = job.gene;
  if (entry.status == ImageStatus::failed) entry.counts.reset();
  if (!entry.section) entry.section = job.section;
  if (entry.status == ImageStatus::failed && entry.error.empty()) entry.error = "failed without a reason";
  return entry;
}

std::string describe_outcome(const ImageEntry& e) {
  switch (e.status) {
    case ImageStatus::ok: return "ok";
    case ImageStatus::flagged: {
      std::string reasons;
      for (const auto& f : e.flags) reasons += (reasons.empty() ? "" : "; ") + f;
      return "flagged: " + reasons;
    }
    case ImageStatus::failed: return "failed: " + e.error;
  }
  return "?";
}

std::string gene_from_file_name(const std::filesystem::path& file) {
  const std::string name = file.filename().string();
  const std::string gene = name.substr(0, name.find_first_of("_."));
  if (gene.empty()) throw Error(fmt::format("{}: cannot tell the gene from the file name (expected GENE_... or GENE.ext)", file.string()));
  check_gene_name(gene, file.string());
  return gene;
}

std::vector<IngestJob> jobs_from_files(const std::vector<std::filesystem::path>& files, std::optional<int> section,
                                       double pixel_size_um) {
  std::vector<IngestJob> jobs;
  for (const auto& f : files) jobs.push_back({f, gene_from_file_name(f), section, pixel_size_um});
  return jobs;
}

std::vector<IngestJob> read_manifest(const std::filesystem::path& csv, double default_pixel_size_um) {
  return parse_manifest(read_text_file(csv, kMaxManifestBytes), csv.parent_path(), csv.string(), default_pixel_size_um);
}

std::vector<IngestJob> parse_manifest(std::string_view text, const std::filesystem::path& base, const std::string& source,
                                      double default_pixel_size_um) {
  constexpr std::string_view kByteOrderMark = "\xEF\xBB\xBF";  // spreadsheets start UTF-8 CSV with it
  if (text.starts_with(kByteOrderMark)) text.remove_prefix(kByteOrderMark.size());
  std::istringstream in{std::string(text)};
  std::string line;
  int line_number = 0;
  std::vector<std::string> header;
  while (header.empty() && std::getline(in, line)) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") != std::string::npos)
      header = split_csv_line(line, fmt::format("{}:{}", source, line_number));
  }
  std::unordered_map<std::string, std::size_t> column;
  for (std::size_t i = 0; i < header.size(); ++i)
    if (!column.emplace(header[i], i).second)
      throw Error(fmt::format("{}:{}: the header names the column '{}' twice", source, line_number, header[i].substr(0, 40)));
  for (const char* needed : {"file", "gene", "section"})
    if (!column.contains(needed))
      throw Error(fmt::format("{}: the header must name the columns file, gene, section (missing '{}')", source, needed));
  std::vector<IngestJob> jobs;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = fmt::format("{}:{}", source, line_number);
    const auto fields = split_csv_line(line, where);
    if (fields.size() != header.size())
      throw Error(fmt::format("{}: {} fields, the header has {}", where, fields.size(), header.size()));
    const std::filesystem::path file = fields[column["file"]];
    if (file.empty()) throw Error(fmt::format("{}: empty file name", where));
    IngestJob job{file.is_absolute() ? file : base / file, fields[column["gene"]],
                  parse_section(fields[column["section"]], where), default_pixel_size_um};
    if (const auto pixels = column.find("pixel_size_um"); pixels != column.end())
      job.pixel_size_um = parse_pixel_size(fields[pixels->second], default_pixel_size_um, where);
    if (job.gene.empty()) job.gene = gene_from_file_name(job.file);
    check_gene_name(job.gene, where);
    jobs.push_back(std::move(job));
  }
  return jobs;
}

void check_jobs(const std::vector<IngestJob>& jobs, const std::vector<SectionInfo>& sections) {
  std::set<int> known;
  for (const auto& s : sections) known.insert(s.number);
  std::unordered_map<std::string, std::size_t> seen;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const IngestJob& job = jobs[i];
    const std::string which = fmt::format("image {} ({})", i + 1, job.file.string());
    check_gene_name(job.gene, which);
    image::check_pixel_size(job.pixel_size_um, which);
    if (job.section && !known.contains(*job.section)) {
      std::string names;
      for (int n : known) names += (names.empty() ? "" : ", ") + std::to_string(n);
      throw Error(fmt::format("image {} ({}): unknown section {} (the database has: {}); nothing ingested", i + 1,
                              job.file.string(), *job.section, names.empty() ? "none" : names));
    }
    const std::string key = std::filesystem::weakly_canonical(job.file).string();
    const auto [it, fresh] = seen.emplace(key, i);
    if (!fresh)
      throw Error(fmt::format("{} is listed twice (images {} and {}); nothing ingested", job.file.string(),
                              it->second + 1, i + 1));
  }
}

double IngestSummary::images_per_minute() const { return seconds > 0 ? 60.0 * processed() / seconds : 0.0; }

int IngestSummary::processed() const {
  int n = 0;
  for (const auto& [status, count] : stored) n += count;
  return n;
}

void IngestSummary::record(const ImageEntry& e) {
  ++stored[e.status];
  if (e.status != ImageStatus::ok) problems.push_back(e.path + ": " + describe_outcome(e));
}

IngestSummary ingest(Database& db, const std::vector<IngestJob>& jobs, const ImageProcessor& processor,
                     const IngestOptions& options) {
  check_jobs(jobs, db.sections());
  const auto start = std::chrono::steady_clock::now();
  IngestSummary summary;
  summary.jobs = static_cast<int>(jobs.size());

  HashClaims claims(db.image_hashes());
  const int workers = std::max(1, std::min<int>(options.workers, static_cast<int>(jobs.size())));
  OutcomeQueue queue(2 * static_cast<std::size_t>(workers));
  queue.set_producers(workers);
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (int w = 0; w < workers; ++w) {
    threads.emplace_back([&] {
      for (std::size_t i = next++; i < jobs.size() && !stop; i = next++)
        if (!queue.push(process_job(i, jobs[i], processor, claims))) break;
      queue.producer_done();
    });
  }

  Progress progress(options.progress, summary.jobs, "images");
  std::exception_ptr write_error;
  while (auto outcome = queue.pop()) {
    const std::string name = jobs[outcome->job].file.filename().string();
    if (outcome->skipped) {
      ++summary.skipped;
      progress.advance(name + ": already stored", false);
      continue;
    }
    try {
      db.add_image(outcome->entry);
    } catch (...) {
      write_error = std::current_exception();
      stop = true;
      queue.stop();
      break;
    }
    summary.record(outcome->entry);
    progress.advance(name + ": " + describe_outcome(outcome->entry));
  }
  for (auto& t : threads) t.join();
  progress.finish();
  summary.seconds = seconds_since(start);
  if (write_error) std::rethrow_exception(write_error);
  return summary;
}

std::string format_summary(const IngestSummary& summary, const std::map<ImageStatus, int>& database_totals) {
  auto count = [](const std::map<ImageStatus, int>& m, ImageStatus s) {
    const auto it = m.find(s);
    return it == m.end() ? 0 : it->second;
  };
  std::string out = fmt::format(
      "ingest: {} images: {} ok, {} flagged, {} failed, {} already stored; {} in {} ({:.1f} images/min)\n",
      summary.jobs, count(summary.stored, ImageStatus::ok), count(summary.stored, ImageStatus::flagged),
      count(summary.stored, ImageStatus::failed), summary.skipped, summary.processed(),
      Progress::format_duration(summary.seconds), summary.images_per_minute());
  for (const auto& p : summary.problems) out += "  " + p + "\n";
  out += fmt::format("database: {} ok, {} flagged, {} failed\n", count(database_totals, ImageStatus::ok),
                     count(database_totals, ImageStatus::flagged), count(database_totals, ImageStatus::failed));
  return out;
}

}  // namespace geneatlas::pipeline
