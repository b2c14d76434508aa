geneatlas_add_module(fit
  SOURCES alignment.cpp energy.cpp fitter.cpp output.cpp from_image.cpp image_fit.cpp tint.cpp
  DEPS geneatlas::viz geneatlas::image opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(geneatlas_fit SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
