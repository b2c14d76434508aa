add_test(NAME cli_every_command_has_help
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/every_command_has_help.sh $<TARGET_FILE:geneatlas>)
add_test(NAME cli_missing_atlas_file_fails COMMAND geneatlas subdivide /nonexistent.json --levels 1)
set_tests_properties(cli_missing_atlas_file_fails PROPERTIES WILL_FAIL TRUE)
