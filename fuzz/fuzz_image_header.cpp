// The image decoders behind their header checks (image/decode.h): any bytes give a
// picture or a geneatlas::Error. Small limits keep each input fast.
#include <cstddef>
#include <cstdint>

#include "geneatlas/core/error.h"
#include "geneatlas/image/decode.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace geneatlas;
  try {
    image::read_image_header({data, size}, "fuzz");
    const cv::Mat image = image::decode_image({data, size}, "fuzz", {.max_side = 2048, .max_pixels = 1 << 20});
    if (image.empty() || (image.channels() != 1 && image.channels() != 3)) __builtin_trap();
  } catch (const Error&) {
  }
  return 0;
}
