# Uses the synthetic cases of tests/fit (built with the tests).
if(TARGET geneatlas_fit_synthetic)
  add_executable(fit_bench fit_bench.cpp)
  target_link_libraries(fit_bench PRIVATE geneatlas_fit_synthetic benchmark::benchmark)
  add_executable(fit_report fit_report.cpp)
  target_link_libraries(fit_report PRIVATE geneatlas_fit_synthetic)
  # Needs the elastix and transformix programs (Debian package elastix) at run time.
  add_executable(fit_vs_elastix fit_vs_elastix.cpp)
  target_link_libraries(fit_vs_elastix PRIVATE geneatlas_fit_synthetic)
endif()

# Phantom images of the default sections, analysed and fitted as `geneatlas fit` does.
add_executable(fit_phantom_report fit_phantom_report.cpp)
target_link_libraries(fit_phantom_report PRIVATE geneatlas::fit geneatlas::phantom)
target_compile_definitions(fit_phantom_report PRIVATE GENEATLAS_SHARED_DATA_DIR="${GENEATLAS_SHARED_DATA_DIR}")

# `--section auto` on DeepSlice's real coronal sections against DeepSlice's own positions.
add_executable(deepslice_report deepslice_report.cpp)
target_link_libraries(deepslice_report PRIVATE geneatlas::fit nlohmann_json::nlohmann_json)
