geneatlas_add_module(core
  SOURCES error.cpp file_input.cpp text.cpp
  DEPS Eigen3::Eigen fmt::fmt)
