# SPDX-License-Identifier: BSD-3-Clause
# The arm protocol: codec unit tests (with the documented vectors) and the DBC check
# against an independent decoder (npm candied, installed by scripts/setup; the test skips
# with a message when it is absent).
sqpose_add_test(sqpose_protocol_tests SOURCES protocol_test.cpp LIBS sqpose::protocol)

add_executable(sqpose_protocol_dbc_vectors dbc_vectors.cpp)
target_link_libraries(sqpose_protocol_dbc_vectors PRIVATE sqpose::protocol)
sqpose_warnings(sqpose_protocol_dbc_vectors)

find_program(SQPOSE_NODE node)
if(SQPOSE_NODE)
  # Cross builds: the vector generator runs under the emulator, node on the build machine.
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR " " sqpose_emulator)
  add_test(NAME protocol.dbc_matches_codec
    COMMAND sh -c "${sqpose_emulator} \"$0\" 300 7 | \"$1\" \"$2\" \"$3\" \"$4\""
      $<TARGET_FILE:sqpose_protocol_dbc_vectors> ${SQPOSE_NODE}
      ${CMAKE_CURRENT_SOURCE_DIR}/dbc_check.cjs ${PROJECT_SOURCE_DIR}/docs/sqpose.dbc
      ${PROJECT_SOURCE_DIR}/.cache/node/node_modules/candied)
  set_tests_properties(protocol.dbc_matches_codec PROPERTIES SKIP_RETURN_CODE 77)
else()
  add_test(NAME protocol.dbc_matches_codec
    COMMAND sh -c "echo 'SKIPPED: node is not installed (run scripts/setup)'; exit 77")
  set_tests_properties(protocol.dbc_matches_codec PROPERTIES SKIP_RETURN_CODE 77)
endif()
