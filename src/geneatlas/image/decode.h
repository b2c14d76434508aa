#pragma once
// Reading section images: PNG, JPEG and TIFF (8 or 16 bit, grey or colour) via OpenCV.
//
// The size is read from the file's own header before anything is decoded, so an absurd
// size is refused without allocating the image. Truncated and corrupt files are refused
// rather than decoded into a partly grey picture (libjpeg only warns on them).
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <span>
#include <string>

namespace geneatlas::image {

enum class ImageFormat { png, jpeg, tiff };

struct ImageHeader {
  ImageFormat format = ImageFormat::png;
  int width = 0;   // pixels
  int height = 0;  // pixels
};

// Limits checked from the file's header before anything is decoded (docs/image_analysis.md),
// so that a small file claiming a huge picture (a decompression bomb) costs nothing.
inline constexpr int kMaxImageSide = 50000;  // pixels, either side
// The largest real section a lab scans at 1 µm per pixel, about 15,000 x 10,000.
inline constexpr std::int64_t kMaxImagePixels = 150'000'000;

struct DecodeLimits {
  int max_side = kMaxImageSide;
  std::int64_t max_pixels = kMaxImagePixels;  // width x height
};

// Parses the format and size from the first bytes of an encoded image. `name` labels the
// input in error messages. Throws geneatlas::Error for an unknown format or a header
// that is cut short or inconsistent.
ImageHeader read_image_header(std::span<const std::uint8_t> bytes, const std::string& name);

// Decodes an encoded image. Result: CV_8U or CV_16U, 1 channel (grey) or 3 (BGR).
// - An alpha channel is composited over white (a transparent pixel is bare slide).
// - A colour image whose three channels agree everywhere (within 2 of 255, or 2 x 257 of
//   65535; a grey picture saved as RGB, or grey + alpha) is returned as grey.
// - JPEG is decoded by libjpeg with its warnings as errors, so a stream corrupted in the
//   middle (a bad Huffman code, a premature end of a segment) is refused, not analysed.
// Throws geneatlas::Error when the header exceeds `limits` (before decoding), when the
// file is truncated or corrupt, or when the decoder fails.
cv::Mat decode_image(std::span<const std::uint8_t> bytes, const std::string& name, const DecodeLimits& limits = {});

// Reads (read_file_bytes: regular files only) and decodes a file (see decode_image).
cv::Mat load_image(const std::filesystem::path& file, const DecodeLimits& limits = {});

}  // namespace geneatlas::image
