# SPDX-License-Identifier: BSD-3-Clause
sqpose_hal_library(sqpose_hal_socketcan SOURCES src/socketcan_link.cpp LIBS sqpose::hal)
add_library(sqpose::hal_socketcan ALIAS sqpose_hal_socketcan)
