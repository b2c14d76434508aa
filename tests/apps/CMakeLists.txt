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

# Issue 19: hostile values and files give one clear error naming them, never a crash.
add_test(NAME cli_pixel_size_out_of_range
         COMMAND geneatlas analyze ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt --out-dir unused --pixel-size 1e308)
set_tests_properties(cli_pixel_size_out_of_range PROPERTIES PASS_REGULAR_EXPRESSION "'1e308' is not a number in \\[0.2, 50\\]")
add_test(NAME cli_density_out_of_range
         COMMAND geneatlas analyze ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt --out-dir unused --density 1e308)
set_tests_properties(cli_density_out_of_range PROPERTIES PASS_REGULAR_EXPRESSION "'1e308' is not a number in \\[0, 100000\\]")
string(REPEAT "[" 100000 deep_open)
string(REPEAT "]" 100000 deep_close)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/deep_metadata.json "{\"metadata\": ${deep_open}${deep_close}}")
add_test(NAME cli_subdivide_refuses_deep_json COMMAND geneatlas subdivide ${CMAKE_CURRENT_BINARY_DIR}/deep_metadata.json --levels 1)
set_tests_properties(cli_subdivide_refuses_deep_json PROPERTIES PASS_REGULAR_EXPRESSION "deep_metadata.json: JSON nests deeper than 64 levels")
add_test(NAME cli_subdivide_refuses_before_work
         COMMAND geneatlas subdivide ${PROJECT_SOURCE_DIR}/data/atlas/section_06.json --levels 7 --max-memory-gb 1)
set_tests_properties(cli_subdivide_refuses_before_work PROPERTIES PASS_REGULAR_EXPRESSION
                     "level 7 of atlas .* has 6537216 quads and needs about [0-9.]+ GB, more than the limit of 1.0 GB")
# An ingest whose only image is a folder, or missing, stores it as failed and exits 1.
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/Npy_folder)
add_test(NAME cli_ingest_of_a_folder_fails
         COMMAND sh -c "rm -f folder.db && $<TARGET_FILE:geneatlas> ingest --db folder.db ${CMAKE_CURRENT_BINARY_DIR}/Npy_folder"
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(cli_ingest_of_a_folder_fails PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli_ingest_of_a_folder_says_why
         COMMAND sh -c "rm -f folder2.db; $<TARGET_FILE:geneatlas> ingest --db folder2.db ${CMAKE_CURRENT_BINARY_DIR}/Npy_folder 2>&1; true"
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(cli_ingest_of_a_folder_says_why PROPERTIES PASS_REGULAR_EXPRESSION "Npy_folder: is a folder, not a file")
add_test(NAME cli_ingest_says_how_many_failed
         COMMAND sh -c "rm -f folder3.db; $<TARGET_FILE:geneatlas> ingest --db folder3.db ${CMAKE_CURRENT_BINARY_DIR}/Npy_folder 2>&1; true"
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(cli_ingest_says_how_many_failed PROPERTIES PASS_REGULAR_EXPRESSION "ingest: 1 of the 1 images failed")
add_test(NAME cli_ingest_of_a_missing_image_fails
         COMMAND sh -c "rm -f missing.db && $<TARGET_FILE:geneatlas> ingest --db missing.db ${CMAKE_CURRENT_BINARY_DIR}/Npy_absent.png"
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(cli_ingest_of_a_missing_image_fails PROPERTIES WILL_FAIL TRUE)
# The analysis runs at both ends of the accepted pixel sizes (1e-300 and 1e308 crashed).
add_test(NAME cli_pixel_size_bounds_image
         COMMAND geneatlas phantom --section 6 --pixel-size 10 --out ${CMAKE_CURRENT_BINARY_DIR}/pixel_size_bounds.png
                 --truth ${CMAKE_CURRENT_BINARY_DIR}/pixel_size_bounds.json)
set_tests_properties(cli_pixel_size_bounds_image PROPERTIES FIXTURES_SETUP pixel_size_bounds_image)
foreach(pixel_size 0.2 50)
  add_test(NAME cli_analyze_at_pixel_size_${pixel_size}
           COMMAND geneatlas analyze ${CMAKE_CURRENT_BINARY_DIR}/pixel_size_bounds.png
                   --out-dir ${CMAKE_CURRENT_BINARY_DIR}/pixel_size_${pixel_size} --pixel-size ${pixel_size})
  set_tests_properties(cli_analyze_at_pixel_size_${pixel_size} PROPERTIES FIXTURES_REQUIRED pixel_size_bounds_image
                       PASS_REGULAR_EXPRESSION "wrote .*pixel_size_${pixel_size}")
endforeach()

# `fit --interior-weight` switches the interior term on for one call (the fit JSON says
# which term it used); off by default.
set(interior_dir ${CMAKE_CURRENT_BINARY_DIR}/interior_weight)
add_test(NAME cli_fit_interior_weight_switches_the_term_on
         COMMAND bash -c "set -e; mkdir -p ${interior_dir}
           $<TARGET_FILE:geneatlas> phantom --section 6 --pixel-size 6.6 --anatomy-contrast 1 --out ${interior_dir}/p.png --truth ${interior_dir}/p.json
           $<TARGET_FILE:geneatlas> fit ${interior_dir}/p.png --section 6 --pixel-size 6.6 --interior-weight 2 --out ${interior_dir}/on.json
           $<TARGET_FILE:geneatlas> fit ${interior_dir}/p.png --section 6 --pixel-size 6.6 --out ${interior_dir}/off.json
           grep -q '\"term\": \"anatomy\"' ${interior_dir}/on.json
           grep -q '\"term\": \"outline only\"' ${interior_dir}/off.json")
