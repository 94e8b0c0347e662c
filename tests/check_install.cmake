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
if(PYTHON)
  execute_process(COMMAND ${CMAKE_COMMAND} -E env "PYTHONPATH=${PREFIX}/${PYTHON_DIR}"
                          "${PYTHON}" -c "import lsm, sys; assert lsm.__file__.startswith(sys.argv[1]), lsm.__file__; print(lsm.load_scenario(sys.argv[2]).name)"
                          "${PREFIX}" "${PREFIX}/share/lsm/scenarios/flat_fault.yaml"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0 OR NOT out MATCHES "flat_fault")
    message(FATAL_ERROR "the installed Python module lsm failed (${rc}): ${out} ${err}")
  endif()
endif()
file(REMOVE_RECURSE "${PREFIX}")
message(STATUS "installed tree complete; the installed runner checks the installed flat fault")
