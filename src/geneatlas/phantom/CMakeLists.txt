geneatlas_add_module(phantom
  SOURCES deformation.cpp expression.cpp paint.cpp phantom.cpp structures.cpp
  DEPS geneatlas::viz geneatlas::builder)
