#include "geneatlas/pipeline/cluster_messages.h"

#include <cstring>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::pipeline {

namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& what) { throw Error("ingest message: " + what); }

std::vector<std::uint8_t> frame(const json& header, std::size_t tail_bytes) {
  const std::vector<std::uint8_t> cbor = json::to_cbor(header);
  std::vector<std::uint8_t> out(4 + cbor.size());
  const auto n = static_cast<std::uint32_t>(cbor.size());
  for (int i = 0; i < 4; ++i) out[i] = static_cast<std::uint8_t>(n >> (8 * i));
  std::memcpy(out.data() + 4, cbor.data(), cbor.size());
  out.reserve(out.size() + tail_bytes);
  return out;
}

struct Framed {
  json header;
  std::span<const std::uint8_t> tail;
};

Framed unframe(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < 4) fail("truncated (no header length)");
  std::uint32_t n = 0;
  for (int i = 0; i < 4; ++i) n |= std::uint32_t{bytes[i]} << (8 * i);
  if (bytes.size() - 4 < n) fail(fmt::format("truncated (header of {} bytes, {} left)", n, bytes.size() - 4));
  Framed out;
  out.header = json::from_cbor(bytes.subspan(4, n));
  if (!out.header.is_object()) fail("the header is not a CBOR map");
  out.tail = bytes.subspan(4 + n);
  return out;
}

// A header field, with the field named when it is missing or of the wrong type.
template <typename T>
T field(const json& header, const char* key) {
  const auto it = header.find(key);
  if (it == header.end()) fail(fmt::format("no field '{}'", key));
  try {
    return it->get<T>();
  } catch (const json::exception&) {
    fail(fmt::format("field '{}' has the wrong type", key));
  }
}

std::optional<int> optional_int(const json& header, const char* key) {
  const auto it = header.find(key);
  if (it == header.end() || it->is_null()) return std::nullopt;
  return field<int>(header, key);
}

}  // namespace

std::vector<std::uint8_t> pack_job(const JobMessage& m) {
  const json header = {{"index", m.index},
                       {"file", m.job.file.string()},
                       {"gene", m.job.gene},
                       {"section", m.job.section ? json(*m.job.section) : json()},
                       {"pixel_size_um", m.job.pixel_size_um},
                       {"sha256", m.sha256}};
  std::vector<std::uint8_t> out = frame(header, m.bytes.size());
  out.insert(out.end(), m.bytes.begin(), m.bytes.end());
  return out;
}

JobMessage unpack_job(std::span<const std::uint8_t> bytes) {
  try {
    const Framed f = unframe(bytes);
    JobMessage m;
    m.index = field<std::size_t>(f.header, "index");
    m.job.file = field<std::string>(f.header, "file");
    m.job.gene = field<std::string>(f.header, "gene");
    m.job.section = optional_int(f.header, "section");
    m.job.pixel_size_um = field<double>(f.header, "pixel_size_um");
    m.sha256 = field<std::string>(f.header, "sha256");
    m.bytes.assign(f.tail.begin(), f.tail.end());
    return m;
  } catch (const json::exception& e) {
    fail(fmt::format("a job's header is not valid CBOR ({})", e.what()));
  }
}

std::vector<std::uint8_t> pack_result(const ResultMessage& m) {
  const store::ImageEntry& e = m.entry;
  if (e.counts) fail(fmt::format("{}: counts must be encoded before they are sent", e.path));
  json counts;
  std::size_t tail = 0;
  if (e.encoded_counts) {
    json sizes = json::array();
    for (const auto& level : e.encoded_counts->levels) {
      sizes.push_back(level.size());
      tail += level.size();
    }
    counts = {{"fine_level", e.encoded_counts->fine_level},
              {"total_cells", e.encoded_counts->total_cells},
              {"sizes", sizes}};
  }
  json summaries = json::array();
  for (const store::DerivedSummary& summary : e.summaries) {
    summaries.push_back({{"kind", summary.kind}, {"size", summary.bytes.size()}});
    tail += summary.bytes.size();
  }
  const json header = {{"index", m.index},
                       {"path", e.path},
                       {"sha256", e.sha256},
                       {"gene", e.gene},
                       {"section", e.section ? json(*e.section) : json()},
                       {"status", store::status_name(e.status)},
                       {"flags", e.flags},
                       {"fit", e.fit},
                       {"fit_error", e.fit_error ? json(*e.fit_error) : json()},
                       {"error", e.error},
                       {"timings", e.timings},
                       {"width", e.width},
                       {"height", e.height},
                       {"pixel_size_um", e.pixel_size_um},
                       {"counts", counts},
                       {"summaries", summaries}};
  std::vector<std::uint8_t> out = frame(header, tail);
  if (e.encoded_counts)
    for (const auto& level : e.encoded_counts->levels) out.insert(out.end(), level.begin(), level.end());
  for (const store::DerivedSummary& summary : e.summaries) out.insert(out.end(), summary.bytes.begin(), summary.bytes.end());
  return out;
}

