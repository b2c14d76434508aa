// `ingest`: images into the expression database (docs/store.md), also under MPI (docs/cluster.md).
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/large_buffers.h"
#include "geneatlas/pipeline/cluster.h"
#include "geneatlas/pipeline/ingest.h"
#include "geneatlas/pipeline/processor.h"
#include "geneatlas/query/store_source.h"

namespace geneatlas::cli {

namespace {

void add_ingest_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("ingest", "Add gene expression images to a database (resumable)");
  static std::string db_file, manifest, atlas_path;
  static std::vector<std::string> images;
  static int section = 0;
  static int jobs = 2;
  static double pixel_size_um = image::kDefaultPixelSizeUm;
  cmd->add_option("--db", db_file, "Database file (created when absent)")->required();
  cmd->add_option("--manifest", manifest, "CSV with columns file,gene,section[,pixel_size_um]")
      ->check(CLI::ExistingFile);
  static pipeline::ProcessorOptions processing;
  processing.summarize = query::ingest_summaries;  // where each image is processed, not on the writer
  add_pixel_size_option(cmd, pixel_size_um,
                        "Micrometres per pixel of the images (a manifest's pixel_size_um column overrides it)")
      ->capture_default_str();
  add_max_pixels_option(cmd, processing.decode);
  cmd->add_option("--section", section, "Atlas section of every image (default: found by fitting)");
  cmd->add_option("--atlas", atlas_path, "Atlas sections for a new database (default: the built-in set)");
  cmd->add_option("--jobs", jobs, "Images processed at once")->check(CLI::Range(1, 64));
  cmd->add_option("images", images, "Image files; the gene is the file name up to its first '_' or '.'");
  cmd->callback([cmd] {
    keep_large_buffers_in_the_heap();
    if (manifest.empty() == images.empty()) throw Error("ingest: give either image files or --manifest, not both");
    if (!manifest.empty() && cmd->count("--section") > 0)
      throw Error("ingest: --section applies to image files; a manifest has its own section column");
    // Under mpirun or srun: rank 0 coordinates, the others process (docs/cluster.md).
    const auto mpi = pipeline::MpiSession::join_if_launched();
    const bool cluster = mpi && mpi->size() > 1;
    if (cluster && mpi->rank() != 0) {
      pipeline::serve_ingest(mpi->world(), [](std::vector<atlas::Atlas> sections) {
        return pipeline::make_image_processor(std::move(sections), processing);
      });
      return;
    }
    std::optional<store::Database> db;
    std::vector<pipeline::IngestJob> work;
    try {
      db = store::Database::open(db_file, store::OpenMode::read_write);
      // A new database takes the atlas set; an existing one keeps the sections it has,
      // unless --atlas adds some (the same atlas twice is a no-op, a different one an error).
      if (db->sections().empty() || !atlas_path.empty())
        for (const atlas::Atlas& a : atlas::atlas_set_or_default(atlas_path)) db->add_section(a);
      work = manifest.empty()
                 ? pipeline::jobs_from_files({images.begin(), images.end()},
                                             cmd->count("--section") > 0 ? std::optional<int>(section) : std::nullopt,
                                             pixel_size_um)
                 : pipeline::read_manifest(manifest, pixel_size_um);
    } catch (...) {
      if (cluster) pipeline::cancel_ingest(mpi->world());
      throw;
    }
    pipeline::IngestSummary summary;
    if (cluster) {
      if (cmd->count("--jobs") > 0)
        std::cerr << "ingest: --jobs is ignored under MPI: each rank processes one image at a time\n";
      summary = pipeline::coordinate_ingest(mpi->world(), *db, work, {stderr});
    } else {
      std::vector<atlas::Atlas> sections;
      for (const auto& info : db->sections()) sections.push_back(db->section_atlas(info.number));
      summary = pipeline::ingest(*db, work, pipeline::make_image_processor(std::move(sections), processing), {jobs, stderr});
    }
    std::cout << pipeline::format_summary(summary, db->status_counts());
    // The query's summaries of images stored without them (by an older version), so that a
    // query opens without reading level 5.
    const int summarized = query::store_query_summaries(*db);
    if (summarized > 0) std::cout << fmt::format("stored query summaries of {} images\n", summarized);
    // A script must see that images failed (they are stored as failed and not retried).
    if (const auto failed = summary.stored.find(store::ImageStatus::failed); failed != summary.stored.end())
      throw Error(fmt::format("ingest: {} of the {} images failed (listed above)", failed->second, summary.jobs));
  });
}

const CommandRegistrar ingest_registrar{50, add_ingest_command};

}  // namespace
}  // namespace geneatlas::cli
