#pragma once
// The expression database (paper sec. 4.1): one SQLite file holding the atlas sections,
// their regions, the genes, every ingested image with its status and fit, and per image
// the per-quad cell counts at the fine level (5) and every coarser level (docs/store.md).
//
// This is the only code that touches SQL. A Database is one SQLite connection: use it
// from one thread at a time, and open one per thread. Many readers may work while one
// writer ingests (WAL mode); a writer waits up to the busy timeout for another.
//
// A file that is not a geneatlas database, or one from a newer schema, is refused with a
// geneatlas::Error and left untouched; one from an older schema is upgraded when opened
// read-write.
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_set>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/core/ids.h"
#include "geneatlas/image/pixel_size.h"
#include "geneatlas/store/counts.h"
#include "geneatlas/store/encoding.h"

namespace geneatlas::store {

// PRAGMA application_id of every geneatlas database: the bytes "GADB".
inline constexpr std::int32_t kApplicationId = 0x47414442;
// PRAGMA user_version: the schema this build writes. It reads files from
// kOldestSchemaVersion on, and upgrades an older one when it opens it read-write.
inline constexpr int kSchemaVersion = 3;
inline constexpr int kOldestSchemaVersion = 1;
// The level whose counts an ingest stores (the paper's k = 5).
inline constexpr int kFineLevel = 5;

enum class OpenMode {
  read_only,   // the file must exist
  read_write,  // creates and initialises the file when absent or empty
};

// ok: counted, no flags. flagged: counted, with reasons (a doubtful fit, a faint image);
// kept but not used for queries by default. failed: not counted (unreadable, not a brain).
enum class ImageStatus { ok, flagged, failed };
const char* status_name(ImageStatus status);
ImageStatus parse_status(std::string_view name);  // throws geneatlas::Error

struct SectionInfo {
  int number = 0;
  std::string name;
  int num_level0_quads = 0;
  int num_regions = 0;
  int fine_level = kFineLevel;
  int num_fine_quads() const { return num_level0_quads << (2 * fine_level); }
};

struct GeneInfo {
  GeneId id;
  std::string name;
  std::vector<std::string> aliases;
};

// Data a consumer derives from an image's counts and keeps under its own kind name
// (Database::put_summary).
struct DerivedSummary {
  std::string kind;
  std::vector<std::uint8_t> bytes;
};

// What an ingest stores for one image, in one transaction.
struct ImageEntry {
  std::string path;    // as given to the ingest
  std::string sha256;  // content hash (hash.h), unique in the database
  std::string gene;    // created when new
  std::optional<int> section;  // a section of the database; absent only when failed
  ImageStatus status = ImageStatus::failed;
  std::vector<std::string> flags;  // reasons, for a flagged image
  nlohmann::json fit;              // fit result (null when there is none)
  std::optional<double> fit_error;  // fit residual; lower is better
  std::string error;               // why a failed image failed
  nlohmann::json timings = nlohmann::json::object();  // seconds per stage
  int width = 0, height = 0;       // pixels
  // Micrometres per pixel the image was analysed at (so a re-count analyses it alike).
  double pixel_size_um = image::kDefaultPixelSizeUm;
  // Counts at the section's fine level; unless failed, either these or encoded_counts
  // (the same counts at every level, already encoded: encode_levels); neither when failed.
  std::optional<CountGrid> counts;
  std::optional<EncodedCounts> encoded_counts;
  // Summaries of those counts, stored with them (whoever computed the counts computes
  // these too, so the single writer of an MPI ingest does not: docs/cluster.md).
  std::vector<DerivedSummary> summaries;
};

struct ImageRecord : ImageEntry {
  std::int64_t id = 0;
  bool preferred = false;   // chosen by a person over the automatic choice
  std::string ingested_at;  // UTC, ISO 8601
};

enum class ImagePolicy {
  unflagged_only,  // default: the best-fitting image with status ok (or a preferred one)
  allow_flagged,   // also flagged images, after every unflagged one
};

// The image that stands for a gene at a section, and why it was chosen.
struct ExpressionRef {
  GeneId gene;
  std::string gene_name;
  std::int64_t image_id = 0;
  ImageStatus status = ImageStatus::ok;
  bool preferred = false;
  std::optional<double> fit_error;
  int candidates = 0;  // images of this gene at this section that were eligible
};

class Database {
 public:
  static Database open(const std::filesystem::path& file, OpenMode mode);
  ~Database();
  Database(Database&&) noexcept;
  Database& operator=(Database&&) noexcept;

  const std::filesystem::path& file() const;
  bool read_only() const;

