# The atlas builder: label volumes and images -> subdivision atlases (docs/atlas.md).
# CGAL (header-only, Debian libcgal-dev) gives the constrained Delaunay triangulation.
find_package(CGAL REQUIRED)
geneatlas_add_module(builder
  SOURCES nrrd.cpp ontology.cpp labels.cpp boundary.cpp mesher.cpp fit.cpp quality.cpp build.cpp
  DEPS geneatlas::viz geneatlas::atlas ZLIB::ZLIB opencv_core opencv_imgproc opencv_imgcodecs)
target_link_libraries(geneatlas_builder PRIVATE CGAL::CGAL)
