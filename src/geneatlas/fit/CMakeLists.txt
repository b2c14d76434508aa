geneatlas_add_module(fit
  SOURCES alignment.cpp energy.cpp fitter.cpp output.cpp
  DEPS geneatlas::viz opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(geneatlas_fit SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
