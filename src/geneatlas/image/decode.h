#pragma once
// Reading section images: PNG, JPEG and TIFF (8 or 16 bit, grey or colour) via OpenCV.
//
// The size is read from the file's own header before anything is decoded, so an absurd
// size is refused without allocating the image. Truncated files are refused rather than
// decoded into a partly grey picture (libjpeg only warns on a premature end).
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

// Largest accepted width or height, in pixels.
inline constexpr int kMaxImageSide = 50000;

// Parses the format and size from the first bytes of an encoded image. `name` labels the
// input in error messages. Throws geneatlas::Error for an unknown format or a header
// that is cut short or inconsistent.
ImageHeader read_image_header(std::span<const std::uint8_t> bytes, const std::string& name);

// Decodes an encoded image. Result: CV_8U or CV_16U, 1 channel (grey) or 3 (BGR; an
// alpha channel is dropped). Throws geneatlas::Error when a side exceeds max_side (before
// decoding), when the file is truncated or when the decoder fails.
cv::Mat decode_image(std::span<const std::uint8_t> bytes, const std::string& name,
                     int max_side = kMaxImageSide);

// Reads and decodes a file (see decode_image).
cv::Mat load_image(const std::filesystem::path& file, int max_side = kMaxImageSide);

}  // namespace geneatlas::image
