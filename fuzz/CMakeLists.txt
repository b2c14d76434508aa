# Fuzz targets (docs/fuzzing.md): one LLVMFuzzerTestOneInput per parser of outside input,
# each with a seed corpus in corpus/<name>/ (and the crashes found, kept as regressions).
# - GENEATLAS_FUZZ=ON (clang): libFuzzer executables fuzz_<name>.
# - Otherwise, with the tests: fuzz_replay_<name> runs every corpus file through the same
#   function once, as the CTest test fuzz_replay_<name> (seconds).
set(fuzz_targets image_header atlas_json nrrd manifest query_body fit_body packed_file)
set(fuzz_deps_image_header geneatlas::image)
set(fuzz_deps_atlas_json geneatlas::atlas)
set(fuzz_deps_nrrd geneatlas::builder)
set(fuzz_deps_manifest geneatlas::pipeline)
set(fuzz_deps_query_body geneatlas::server)
set(fuzz_deps_fit_body geneatlas::server)
set(fuzz_deps_packed_file geneatlas::query)

foreach(name IN LISTS fuzz_targets)
  if(GENEATLAS_FUZZ)
    set(target fuzz_${name})
    add_executable(${target} fuzz_${name}.cpp)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    set(target fuzz_replay_${name})
    add_executable(${target} fuzz_${name}.cpp replay_main.cpp)
    add_test(NAME ${target} COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(${target} PROPERTIES TIMEOUT 120 PASS_REGULAR_EXPRESSION "replayed [1-9]")
  endif()
  target_link_libraries(${target} PRIVATE ${fuzz_deps_${name}})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${target} PRIVATE -Wall -Wextra)
endforeach()

# Writes the generated seeds (images, volumes, the packed file, a fit body) into
# corpus/: `fuzz_seeds fuzz/corpus`. The committed seeds were made with it.
if(NOT GENEATLAS_FUZZ)
  add_executable(fuzz_seeds fuzz_seeds.cpp)
  target_link_libraries(fuzz_seeds PRIVATE geneatlas::server ZLIB::ZLIB)
  target_include_directories(fuzz_seeds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()
