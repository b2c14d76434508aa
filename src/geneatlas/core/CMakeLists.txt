geneatlas_add_module(core
  SOURCES error.cpp file_input.cpp large_buffers.cpp text.cpp
  DEPS Eigen3::Eigen fmt::fmt)
