# SPDX-License-Identifier: BSD-3-Clause
# ctest -P script (also included by check_deb.cmake): the deployed daemon links no
# simulator, no renderer, no tool library and no mock. Lists BINARY's symbols with NM
# (demangled) and fails on any of sqpose::app::sim (sim/), sqpose::synth (tools/synth),
# sqpose::io (tools/io) or a HAL / board mock class.
foreach(v NM BINARY)
  if(NOT DEFINED ${v} OR "${${v}}" STREQUAL "")
    message(FATAL_ERROR "check_deployed_symbols.cmake: -D${v}= is required")
  endif()
endforeach()
execute_process(COMMAND "${NM}" -C "${BINARY}" RESULT_VARIABLE rc OUTPUT_VARIABLE symbols ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} -C ${BINARY} failed (${rc}): ${err}")
endif()
string(LENGTH "${symbols}" n)
if(n LESS 1000)
  message(FATAL_ERROR "${BINARY}: almost no symbols (stripped?): nothing to check")
endif()
set(found "")
foreach(re "sqpose::app::sim::" "sqpose::synth::" "sqpose::io::"
           "sqpose::hal::MockCanBus" "sqpose::hal::ImageSequenceCamera" "sqpose::hal::ScriptedDepthSource"
           "sqpose::board::MockGpio")
  string(REGEX MATCHALL "[^\n]*${re}[^\n]*" hits "${symbols}")
  list(LENGTH hits k)
  if(k GREATER 0)
    list(GET hits 0 first)
    string(APPEND found "  ${k} symbols of ${re}, e.g. ${first}\n")
  endif()
endforeach()
if(found)
  message(FATAL_ERROR "${BINARY} links what only the simulated board may:\n${found}")
endif()
message(STATUS "${BINARY}: no simulator, renderer, tool or mock symbols")
