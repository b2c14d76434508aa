geneatlas_add_module(image
  SOURCES decode.cpp pixel_size.cpp optical_density.cpp segmentation.cpp boundary.cpp cells.cpp analysis.cpp report.cpp
  DEPS geneatlas::core nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs JPEG::JPEG)
target_include_directories(geneatlas_image SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