ResultMessage unpack_result(std::span<const std::uint8_t> bytes) {
  try {
    const Framed f = unframe(bytes);
    ResultMessage m;
    store::ImageEntry& e = m.entry;
    m.index = field<std::size_t>(f.header, "index");
    e.path = field<std::string>(f.header, "path");
    e.sha256 = field<std::string>(f.header, "sha256");
    e.gene = field<std::string>(f.header, "gene");
    e.section = optional_int(f.header, "section");
    e.status = store::parse_status(field<std::string>(f.header, "status"));
    e.flags = field<std::vector<std::string>>(f.header, "flags");
    e.fit = field<json>(f.header, "fit");
    if (const json fit_error = field<json>(f.header, "fit_error"); !fit_error.is_null())
      e.fit_error = field<double>(f.header, "fit_error");
    e.error = field<std::string>(f.header, "error");
    e.timings = field<json>(f.header, "timings");
    e.width = field<int>(f.header, "width");
    e.height = field<int>(f.header, "height");
    e.pixel_size_um = field<double>(f.header, "pixel_size_um");
    const json counts = field<json>(f.header, "counts");
    std::size_t at = 0;
    const auto take_tail = [&](std::size_t size, const char* what) {
      if (f.tail.size() - at < size) fail(fmt::format("{}: the {} are truncated", e.path, what));
      std::vector<std::uint8_t> part(f.tail.begin() + static_cast<std::ptrdiff_t>(at),
                                     f.tail.begin() + static_cast<std::ptrdiff_t>(at + size));
      at += size;
      return part;
    };
    if (!counts.is_null()) {
      store::EncodedCounts c;
      c.fine_level = field<int>(counts, "fine_level");
      c.total_cells = field<std::uint64_t>(counts, "total_cells");
      for (const std::size_t size : field<std::vector<std::size_t>>(counts, "sizes"))
        c.levels.push_back(take_tail(size, "count blobs"));
      e.encoded_counts = std::move(c);
    }
    const json summaries = field<json>(f.header, "summaries");
    if (!summaries.is_array()) fail("'summaries' is not a list");
    for (const json& summary : summaries) {
      const auto kind = field<std::string>(summary, "kind");
      e.summaries.push_back({kind, take_tail(field<std::size_t>(summary, "size"), "summaries")});
    }
    if (at != f.tail.size()) fail(fmt::format("{}: {} bytes after the count blobs and summaries", e.path, f.tail.size() - at));
    return m;
  } catch (const json::exception& e) {
    fail(fmt::format("a result's header is not valid CBOR ({})", e.what()));
  }
}

std::vector<std::uint8_t> pack_sections(const std::vector<atlas::Atlas>& sections) {
  json all = json::array();
  for (const atlas::Atlas& a : sections) all.push_back(atlas::to_json(a));
  return frame({{"sections", all}}, 0);
}

std::vector<atlas::Atlas> unpack_sections(std::span<const std::uint8_t> bytes) {
  try {
    const Framed f = unframe(bytes);
    std::vector<atlas::Atlas> sections;
    const json all = field<json>(f.header, "sections");
    if (!all.is_array()) fail("'sections' is not a list");
    for (const json& a : all) sections.push_back(atlas::atlas_from_json(a, "ingest message: section"));
    return sections;
  } catch (const json::exception& e) {
    fail(fmt::format("the sections' header is not valid CBOR ({})", e.what()));
  }
}

}  // namespace geneatlas::pipeline
