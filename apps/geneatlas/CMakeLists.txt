add_executable(geneatlas main.cpp cmd_mesh.cpp)
target_link_libraries(geneatlas PRIVATE geneatlas::viz CLI11::CLI11)
target_compile_options(geneatlas PRIVATE -Wall -Wextra)
# The executable sits at the top of the build tree: ./build/geneatlas
set_target_properties(geneatlas PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
