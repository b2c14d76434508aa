# The Python module `geneatlas` (docs/python.md): pybind11 bindings over the libraries, built
# into build/python/ (import it with PYTHONPATH=build/python) and installed into the
# interpreter's dist-packages under CMAKE_INSTALL_PREFIX (scripts/setup.sh).
# Debian's interpreter is the one with python3-numpy: /usr/bin/python3, not a pyenv shim.
set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the module is built for")
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)

pybind11_add_module(geneatlas_python MODULE geneatlas_module.cpp)
set_target_properties(geneatlas_python PROPERTIES OUTPUT_NAME geneatlas
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(geneatlas_python PRIVATE geneatlas::tables geneatlas::query geneatlas::fit geneatlas::image
                      geneatlas::atlas)
target_compile_options(geneatlas_python PRIVATE -Wall -Wextra)

# Where the interpreter looks for packages, relative to its installation prefix
# (Debian: lib/python3.11/dist-packages, searched under /usr/local).
execute_process(
  COMMAND ${Python3_EXECUTABLE} -c
          "import os, sysconfig; print(os.path.relpath(sysconfig.get_path('platlib'), sysconfig.get_path('data')))"
  OUTPUT_VARIABLE default_python_dir OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
set(GENEATLAS_PYTHON_INSTALL_DIR ${default_python_dir} CACHE STRING
    "Install folder of the Python module, relative to CMAKE_INSTALL_PREFIX")
install(TARGETS geneatlas_python LIBRARY DESTINATION ${GENEATLAS_PYTHON_INSTALL_DIR} COMPONENT python)
