# The Python module under ROOT (an install prefix or an unpacked package), not the build
# tree's, loads ROOT's flat fault; WHAT names ROOT in the failure message. Included by
# check_install.cmake and check_package.cmake; PYTHON and PYTHON_DIR come from their callers.
function(check_python_module root what)
  execute_process(COMMAND ${CMAKE_COMMAND} -E env "PYTHONPATH=${root}/${PYTHON_DIR}"
                          "${PYTHON}" -c "import lsm, sys; assert lsm.__file__.startswith(sys.argv[1]), lsm.__file__; print(lsm.load_scenario(sys.argv[2]).name)"
                          "${root}" "${root}/share/lsm/scenarios/flat_fault.yaml"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0 OR NOT out MATCHES "flat_fault")
    message(FATAL_ERROR "the ${what} Python module lsm failed (${rc}): ${out} ${err}")
  endif()
endfunction()
