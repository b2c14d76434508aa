#pragma once
// The pixel size assumed where an image's own is not given, and the range the analysis
// accepts (a light header: the store records each image's pixel size without depending on
// the analysis's headers).
#include <string>

namespace geneatlas::image {

// Pixel size of the paper's images (sec. 1.1: 3.3 µm per pixel).
inline constexpr double kDefaultPixelSizeUm = 3.3;

// Accepted pixel sizes (docs/image_analysis.md): from a 40x slide scanner's 0.25 µm to a
// 50 µm overview (a 10 µm cell is a fifth of a pixel there). Outside, every length the
// analysis converts to pixels degenerates: 1e308 overflowed to a crash, 1e-300 made
// kernels too large for OpenCV.
inline constexpr double kMinPixelSizeUm = 0.2;
inline constexpr double kMaxPixelSizeUm = 50.0;

// Throws geneatlas::Error "WHAT: pixel size V µm is outside [MIN, MAX] µm" (not a number
// included).
void check_pixel_size(double pixel_size_um, const std::string& what);

}  // namespace geneatlas::image
