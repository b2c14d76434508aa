#include "geneatlas/image/pixel_size.h"

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::image {

void check_pixel_size(double pixel_size_um, const std::string& what) {
  if (!(pixel_size_um >= kMinPixelSizeUm && pixel_size_um <= kMaxPixelSizeUm))
    throw Error(fmt::format("{}: pixel size {} µm is outside [{}, {}] µm", what, pixel_size_um, kMinPixelSizeUm,
                            kMaxPixelSizeUm));
}

}  // namespace geneatlas::image
