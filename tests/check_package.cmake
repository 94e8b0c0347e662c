# The Debian package: cpack -G DEB in BUILD, the .deb's control fields, then its files unpacked
# into a scratch root (dpkg -x) and the unpacked lsm-runner running the unpacked flat fault for
# a short duration to a summary; with -DPYTHON and -DPYTHON_DIR the unpacked Python module loads
# it too. Needs dpkg (ctest -L package; not part of CI).
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}")
execute_process(COMMAND cpack -G DEB --config "${BUILD}/CPackConfig.cmake" -B "${WORK}/deb"
                WORKING_DIRECTORY "${BUILD}" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cpack failed (${rc}): ${out} ${err}")
endif()
file(GLOB debs "${WORK}/deb/lsm_*.deb")
list(LENGTH debs n)
if(NOT n EQUAL 1)
  message(FATAL_ERROR "expected one lsm_*.deb in ${WORK}/deb, found ${n}: ${debs}")
endif()
execute_process(COMMAND dpkg-deb --field "${debs}" Package Depends RESULT_VARIABLE rc
                OUTPUT_VARIABLE fields)
if(NOT rc EQUAL 0 OR NOT fields MATCHES "Package: lsm\n" OR NOT fields MATCHES "libhdf5-cpp-103-1")
  message(FATAL_ERROR "unexpected control fields (${rc}): ${fields}")
endif()
execute_process(COMMAND dpkg -x "${debs}" "${WORK}/root" RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "dpkg -x failed (${rc}): ${err}")
endif()
set(root "${WORK}/root/usr")
foreach(f bin/lsm-runner share/lsm/scenarios/flat_fault.yaml share/lsm/schemas/scenario.schema.json
          share/lsm/analysis/report.py share/doc/lsm/README.md)
  if(NOT EXISTS "${root}/${f}")
    message(FATAL_ERROR "not in the package: /usr/${f}")
  endif()
endforeach()
# Every library the runner needs is found on this machine (the Depends above provide them).
execute_process(COMMAND "${root}/bin/lsm-runner" --version RESULT_VARIABLE rc OUTPUT_VARIABLE v)
if(NOT rc EQUAL 0 OR NOT v MATCHES "${VERSION}")
  message(FATAL_ERROR "packaged lsm-runner --version failed (${rc}): ${v}")
endif()
execute_process(COMMAND "${root}/bin/lsm-runner" "${root}/share/lsm/scenarios/flat_fault.yaml"
                        --out "${WORK}/run" --quiet --set time.duration=200
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0 OR NOT EXISTS "${WORK}/run/summary.json")
  message(FATAL_ERROR "packaged lsm-runner on the packaged flat fault failed (${rc}): ${err}")
endif()
file(READ "${WORK}/run/summary.json" summary)
string(JSON status GET "${summary}" run status)
string(JSON t GET "${summary}" run model_time)
# The run ends within one step of the duration (the flat fault's largest step, dt_max 0.5).
if(NOT status STREQUAL "completed" OR t LESS 199.5)
  message(FATAL_ERROR "the packaged run did not complete: status ${status}, t = ${t}")
endif()
# The packaged Python module (when built), not the build tree's, loads the packaged flat fault.
include("${CMAKE_CURRENT_LIST_DIR}/check_python_module.cmake")
if(PYTHON)
  check_python_module("${root}" packaged)
endif()
file(REMOVE_RECURSE "${WORK}")
message(STATUS "lsm .deb built, unpacked, and its runner ran the flat fault to t = ${t}")
