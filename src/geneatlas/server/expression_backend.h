#pragma once
// What the server asks of an expression database: genes, per-quad expression maps,
// images with their fits, queries, and saving a corrected fit. The store and the query
// engine implement it (database_backend.h); tests use a small in-memory one. Methods are
// called from many request threads at once; implementations must allow that.
//
// Unknown genes, images or sections are reported by throwing HttpError 404 (http_error.h)
// with a message naming them; bad input to the store by geneatlas::Error (answered 400).
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/server/query_request.h"

namespace geneatlas::server {

struct GeneSummary {
  std::string name;
  std::vector<std::string> aliases;
  std::vector<int> sections;  // sections with an image of this gene
};

struct ImageSummary {
  std::int64_t id = 0;
  std::string gene;
  int section = 0;
  std::string file;
  std::string status;               // "ok", "flagged" or "failed"
  std::vector<std::string> flags;   // reasons, for a flagged image
  std::optional<double> fit_error;
  bool used = false;                // the image the gene's expression at its section comes from
  int width = 0, height = 0;        // pixels
  double pixel_size_um = 0;         // micrometres per pixel it was analysed at
  std::int64_t cells = 0;           // cells counted in the fitted mesh
  bool corrected = false;           // its fit was corrected by hand (PUT .../fit)
};

// A gene's expression at one section and level, per quad in quad-tree order.
struct ExpressionMap {
  std::int64_t image = 0;                     // the image the data come from
  std::vector<std::optional<double>> average;  // 0 none .. 3 high; empty when no cells
  std::vector<std::uint32_t> cells;
};

struct RankedGene {
  std::string gene;
  double error = 0;
};

struct QueryAnswer {
  std::vector<RankedGene> results;  // ascending error, ties by gene name
  std::string engine;               // "multi-resolution" or "exhaustive"
};

class ExpressionBackend {
 public:
  virtual ~ExpressionBackend() = default;

  // Genes whose name or an alias starts with `prefix` (case-insensitive), by name.
  virtual std::vector<GeneSummary> genes_with_prefix(std::string_view prefix, int limit) const = 0;
  virtual ExpressionMap expression(const std::string& gene, int section, int level) const = 0;
  virtual std::vector<ImageSummary> images(const std::optional<std::string>& gene, std::optional<int> section) const = 0;
  virtual ImageSummary image(std::int64_t id) const = 0;
  // The image's pixels, 8-bit gray or BGR.
  virtual cv::Mat image_pixels(std::int64_t id) const = 0;
  // The fitted level-0 vertices in image pixels (x right, y down), one row per atlas vertex.
  virtual Positions fitted_control_points(std::int64_t id) const = 0;
  // Stores corrected level-0 vertices (pixels) for the image, re-counts its cells in the
  // new fitted mesh and returns the updated image. Throws geneatlas::Error when the
  // points do not fit the image (wrong count, outside the image, folded mesh).
  virtual ImageSummary save_fit(std::int64_t id, const Positions& control_points) = 0;
  virtual QueryAnswer query(const QueryRequest& request) const = 0;
};

}  // namespace geneatlas::server
