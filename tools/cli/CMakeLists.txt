# SPDX-License-Identifier: BSD-3-Clause
# The `sqpose` command-line tool. The command logic is a library so tests can call it.
add_library(sqpose_cli_lib STATIC src/commands.cpp src/json.cpp src/scene_command.cpp)
target_include_directories(sqpose_cli_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(sqpose_cli_lib PUBLIC sqpose::core sqpose::scene sqpose::io sqpose::synth)
target_compile_definitions(sqpose_cli_lib PRIVATE SQPOSE_VERSION="${PROJECT_VERSION}")
sqpose_warnings(sqpose_cli_lib)

add_executable(sqpose src/main.cpp)
target_link_libraries(sqpose PRIVATE sqpose_cli_lib)
sqpose_warnings(sqpose)
# The build puts the tool at <build dir>/sqpose (e.g. build/release/sqpose).
set_target_properties(sqpose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS sqpose RUNTIME DESTINATION bin)