  // --- sections and regions
  // Stores a section's atlas (its JSON, regions, fine level). Adding the same atlas again
  // does nothing; a different atlas under an existing number throws geneatlas::Error.
  void add_section(const atlas::Atlas& section, int fine_level = kFineLevel);
  std::vector<SectionInfo> sections() const;
  bool has_section(int number) const;
  SectionInfo section(int number) const;  // throws geneatlas::Error naming the known ones
  atlas::Atlas section_atlas(int number) const;
  // How often what the section's queries read has changed: an image added to the section,
  // a fit corrected, an image preferred, each counted in its own transaction. A reader
  // compares two values to notice another connection's (another process's) writes. 0 for
  // a version-1 file opened read-only until a writer upgrades it. Throws for an unknown
  // section.
  std::int64_t section_changes(int number) const;
  std::vector<atlas::Region> regions(int section) const;

  // --- genes (names and aliases match case-insensitively)
  GeneId add_gene(std::string_view name);  // the existing id when present
  void add_gene_alias(GeneId gene, std::string_view alias);
  std::vector<GeneInfo> genes() const;  // sorted by name
  std::optional<GeneInfo> find_gene(std::string_view name_or_alias) const;
  // Genes whose name starts with `prefix` (case-insensitive), by name. A failed image
  // keeps a gene row too (its manifest's gene, or its file name's); with_counted_images
  // lists only genes with an image that was counted (ok or flagged), as the server does.
  enum class GeneListing { all, with_counted_images };
  std::vector<GeneInfo> genes_with_prefix(std::string_view prefix, int limit, GeneListing listing = GeneListing::all) const;

  // --- images
  // Stores an image and (unless failed) its counts at the fine level and every coarser
  // one, all in one transaction. Throws geneatlas::Error when the hash is already stored,
  // the section is unknown, or the counts do not match the section's fine mesh.
  std::int64_t add_image(const ImageEntry& entry);
  // Stores images in one transaction (all or none, so each image stays whole), with the
  // same checks as add_image, plus: two entries with one hash are refused. Returns their
  // ids in order. One commit for many images: what a single writer fed by many workers
  // needs to keep up (docs/cluster.md).
  std::vector<std::int64_t> add_images(std::span<const ImageEntry> entries);
  // Replaces an image's fit, status and counts (a technician's corrected fit), in one
  // transaction.
  void update_image_fit(std::int64_t image_id, const nlohmann::json& fit, std::optional<double> fit_error,
                        ImageStatus status, const std::vector<std::string>& flags, const CountGrid& counts);
  std::optional<std::int64_t> image_with_hash(std::string_view sha256) const;
  std::unordered_set<std::string> image_hashes() const;
  ImageRecord image(std::int64_t id) const;  // without counts; throws when unknown
  // Images, optionally of one gene and/or one section, by id; without counts.
  std::vector<ImageRecord> images(std::optional<GeneId> gene = {}, std::optional<int> section = {}) const;
  std::map<ImageStatus, int> status_counts() const;
  // Makes this image the one used for its gene and section, whatever its fit or flags.
  void set_preferred_image(std::int64_t image_id);

  // --- expression
  std::optional<ExpressionRef> chosen_image(GeneId gene, int section,
                                            ImagePolicy policy = ImagePolicy::unflagged_only) const;
  // One entry per gene that has an eligible image at the section, sorted by gene name.
  std::vector<ExpressionRef> expressions(int section, ImagePolicy policy = ImagePolicy::unflagged_only) const;
  // An image's counts at level 0..fine level (quad-tree order; quads of that level).
  CountGrid image_counts(std::int64_t image_id, int level) const;
  // Quads [first, last) of that level only, reading only the stored chunks they fall in
  // (encoding.h), so a query can fetch one region's fine data.
  std::vector<CellCounts> image_counts_range(std::int64_t image_id, int level, std::size_t first,
                                             std::size_t last) const;
  // The chosen image's counts; throws geneatlas::Error when the gene has none there.
  CountGrid gene_counts(std::string_view gene, int section, int level,
                        ImagePolicy policy = ImagePolicy::unflagged_only) const;
  // Stored bytes of an image's counts at one level.
  std::size_t counts_bytes(std::int64_t image_id, int level) const;
  // The stored, encoded counts themselves (encoding.h), for a reader that decodes the parts
  // it needs as it goes (read_layout, decode_range).
  std::vector<std::uint8_t> counts_blob(std::int64_t image_id, int level) const;

  // --- derived summaries that a consumer (the query engine) computes from the counts
  // and keeps under its own kind name; removed with the image's counts when they change.
  void put_summary(std::int64_t image_id, std::string_view kind, std::span<const std::uint8_t> bytes);
  std::optional<std::vector<std::uint8_t>> summary(std::int64_t image_id, std::string_view kind) const;

  // PRAGMA integrity_check and foreign_key_check; throws geneatlas::Error with the report
  // unless both are clean.
  void check_integrity() const;

 private:
  struct Impl;
  explicit Database(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace geneatlas::store
