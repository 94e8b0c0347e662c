# cmake --install of BUILD into PREFIX, then the installed lsm-runner validates the installed
# flat fault (--check) and the schemas and analysis scripts are where they are documented; with
# -DPYTHON=python3 -DPYTHON_DIR=lib/python3.X/dist-packages, the installed module loads it too.
file(REMOVE_RECURSE "${PREFIX}")
execute_process(COMMAND ${CMAKE_COMMAND} --install "${BUILD}" --prefix "${PREFIX}"
                RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc})")
endif()
foreach(f bin/lsm-runner share/lsm/schemas/scenario.schema.json
          share/lsm/schemas/summary.schema.json share/lsm/scenarios/flat_fault.yaml
          share/lsm/analysis/report.py share/lsm/analysis/lsmio.py share/doc/lsm/SCENARIO.md
          share/doc/lsm/README.md)
  if(NOT EXISTS "${PREFIX}/${f}")
    message(FATAL_ERROR "not installed: ${f}")
  endif()
endforeach()
execute_process(COMMAND "${PREFIX}/bin/lsm-runner" --check "${PREFIX}/share/lsm/scenarios/flat_fault.yaml"
                RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "installed lsm-runner --check failed (${rc}): ${err}")
endif()
# The Python module (when built): the installed package, not the build tree's, loads the
# installed flat fault.
include("${CMAKE_CURRENT_LIST_DIR}/check_python_module.cmake")
if(PYTHON)
  check_python_module("${PREFIX}" installed)
endif()
file(REMOVE_RECURSE "${PREFIX}")
message(STATUS "installed tree complete; the installed runner checks the installed flat fault")
