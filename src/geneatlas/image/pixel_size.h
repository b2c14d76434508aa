#pragma once
// The pixel size assumed where an image's own is not given (a light header: the store
// records each image's pixel size without depending on the analysis's headers).
namespace geneatlas::image {

// Pixel size of the paper's images (sec. 1.1: 3.3 µm per pixel).
inline constexpr double kDefaultPixelSizeUm = 3.3;

}  // namespace geneatlas::image
