# One file per subcommand (cmd_*.cpp), each registering itself (commands.h).
file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(geneatlas main.cpp ${command_sources})
target_link_libraries(geneatlas PRIVATE CLI11::CLI11)
foreach(module IN LISTS GENEATLAS_MODULES)
  if(TARGET geneatlas_${module})
    target_link_libraries(geneatlas PRIVATE geneatlas::${module})
  endif()
endforeach()
target_compile_options(geneatlas PRIVATE -Wall -Wextra)
# The executable sits at the top of the build tree: ./build/geneatlas
set_target_properties(geneatlas PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
