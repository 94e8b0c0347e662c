find_package(GTest 1.12 REQUIRED)
include(GoogleTest)

# Scenario loading and schema agreement.
add_executable(test_scenario unit/test_scenario.cpp)
target_link_libraries(test_scenario PRIVATE lsm_scenario GTest::gtest_main lsm_warnings)
target_compile_definitions(test_scenario PRIVATE
  LSM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_scenario DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit)

# Physics of the core.
add_executable(test_physics unit/test_physics.cpp)
target_link_libraries(test_physics PRIVATE lsm_core GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_physics DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit)

# Friction methods.
add_executable(test_friction unit/test_friction.cpp)
target_link_libraries(test_friction PRIVATE lsm_core GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_friction DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit)

# End-to-end command-line tests (Debian's python3 with jsonschema).
if(LSM_PYTHON)
  add_test(NAME cli COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME scenario_docs_current COMMAND ${LSM_PYTHON} ${PROJECT_SOURCE_DIR}/analysis/schema_to_md.py --check)
  set_tests_properties(scenario_docs_current PROPERTIES LABELS unit)
else()
  message(WARNING "Debian's python3 with numpy/h5py/matplotlib not found: cli tests disabled")
endif()
