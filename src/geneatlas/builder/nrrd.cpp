#include "geneatlas/builder/nrrd.h"

#include <algorithm>
#include <cstring>
#include <map>
#include <sstream>

#include <fmt/format.h>
#include <zlib.h>

#include "geneatlas/core/error.h"
#include "geneatlas/core/file_input.h"

namespace geneatlas::builder {
namespace {

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string::npos) return "";
  return s.substr(first, s.find_last_not_of(" \t\r") - first + 1);
}

// Inflates into a buffer grown as data arrive (up to `expected` bytes), so a header that
// promises far more than the stream holds costs no allocation.
std::vector<unsigned char> gunzip(std::span<const std::uint8_t> packed, std::size_t expected,
                                  const std::string& source) {
  std::vector<unsigned char> out(std::min<std::size_t>(expected, std::size_t{1} << 20));
  z_stream stream{};
  if (inflateInit2(&stream, 15 + 32) != Z_OK) throw Error(source + ": cannot start gzip decoder");
  stream.next_in = const_cast<unsigned char*>(packed.data());
  int status = Z_OK;
  std::size_t fed = 0;
  while (status == Z_OK) {
    if (stream.total_out == out.size()) {
      if (out.size() == expected) break;
      out.resize(std::min(expected, 2 * out.size()));
    }
    const std::size_t in_chunk = std::min<std::size_t>(packed.size() - fed, 1u << 30);
    stream.avail_in = static_cast<uInt>(in_chunk);
    stream.next_in = const_cast<unsigned char*>(packed.data() + fed);
    const std::size_t room = std::min<std::size_t>(out.size() - stream.total_out, 1u << 30);
    stream.next_out = out.data() + stream.total_out;
    stream.avail_out = static_cast<uInt>(room);
    status = inflate(&stream, Z_NO_FLUSH);
    fed += in_chunk - stream.avail_in;
    if (status == Z_BUF_ERROR && fed < packed.size()) status = Z_OK;  // output was full
  }
  const std::size_t produced = stream.total_out;
  inflateEnd(&stream);
  if ((status != Z_STREAM_END && status != Z_OK && status != Z_BUF_ERROR) || produced != expected)
    throw Error(fmt::format("{}: gzip data holds {} bytes, the header promises {} ({})", source,
                            produced, expected, status == Z_DATA_ERROR ? "corrupt data" : "truncated"));
  return out;
}

// The next line of `text` from `at` (without its '\n'); `at` moves past it.
std::string next_line(std::string_view text, std::size_t& at) {
  const std::size_t end = std::min(text.find('\n', at), text.size());
  std::string line(text.substr(at, end - at));
  at = std::min(end + 1, text.size());
  return line;
}

}  // namespace

LabelVolume read_nrrd(const std::filesystem::path& file, std::uint64_t max_voxels) {
  return parse_nrrd(read_file_bytes(file), file.string(), max_voxels);
}

