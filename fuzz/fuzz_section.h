#pragma once
// The section the request fuzzers read against: the default atlas's section 6.
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/server/section_views.h"

namespace geneatlas::fuzz {

inline const server::SectionViews& sections() {
  static const server::SectionViews views({atlas::default_section(6)}, 5, 300000);
  return views;
}

// The section's level-0 vertices mapped into a 2000 x 1500 image (y down), as a fit would.
inline Positions fitted_control_points() {
  const Positions& v = atlas::default_section(6).mesh.vertices;
  const Eigen::RowVector2d low = v.colwise().minCoeff(), high = v.colwise().maxCoeff();
  Positions p(v.rows(), 2);
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    p(i, 0) = 100 + 1800 * (v(i, 0) - low.x()) / (high.x() - low.x());
    p(i, 1) = 1400 - 1300 * (v(i, 1) - low.y()) / (high.y() - low.y());
  }
  return p;
}

}  // namespace geneatlas::fuzz
