# SPDX-License-Identifier: BSD-3-Clause
# One board's wiring: the board description, GPIO through libgpiod (the real backend) and
# a scripted mock, siblings under gpio/. See board/README.md.
find_package(PkgConfig REQUIRED)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
if(GPIOD_VERSION VERSION_GREATER_EQUAL 2)
  message(FATAL_ERROR "libgpiod ${GPIOD_VERSION} found: sqpose's GPIO backend is written "
          "for the 1.6 C API (Debian 12); a backend for the 2.x API is not implemented.")
endif()

add_library(sqpose_board STATIC src/board_description.cpp)
add_library(sqpose::board ALIAS sqpose_board)
target_include_directories(sqpose_board PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_board PUBLIC sqpose::hal)
target_compile_options(sqpose_board PRIVATE -fno-exceptions)
sqpose_warnings(sqpose_board)

add_library(sqpose_board_gpiod STATIC gpio/gpiod/src/gpiod_gpio_v1.cpp)
add_library(sqpose::board_gpiod ALIAS sqpose_board_gpiod)
target_include_directories(sqpose_board_gpiod PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/gpio/gpiod/include)
target_link_libraries(sqpose_board_gpiod PUBLIC sqpose::board PRIVATE PkgConfig::GPIOD)
target_compile_options(sqpose_board_gpiod PRIVATE -fno-exceptions)
sqpose_warnings(sqpose_board_gpiod)

add_library(sqpose_board_gpio_mock STATIC gpio/mock/src/mock_gpio.cpp)
add_library(sqpose::board_gpio_mock ALIAS sqpose_board_gpio_mock)
target_include_directories(sqpose_board_gpio_mock PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/gpio/mock/include)
target_link_libraries(sqpose_board_gpio_mock PUBLIC sqpose::board)
target_compile_options(sqpose_board_gpio_mock PRIVATE -fno-exceptions)
sqpose_warnings(sqpose_board_gpio_mock)