LabelVolume parse_nrrd(std::span<const std::uint8_t> bytes, const std::string& source, std::uint64_t max_voxels) {
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  std::size_t at = 0;
  std::string line = next_line(text, at);
  if (line.rfind("NRRD000", 0) != 0)
    throw Error(fmt::format("{}: not a NRRD file (first line \"{}\", expected NRRD000N)", source,
                            trim(line).substr(0, 40)));
  std::map<std::string, std::string> fields;
  while (at < text.size()) {
    line = trim(next_line(text, at));
    if (line.empty()) break;  // blank line ends the header
    if (line[0] == '#') continue;
    const auto colon = line.find(": ");
    if (colon == std::string::npos) continue;  // "key:=value" key/value pairs are ignored
    fields[line.substr(0, colon)] = trim(line.substr(colon + 2));
  }
  auto field = [&](const char* key) -> const std::string& {
    auto it = fields.find(key);
    if (it == fields.end()) throw Error(fmt::format("{}: NRRD header has no \"{}\" field", source, key));
    return it->second;
  };
  if (field("dimension") != "3")
    throw Error(fmt::format("{}: NRRD dimension is {}, expected 3", source, field("dimension")));
  const std::string& type = field("type");
  int sample_bytes = 0;
  if (type == "uint32" || type == "unsigned int" || type == "uint" || type == "uint32_t") sample_bytes = 4;
  if (type == "uint16" || type == "unsigned short" || type == "ushort" || type == "uint16_t") sample_bytes = 2;
  if (sample_bytes == 0)
    throw Error(fmt::format("{}: NRRD type \"{}\" is not a label type (expected uint32 or uint16)", source, type));
  if (auto it = fields.find("endian"); it != fields.end() && it->second != "little")
    throw Error(fmt::format("{}: NRRD endian \"{}\" is not supported (expected little)", source, it->second));
  const std::string& encoding = field("encoding");
  if (encoding != "gzip" && encoding != "gz" && encoding != "raw")
    throw Error(fmt::format("{}: NRRD encoding \"{}\" is not supported (expected gzip or raw)", source, encoding));
  if (fields.count("data file") || fields.count("datafile"))
    throw Error(fmt::format("{}: detached NRRD data files are not supported", source));

  LabelVolume volume;
  {
    std::istringstream sizes(field("sizes"));
    for (int& s : volume.sizes)
      if (!(sizes >> s) || s <= 0 || s > 100000)
        throw Error(fmt::format("{}: NRRD sizes \"{}\" must be three positive integers", source, field("sizes")));
  }
  if (auto it = fields.find("space directions"); it != fields.end()) {
    std::string text = it->second;
    std::replace_if(text.begin(), text.end(), [](char c) { return c == '(' || c == ')' || c == ','; }, ' ');
    std::istringstream numbers(text);
    std::array<double, 9> m{};
    for (double& v : m)
      if (!(numbers >> v)) throw Error(fmt::format("{}: NRRD space directions \"{}\" are not 3 vectors", source, it->second));
    for (int a = 0; a < 3; ++a)
      volume.spacing_um[a] = std::sqrt(m[3 * a] * m[3 * a] + m[3 * a + 1] * m[3 * a + 1] + m[3 * a + 2] * m[3 * a + 2]);
  } else if (auto sp = fields.find("spacings"); sp != fields.end()) {
    std::istringstream numbers(sp->second);
    for (double& v : volume.spacing_um)
      if (!(numbers >> v)) throw Error(fmt::format("{}: NRRD spacings \"{}\" are not 3 numbers", source, sp->second));
  }
  const std::size_t count = static_cast<std::size_t>(volume.sizes[0]) * volume.sizes[1] * volume.sizes[2];
  if (count > max_voxels)
    throw Error(fmt::format("{}: NRRD sizes \"{}\" give {} voxels, more than the limit of {}", source, field("sizes"),
                            count, max_voxels));
  const std::size_t data_bytes = count * sample_bytes;
  const std::span<const std::uint8_t> data = bytes.subspan(at);
  std::vector<unsigned char> inflated;
  if (encoding == "raw") {
    if (data.size() != data_bytes)
      throw Error(fmt::format("{}: raw data holds {} bytes, the header promises {}", source, data.size(), data_bytes));
  } else {
    inflated = gunzip(data, data_bytes, source);
  }
  const unsigned char* payload = encoding == "raw" ? data.data() : inflated.data();
  volume.labels.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    if (sample_bytes == 4) {
      std::uint32_t v;
      std::memcpy(&v, payload + 4 * i, 4);
      volume.labels[i] = v;
    } else {
      std::uint16_t v;
      std::memcpy(&v, payload + 2 * i, 2);
      volume.labels[i] = v;
    }
  }
  return volume;
}

namespace {

// A plane of the volume as an image: pixel (r, c) holds the label at voxel(r, c).
template <typename Voxel>
cv::Mat slice_image(int rows, int cols, Voxel voxel, const char* plane, int index) {
  cv::Mat slice(rows, cols, CV_32S);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const std::uint32_t label = voxel(r, c);
      if (label > 0x7fffffffu) throw Error(fmt::format("label {} at {} plane {} does not fit 31 bits", label, plane, index));
      slice.at<int>(r, c) = static_cast<int>(label);
    }
  return slice;
}

}  // namespace

cv::Mat sagittal_slice(const LabelVolume& volume, int x) {
  if (x < 0 || x >= volume.sizes[0])
    throw Error(fmt::format("sagittal plane x = {} is outside the volume (0 .. {})", x, volume.sizes[0] - 1));
  const int width = volume.sizes[1], height = volume.sizes[2];
  return slice_image(height, width, [&](int r, int c) { return volume.at(x, width - 1 - c, height - 1 - r); }, "x", x);
}

cv::Mat coronal_slice(const LabelVolume& volume, int y) {
  if (y < 0 || y >= volume.sizes[1])
    throw Error(fmt::format("coronal plane y = {} is outside the volume (0 .. {})", y, volume.sizes[1] - 1));
  const int width = volume.sizes[0], height = volume.sizes[2];
  return slice_image(height, width, [&](int r, int c) { return volume.at(width - 1 - c, y, height - 1 - r); }, "y", y);
}

cv::Mat plane_slice(const LabelVolume& volume, atlas::Plane plane, int index) {
  switch (plane) {
    case atlas::Plane::sagittal: return sagittal_slice(volume, index);
    case atlas::Plane::coronal: return coronal_slice(volume, index);
    case atlas::Plane::unknown: break;
  }
  throw Error("a volume plane needs --plane sagittal or coronal");
}

}  // namespace geneatlas::builder
