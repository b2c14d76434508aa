#pragma once
// The messages between an MPI ingest's coordinator (rank 0) and its workers (cluster.h), as
// bytes, so that the wire format is tested without MPI. Each is a 4-byte little-endian
// length, a CBOR header (exact doubles, so a fit record arrives bit for bit) and a raw
// tail: the image file's bytes in a job, the encoded count blobs and summaries in a result.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/pipeline/ingest.h"

namespace geneatlas::pipeline {

// One image for a worker: the job, the file's hash and its bytes.
struct JobMessage {
  std::size_t index = 0;  // in the coordinator's job list
  IngestJob job;
  std::string sha256;
  std::vector<std::uint8_t> bytes;
};
std::vector<std::uint8_t> pack_job(const JobMessage& message);
JobMessage unpack_job(std::span<const std::uint8_t> bytes);

// A worker's answer: the entry to store, its counts (unless failed) in `encoded_counts`,
// with the summaries the worker derived from them.
struct ResultMessage {
  std::size_t index = 0;
  store::ImageEntry entry;
};
// Throws geneatlas::Error when the entry holds plain counts (encode them first).
std::vector<std::uint8_t> pack_result(const ResultMessage& message);
ResultMessage unpack_result(std::span<const std::uint8_t> bytes);

// The atlas sections every worker fits to (their JSON, docs/formats.md).
std::vector<std::uint8_t> pack_sections(const std::vector<atlas::Atlas>& sections);
std::vector<atlas::Atlas> unpack_sections(std::span<const std::uint8_t> bytes);

// All unpack_* throw geneatlas::Error ("ingest message: ...") for bytes that are not such a
// message: truncated, a header that is not CBOR or lacks a field, a tail of the wrong size.

}  // namespace geneatlas::pipeline
