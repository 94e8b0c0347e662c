# Unit tests run one OpenMP thread each (ctest runs them side by side; oversubscribed OpenMP
# barriers cost milliseconds each). Tests of threading set their thread counts themselves.
find_package(GTest 1.12 REQUIRED)
include(GoogleTest)

# Scenario loading and schema agreement.
add_executable(test_scenario unit/test_scenario.cpp)
target_link_libraries(test_scenario PRIVATE lsm_scenario GTest::gtest_main lsm_warnings)
target_compile_definitions(test_scenario PRIVATE
  LSM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_scenario DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1 TIMEOUT 120)

# Physics of the core.
add_executable(test_physics unit/test_physics.cpp)
target_link_libraries(test_physics PRIVATE lsm_core GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_physics DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# Grains, gouge and rough faults: the geometry builder and a short gouge run.
add_executable(test_gouge unit/test_gouge.cpp)
target_link_libraries(test_gouge PRIVATE lsm_core GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_gouge DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# Laws pinned to theory in scenes small enough to know the answer exactly.
add_executable(test_laws unit/test_laws.cpp)
target_link_libraries(test_laws PRIVATE lsm_core GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_laws DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# Friction methods.
add_executable(test_friction unit/test_friction.cpp)
target_link_libraries(test_friction PRIVATE lsm_core GTest::gtest_main lsm_warnings
  SuiteSparse::KLU SuiteSparse::LDL SuiteSparse::AMD)
gtest_discover_tests(test_friction DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# End-to-end command-line tests (Debian's python3 with jsonschema).
if(LSM_PYTHON)
  add_test(NAME cli COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME output_failures COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_output_failures.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(output_failures PROPERTIES LABELS cli TIMEOUT 900)
  # Every mutant of tests/mutants.txt still applies to the sources (tools/mutants.sh stops at
  # the first that does not; the mutation run itself is long and not in CI).
  add_test(NAME mutants_apply COMMAND ${LSM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/mutants.py --check)
  set_tests_properties(mutants_apply PROPERTIES LABELS cli TIMEOUT 60)
  add_test(NAME resume COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_resume.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(resume PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME resume_methods COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_resume_methods.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(resume_methods PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME summary_consistency COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_summary_consistency.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(summary_consistency PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME sweep COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_sweep.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(sweep PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME hostile COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_hostile.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(hostile PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME extremes COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_extremes.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(extremes PROPERTIES LABELS cli TIMEOUT 900)
  add_test(NAME step_limit COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_step_limit.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(step_limit PROPERTIES LABELS cli TIMEOUT 300)
  if(LSM_BUILD_BENCH)  # bench/region_balance.py and its preloaded library
    add_test(NAME region_balance COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_region_balance.py
             ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
    set_tests_properties(region_balance PROPERTIES LABELS cli TIMEOUT 300)
  endif()
  add_test(NAME events COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_events.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(events PROPERTIES LABELS cli TIMEOUT 300)
  add_test(NAME scenario_docs_current COMMAND ${LSM_PYTHON} ${PROJECT_SOURCE_DIR}/analysis/schema_to_md.py --check)
  set_tests_properties(scenario_docs_current PROPERTIES LABELS unit)
else()
  message(WARNING "Debian's python3 with numpy/h5py/matplotlib not found: cli tests disabled")
endif()

# Long validations (paper E1, E2, E3, E7): not in CI; `ctest -L validation`.
if(LSM_PYTHON)
  add_test(NAME validation_flat_fault
           COMMAND ${LSM_PYTHON} ${PROJECT_SOURCE_DIR}/analysis/flat_fault_validation.py
                   --runner $<TARGET_FILE:lsm-runner> --out ${CMAKE_BINARY_DIR}/validation)
  add_test(NAME validation_flat_fault_criteria
           COMMAND ${LSM_PYTHON} ${PROJECT_SOURCE_DIR}/analysis/check_validation.py
                   ${CMAKE_BINARY_DIR}/validation/table.json)
  set_tests_properties(validation_flat_fault PROPERTIES LABELS validation TIMEOUT 7200
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(validation_flat_fault_criteria PROPERTIES LABELS validation
                       DEPENDS validation_flat_fault)
endif()

# A real scheduler and a real viewer, not in CI: `ctest -L slurm` submits an --emit-slurm job
# array to a private single-node Slurm cluster the test starts itself (Debian slurm-wlm, munge);
# `ctest -L paraview` opens the snapshots with pvpython's Xdmf3 reader. Each is skipped (exit
# 77) where its programs are absent.
if(LSM_PYTHON)
  add_test(NAME slurm COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_slurm.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(slurm PROPERTIES LABELS slurm TIMEOUT 1200 SKIP_RETURN_CODE 77
                       RUN_SERIAL ON)
  add_test(NAME paraview COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_paraview.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(paraview PROPERTIES LABELS paraview TIMEOUT 900 SKIP_RETURN_CODE 77)
endif()

# cmake --install into a scratch prefix: the installed runner checks an installed scenario
# (and the installed Python module loads it).
if(LSM_BUILD_PYTHON)
  # (the scratch prefix is not ~/.local: dist-packages, unless a directory was given)
  set(lsm_test_python_dir "${LSM_PYTHON_INSTALL_DIR}")
  if(lsm_test_python_dir STREQUAL "")
    set(lsm_test_python_dir "${LSM_PYTHON_PREFIX_DIR}")
  endif()
  set(lsm_install_python -DPYTHON=${Python_EXECUTABLE} -DPYTHON_DIR=${lsm_test_python_dir})
endif()
add_test(NAME install_tree
         COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DPREFIX=${CMAKE_BINARY_DIR}/install-test
                 ${lsm_install_python} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_install.cmake)
set_tests_properties(install_tree PROPERTIES LABELS cli)

# The Debian package (ctest -L package; needs cpack and dpkg, so not part of CI): cpack -G DEB,
# dpkg -x into a scratch root, the unpacked runner runs the unpacked flat fault briefly.
add_test(NAME package_deb
         COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DWORK=${CMAKE_BINARY_DIR}/package-test
                 -DVERSION=${PROJECT_VERSION} ${lsm_install_python}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_package.cmake)
set_tests_properties(package_deb PROPERTIES LABELS package TIMEOUT 900 RUN_SERIAL ON)

# The core stays format-free (no YAML, JSON or HDF5 header under src/).
add_test(NAME core_is_format_free
         COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR}/src
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_core_format_free.cmake)
set_tests_properties(core_is_format_free PROPERTIES LABELS unit)

# Analysis scripts (report, summary comparer).
if(LSM_PYTHON)
  add_test(NAME analysis_scripts COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/analysis/test_analysis.py)
  set_tests_properties(analysis_scripts PROPERTIES LABELS unit)
endif()

# Checkpoints (HDF5 round trip, lockstep, damaged files).
add_executable(test_checkpoint unit/test_checkpoint.cpp)
target_link_libraries(test_checkpoint PRIVATE lsm_io GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_checkpoint DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# Resume for every friction method and dt policy; every State field lost at write time noticed.
add_executable(test_resume_methods unit/test_resume_methods.cpp)
target_link_libraries(test_resume_methods PRIVATE lsm_io GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_resume_methods DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# The Python module (python/, docs/PYTHON.md) against lsm-runner, and the documentation's
# examples as written: pytest (Debian's python3-pytest), two tests of a few seconds each.
if(LSM_BUILD_PYTHON)
  set(lsm_pytests
    "python_module|test_simulation.py test_errors.py test_runs.py"
    "python_docs|test_docs.py")
  foreach(entry ${lsm_pytests})
    string(REPLACE "|" ";" entry "${entry}")
    list(GET entry 0 name)
    list(GET entry 1 files)
    separate_arguments(files)
    list(TRANSFORM files PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/python/)
    add_test(NAME ${name}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
                     --rootdir=${CMAKE_CURRENT_SOURCE_DIR}/python ${files})
    set_tests_properties(${name} PROPERTIES LABELS cli TIMEOUT 300
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;LSM_RUNNER=$<TARGET_FILE:lsm-runner>;LSM_SOURCE_DIR=${PROJECT_SOURCE_DIR};PYTHONDONTWRITEBYTECODE=1;OMP_NUM_THREADS=1")
  endforeach()
endif()

# Golden summaries (issue 7): short deterministic runs compared field by field; never rewritten
# by the tests (tools/update-goldens.sh shows the diff and asks).
if(LSM_PYTHON)
  add_test(NAME goldens COMMAND ${LSM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/golden/run_goldens.py
           $<TARGET_FILE:lsm-runner> ${PROJECT_SOURCE_DIR})
  set_tests_properties(goldens PROPERTIES LABELS golden TIMEOUT 900)
endif()

# The step limit measured on a State (lsm/stability.hpp): theory and the integrator.
add_executable(test_stability unit/test_stability.cpp)
target_link_libraries(test_stability PRIVATE lsm_core GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_stability DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# The step-level event detector (runner/events.hpp) on synthetic records, and across a checkpoint.
add_executable(test_events unit/test_events.cpp)
target_link_libraries(test_events PRIVATE lsm_io GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_events DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# Grains as rigid bodies (runner/grains.hpp): kinematics, the rolling/sliding split, unwrapping
# across a checkpoint.
add_executable(test_grains unit/test_grains.cpp)
target_link_libraries(test_grains PRIVATE lsm_io GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_grains DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)

# The thread tuner (runner/thread_tuner.hpp) on synthetic step times.
add_executable(test_thread_tuner unit/test_thread_tuner.cpp)
target_link_libraries(test_thread_tuner PRIVATE lsm_io GTest::gtest_main lsm_warnings)
gtest_discover_tests(test_thread_tuner DISCOVERY_MODE PRE_TEST PROPERTIES LABELS unit ENVIRONMENT OMP_NUM_THREADS=1)
