# SPDX-License-Identifier: BSD-3-Clause
# The hardware abstraction layer (interfaces, Linux backends, mocks) arrives with issue 4;
# see hal/README.md. Nothing is built here yet.
