add_test(NAME cli_every_command_has_help
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/every_command_has_help.sh $<TARGET_FILE:geneatlas>)
add_test(NAME cli_missing_atlas_file_fails COMMAND geneatlas subdivide /nonexistent.json --levels 1)
set_tests_properties(cli_missing_atlas_file_fails PROPERTIES WILL_FAIL TRUE)
if(TARGET geneatlas_store)
  add_test(NAME cli_query_on_demo_database
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/query_cli.sh $<TARGET_FILE:geneatlas>
                   ${PROJECT_BINARY_DIR}/tests/store/demo_small/demo.db)
  set_tests_properties(cli_query_on_demo_database PROPERTIES FIXTURES_REQUIRED demo_database
                       PASS_REGULAR_EXPRESSION "query CLI ok")
endif()
# `atlas build` and `atlas report` share --volume/--ontology and its check.
add_test(NAME cli_atlas_build_volume_needs_ontology
         COMMAND geneatlas atlas build --volume ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt --x 1 --out unused.json)
add_test(NAME cli_atlas_report_volume_needs_ontology
         COMMAND geneatlas atlas report --volume ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt)
set_tests_properties(cli_atlas_build_volume_needs_ontology cli_atlas_report_volume_needs_ontology PROPERTIES
                     PASS_REGULAR_EXPRESSION "--volume needs --ontology")
# `atlas build` names the plane it needs: --plane with --index, or --x for a sagittal plane.
add_test(NAME cli_atlas_build_plane_needs_index
         COMMAND geneatlas atlas build --volume ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt
                 --ontology ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt --plane coronal --out unused.json)
set_tests_properties(cli_atlas_build_plane_needs_index PROPERTIES
                     PASS_REGULAR_EXPRESSION "with --index INDEX")
add_test(NAME cli_atlas_build_x_is_sagittal
         COMMAND geneatlas atlas build --volume ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt
                 --ontology ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt --plane coronal --x 3 --out unused.json)
set_tests_properties(cli_atlas_build_x_is_sagittal PROPERTIES PASS_REGULAR_EXPRESSION "--x is the sagittal plane's index")
