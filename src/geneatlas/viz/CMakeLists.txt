geneatlas_add_module(viz
  SOURCES render.cpp raster.cpp
  DEPS geneatlas::atlas opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(geneatlas_viz SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
