# SPDX-License-Identifier: BSD-3-Clause
# The board description and libgpiod lines arrive with issue 4; see board/README.md.
