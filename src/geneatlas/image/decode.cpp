#include "geneatlas/image/decode.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <csetjmp>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

// libjpeg's headers need FILE and size_t declared first.
#include <jerror.h>
#include <jpeglib.h>

#include "geneatlas/core/error.h"
#include "geneatlas/core/file_input.h"

namespace geneatlas::image {

namespace {

std::uint32_t read_be(std::span<const std::uint8_t> b, std::size_t at, int bytes) {
  std::uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | b[at + i];
  return v;
}

std::uint32_t read_le(std::span<const std::uint8_t> b, std::size_t at, int bytes) {
  std::uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | b[at + i];
  return v;
}

[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw Error(fmt::format("image {}: {}", name, what));
}

bool starts_with(std::span<const std::uint8_t> b, std::initializer_list<std::uint8_t> prefix) {
  return b.size() >= prefix.size() && std::equal(prefix.begin(), prefix.end(), b.begin());
}

ImageHeader png_header(std::span<const std::uint8_t> b, const std::string& name) {
  // Signature (8 bytes), then the IHDR chunk: length, "IHDR", width, height (big endian).
  if (b.size() < 24 || read_be(b, 12, 4) != 0x49484452u)
    fail(name, "PNG header (IHDR) is missing or cut short");
  return {ImageFormat::png,
          static_cast<int>(std::min<std::uint32_t>(read_be(b, 16, 4), 0x7fffffff)),
          static_cast<int>(std::min<std::uint32_t>(read_be(b, 20, 4), 0x7fffffff))};
}

ImageHeader jpeg_header(std::span<const std::uint8_t> b, const std::string& name) {
  // Walk the marker segments up to the first start-of-frame (SOF0..SOF15 except DHT,
  // JPG and DAC), whose payload holds precision, height, width.
  std::size_t i = 2;
  while (i + 4 <= b.size()) {
    if (b[i] != 0xFF) fail(name, fmt::format("JPEG marker expected at byte {}", i));
    const std::uint8_t marker = b[i + 1];
    if (marker == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {
      i += 2;
      continue;
    }
    if (marker == 0xD9 || marker == 0xDA) break;  // end of image or scan before any frame
    const std::size_t length = read_be(b, i + 2, 2);
    const bool is_frame =
        marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (is_frame) {
      if (i + 9 > b.size()) break;
      return {ImageFormat::jpeg, static_cast<int>(read_be(b, i + 7, 2)),
              static_cast<int>(read_be(b, i + 5, 2))};
    }
    if (length < 2) fail(name, fmt::format("JPEG segment at byte {} has length {}", i, length));
    i += 2 + length;
  }
  fail(name, "JPEG frame header (SOF) is missing or cut short");
}

ImageHeader tiff_header(std::span<const std::uint8_t> b, const std::string& name) {
  const bool little = b[0] == 'I';
  const auto rd = [&](std::size_t at, int bytes) {
    if (at + bytes > b.size()) fail(name, "TIFF header or first directory is cut short");
    return little ? read_le(b, at, bytes) : read_be(b, at, bytes);
  };
  const std::uint32_t version = rd(2, 2);
  if (version != 42)
    fail(name, fmt::format("TIFF version {} is not supported (classic TIFF expected)", version));
  const std::size_t ifd = rd(4, 4);
  const std::size_t entries = rd(ifd, 2);
  long width = -1, height = -1;
  for (std::size_t e = 0; e < entries; ++e) {
    const std::size_t at = ifd + 2 + 12 * e;
    const std::uint32_t tag = rd(at, 2), type = rd(at + 2, 2);
    if (tag != 256 && tag != 257) continue;
    // SHORT (3) values sit in the first two bytes of the value field, LONG (4) fill it.
    const long value = type == 3 ? rd(at + 8, 2) : type == 4 ? rd(at + 8, 4) : -1;
    if (value < 0) fail(name, fmt::format("TIFF size tag {} has unexpected type {}", tag, type));
    (tag == 256 ? width : height) = value;
  }
  if (width < 0 || height < 0) fail(name, "TIFF directory has no image width or length");
  return {ImageFormat::tiff, static_cast<int>(std::min(width, 0x7fffffffL)),
          static_cast<int>(std::min(height, 0x7fffffffL))};
}

// Whether the encoded stream reaches its end marker (a cut file decodes without error in
// libjpeg, and a PNG missing only its IEND chunk would too).
bool reaches_end_marker(std::span<const std::uint8_t> b, ImageFormat format) {
  const std::size_t tail = std::min<std::size_t>(b.size(), 64);
  const auto end = b.subspan(b.size() - tail);
  if (format == ImageFormat::png) {
    static constexpr std::array<std::uint8_t, 4> iend{'I', 'E', 'N', 'D'};
    return std::search(end.begin(), end.end(), iend.begin(), iend.end()) != end.end();
  }
  if (format == ImageFormat::jpeg) {
    for (std::size_t i = 0; i + 1 < end.size(); ++i)
      if (end[i] == 0xFF && end[i + 1] == 0xD9) return true;
    return false;
  }
  return true;  // libtiff itself fails on strips that run past the end of the file
}

const char* format_name(ImageFormat format) {
  switch (format) {
    case ImageFormat::png:
      return "PNG";
    case ImageFormat::jpeg:
      return "JPEG";
    case ImageFormat::tiff:
      return "TIFF";
  }
  return "?";
}

// libjpeg reports errors through a callback that must not return: it jumps back to the
// setjmp of the call in progress. The functions that call libjpeg hold only trivially
// destructible locals, so the jump skips no destructor.
struct JpegErrors {
  jpeg_error_mgr manager;  // first member: libjpeg hands back a pointer to it
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

[[noreturn]] void jpeg_fail(j_common_ptr info) {
  auto* errors = reinterpret_cast<JpegErrors*>(info->err);
  (*info->err->format_message)(info, errors->message);
  std::longjmp(errors->jump, 1);
}

// Warnings (level -1) mean corrupt data that libjpeg would decode into wrong pixels; the
// few about unusual metadata are let through. Trace messages (level >= 0) are ignored.
void jpeg_message(j_common_ptr info, int level) {
  if (level >= 0) return;
  const int code = info->err->msg_code;
  if (code == JWRN_JFIF_MAJOR || code == JWRN_ADOBE_XFORM || code == JWRN_BOGUS_ICC) return;
  jpeg_fail(info);
}

// A progressive JPEG with thousands of tiny scans decodes for minutes (libjpeg-turbo's own
// tools stop at 500 as well).
constexpr int kMaxJpegScans = 500;

void jpeg_progress(j_common_ptr info) {
  auto* decoder = reinterpret_cast<j_decompress_ptr>(info);
  if (decoder->input_scan_number > kMaxJpegScans) {
    auto* errors = reinterpret_cast<JpegErrors*>(info->err);
    std::snprintf(errors->message, sizeof errors->message, "more than %d progressive scans", kMaxJpegScans);
    std::longjmp(errors->jump, 1);
  }
}

struct JpegDecoder {
  jpeg_decompress_struct info;
  JpegErrors errors;
  jpeg_progress_mgr progress;
};

bool jpeg_start(JpegDecoder& d, std::span<const std::uint8_t> bytes) {
  d.info.err = jpeg_std_error(&d.errors.manager);
  d.errors.manager.error_exit = jpeg_fail;
  d.errors.manager.emit_message = jpeg_message;
  if (setjmp(d.errors.jump)) return false;
  jpeg_create_decompress(&d.info);
  d.progress.progress_monitor = jpeg_progress;
  d.info.progress = &d.progress;
  jpeg_mem_src(&d.info, bytes.data(), static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&d.info, TRUE);
  d.info.out_color_space = d.info.num_components == 1 ? JCS_GRAYSCALE : JCS_EXT_BGR;
  jpeg_calc_output_dimensions(&d.info);
  return true;
}

// Decodes every scan line into `pixels` (rows of `step` bytes), and reads to the end marker.
bool jpeg_decode(JpegDecoder& d, std::uint8_t* pixels, std::size_t step) {
  if (setjmp(d.errors.jump)) return false;
  jpeg_start_decompress(&d.info);
  while (d.info.output_scanline < d.info.output_height) {
    JSAMPROW row = pixels + d.info.output_scanline * step;
    jpeg_read_scanlines(&d.info, &row, 1);
  }
  jpeg_finish_decompress(&d.info);
  return true;
}

cv::Mat decode_jpeg(std::span<const std::uint8_t> bytes, const ImageHeader& header, const std::string& name) {
  JpegDecoder d{};
  struct Destroy {
    JpegDecoder& d;
    ~Destroy() { jpeg_destroy_decompress(&d.info); }
  } destroy{d};
  if (!jpeg_start(d, bytes)) fail(name, fmt::format("JPEG header is corrupt: {}", d.errors.message));
  if (d.info.jpeg_color_space == JCS_CMYK || d.info.jpeg_color_space == JCS_YCCK)
    fail(name, "CMYK JPEG is not supported (save it as RGB or grey)");
  if (static_cast<int>(d.info.output_width) != header.width || static_cast<int>(d.info.output_height) != header.height)
    fail(name, fmt::format("JPEG decoder reads {} x {}, the frame header says {} x {}", d.info.output_width,
                           d.info.output_height, header.width, header.height));
  cv::Mat image(header.height, header.width, d.info.output_components == 1 ? CV_8UC1 : CV_8UC3);
  if (!jpeg_decode(d, image.data, image.step)) fail(name, fmt::format("JPEG data is corrupt: {}", d.errors.message));
  return image;
}

// Composites an alpha channel (the last of 2 or 4) over white.
cv::Mat over_white(const cv::Mat& image) {
  std::vector<cv::Mat> planes;
  cv::split(image, planes);
  cv::Mat alpha;
  planes.back().convertTo(alpha, CV_32F, 1.0 / (image.depth() == CV_16U ? 65535.0 : 255.0));
  planes.pop_back();
  const double white = image.depth() == CV_16U ? 65535.0 : 255.0;
  for (cv::Mat& plane : planes) {
    cv::Mat value;
    plane.convertTo(value, CV_32F);
    value = value.mul(alpha) + (1.0 - alpha) * white;
    value.convertTo(plane, image.depth());  // rounds and saturates
  }
  cv::Mat out;
  cv::merge(planes, out);
  return out;
}

// The single grey plane of a BGR image whose channels agree within `tolerance` everywhere;
// empty when they do not.
cv::Mat grey_if_uniform(const cv::Mat& bgr) {
  std::vector<cv::Mat> planes;
  cv::split(bgr, planes);
  const double tolerance = bgr.depth() == CV_16U ? 2.0 * 257 : 2.0;
  if (cv::norm(planes[0], planes[1], cv::NORM_INF) > tolerance || cv::norm(planes[1], planes[2], cv::NORM_INF) > tolerance)
    return {};
  return planes[1];
}

}  // namespace

ImageHeader read_image_header(std::span<const std::uint8_t> bytes, const std::string& name) {
  if (bytes.empty()) fail(name, "file is empty");
  if (starts_with(bytes, {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A}))
    return png_header(bytes, name);
  if (starts_with(bytes, {0xFF, 0xD8, 0xFF})) return jpeg_header(bytes, name);
  if (starts_with(bytes, {'I', 'I'}) || starts_with(bytes, {'M', 'M'}))
    return tiff_header(bytes, name);
  fail(name, "not a PNG, JPEG or TIFF file");
}

cv::Mat decode_image(std::span<const std::uint8_t> bytes, const std::string& name, const DecodeLimits& limits) {
  const ImageHeader header = read_image_header(bytes, name);
  if (header.width <= 0 || header.height <= 0)
    fail(name, fmt::format("{} header gives an empty size {} x {}", format_name(header.format),
                           header.width, header.height));
  if (header.width > limits.max_side || header.height > limits.max_side)
    fail(name, fmt::format("{} x {} px exceeds the limit of {} px a side; refused before decoding",
                           header.width, header.height, limits.max_side));
  const std::int64_t pixels = std::int64_t{header.width} * header.height;
  if (pixels > limits.max_pixels)
    fail(name, fmt::format("{} x {} px ({} pixels) exceeds the limit of {} pixels; refused before decoding",
                           header.width, header.height, pixels, limits.max_pixels));
  if (!reaches_end_marker(bytes, header.format))
    fail(name, fmt::format("{} data is truncated (no end marker)", format_name(header.format)));
  cv::Mat image;
  if (header.format == ImageFormat::jpeg) {
    image = decode_jpeg(bytes, header, name);
  } else {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U, const_cast<std::uint8_t*>(bytes.data()));
    try {
      // Unchanged: with its alpha channel (composited below) and its depth.
      image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      fail(name, fmt::format("{} decoder failed: {}", format_name(header.format), e.what()));
    }
  }
  if (image.empty())
    fail(name, fmt::format("{} data is corrupt or truncated (decoder failed)",
                           format_name(header.format)));
  if (image.cols != header.width || image.rows != header.height)
    fail(name, fmt::format("decoded size {} x {} differs from the header's {} x {}", image.cols,
                           image.rows, header.width, header.height));
  if (image.depth() != CV_8U && image.depth() != CV_16U)
    fail(name, "only 8 and 16 bit integer samples are supported");
  if (image.channels() == 2 || image.channels() == 4) image = over_white(image);
  if (image.channels() != 1 && image.channels() != 3)
    fail(name,
         fmt::format("{} channels are not supported (grey or colour expected)", image.channels()));
  if (image.channels() == 3)
    if (cv::Mat grey = grey_if_uniform(image); !grey.empty()) return grey;
  return image;
}

cv::Mat load_image(const std::filesystem::path& file, const DecodeLimits& limits) {
  return decode_image(read_file_bytes(file), file.string(), limits);
}

}  // namespace geneatlas::image
