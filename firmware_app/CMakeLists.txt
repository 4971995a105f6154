# SPDX-License-Identifier: BSD-3-Clause
# The daemon arrives with issue 5; see firmware_app/README.md.
