#pragma once
// The ingest engine: images in, one committed transaction per image out.
//
// Worker threads read each file, hash it (SHA-256 of its bytes), skip it when the database
// already holds that hash, and run the pluggable ImageProcessor (decode, analyse, fit,
// count); one writer (the calling thread, which owns the Database) stores each result in
// its own transaction. So a crash or kill loses at most the images in flight, never
// corrupts the database, and running the same ingest again resumes where it stopped.
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "geneatlas/image/pixel_size.h"
#include "geneatlas/store/database.h"

namespace geneatlas::pipeline {

struct IngestJob {
  std::filesystem::path file;
  std::string gene;
  std::optional<int> section;  // absent: the processor finds it
  double pixel_size_um = image::kDefaultPixelSizeUm;  // stored with the image
};

// Processes one image file given its bytes. It fills the entry's status, section, flags,
// fit, fit_error, error, timings, width, height and (unless failed) counts; the engine
// fills path, sha256 and gene. A damaged or non-brain image is reported either as a failed
// entry or by throwing geneatlas::Error, whose message becomes the stored reason.
// Called from several threads at once.
using ImageProcessor = std::function<store::ImageEntry(const IngestJob& job, std::span<const std::uint8_t> bytes)>;

// A job's file as read: its bytes and their content hash (SHA-256, hash.h). A file that
// cannot be read has no bytes, the key "unreadable:PATH" (so a re-run does not retry it
// until it is readable) and `error` says why.
struct ImageFile {
  std::vector<std::uint8_t> bytes;
  std::string sha256;
  std::string error;
};
ImageFile read_image_file(const IngestJob& job);

// What an ingest stores for a job: the processor's entry for the file's bytes (a thrown
// error, or an unreadable file, becomes a failed entry with its reason), completed with
// the job's path, gene, section and pixel size and the file's hash. The same in every
// engine (threads here, MPI ranks in cluster.h), so they store the same answers.
store::ImageEntry process_image(const IngestJob& job, const ImageFile& file, const ImageProcessor& processor);

// "ok", "flagged: REASONS" or "failed: REASON": an entry as progress and summaries show it.
std::string describe_outcome(const store::ImageEntry& entry);

// The gene a file name names: its name up to the first '_' or '.', e.g. "Npy_s06_2.png"
// and "Npy.png" both name Npy. Throws geneatlas::Error when that is empty or not UTF-8.
std::string gene_from_file_name(const std::filesystem::path& file);

// One job per file, gene from its name; `section` for all (absent: found by the processor)
// and `pixel_size_um` for all.
std::vector<IngestJob> jobs_from_files(const std::vector<std::filesystem::path>& files, std::optional<int> section,
                                       double pixel_size_um = image::kDefaultPixelSizeUm);

// Gene names are UTF-8 text of 1 to this many bytes.
inline constexpr std::size_t kMaxGeneNameBytes = 200;
inline constexpr std::uint64_t kMaxManifestBytes = std::uint64_t{256} << 20;

// A CSV manifest with a header naming the columns file, gene, section (any order, each
// once; quoted fields allowed; a leading UTF-8 byte order mark ignored; an empty section
// means "find it", an empty gene "from the file name"), and optionally pixel_size_um (µm
// per pixel; empty: `default_pixel_size_um`). Relative file paths are relative to the
// manifest's folder. Throws geneatlas::Error naming the line for a missing or repeated
// column, a bad section number, a pixel size outside image::kMinPixelSizeUm ..
// kMaxPixelSizeUm, a gene name that is not UTF-8 or a wrong field count.
std::vector<IngestJob> read_manifest(const std::filesystem::path& csv,
                                     double default_pixel_size_um = image::kDefaultPixelSizeUm);
// The same for the manifest's text; `base` resolves relative paths, `source` names it.
std::vector<IngestJob> parse_manifest(std::string_view text, const std::filesystem::path& base, const std::string& source,
                                      double default_pixel_size_um = image::kDefaultPixelSizeUm);

// Throws geneatlas::Error, before anything is processed, when a job names a section that
// `sections` lacks, has a pixel size out of range or a gene name that is not UTF-8 text,
// or the same file appears twice (both with their positions).
void check_jobs(const std::vector<IngestJob>& jobs, const std::vector<store::SectionInfo>& sections);

struct IngestOptions {
  int workers = 2;
  // Where progress goes (nullptr: silent); a bar with rate and ETA when it is a
  // terminal, one plain line per image otherwise.
  std::FILE* progress = stderr;
};

struct IngestSummary {
  int jobs = 0;
  int skipped = 0;  // already in the database (same content hash)
  std::map<store::ImageStatus, int> stored;  // by status, this run
  std::vector<std::string> problems;  // "file: reason" for every failed or flagged image
  double seconds = 0;
  double images_per_minute() const;
  int processed() const;
  void record(const store::ImageEntry& stored_entry);  // one more stored image of this run
};

// Runs the jobs (check_jobs first) and returns what this run did. Throws geneatlas::Error
// only when the database itself cannot be written; what was committed stays.
IngestSummary ingest(store::Database& db, const std::vector<IngestJob>& jobs, const ImageProcessor& processor,
                     const IngestOptions& options = {});

// Human-readable closing summary: this run, and the whole database by status.
std::string format_summary(const IngestSummary& summary, const std::map<store::ImageStatus, int>& database_totals);

}  // namespace geneatlas::pipeline
