# SPDX-License-Identifier: BSD-3-Clause
# The arrows between the rooms, checked at configure time (docs/architecture.md):
#   core <- hal <- board <- firmware_app (the deployed daemon), tools and sim beside them.
# A target under core/ links only core targets; one under hal/ or board/ never links a
# tools, sim or app target; the deployed executables (sqposed, sqpose-can) link no
# renderer, simulator or mock. A violation stops the configure step with the chain of
# links that makes it.

# All targets defined in `dir` and the directories below it.
function(_sqpose_targets_under dir out)
  get_property(targets DIRECTORY "${dir}" PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY "${dir}" PROPERTY SUBDIRECTORIES)
  foreach(sub IN LISTS subdirs)
    _sqpose_targets_under("${sub}" more)
    list(APPEND targets ${more})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()

# The project targets `target` links, directly or through others, as "a>b>c" chains.
function(_sqpose_link_closure target out)
  set(seen "${target}")
  set(queue "${target}")
  set(chains "")
  set(chain_of_${target} "${target}")
  while(queue)
    list(POP_FRONT queue t)
    get_target_property(type ${t} TYPE)
    set(libs "")
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(direct ${t} LINK_LIBRARIES)
      if(direct)
        list(APPEND libs ${direct})
      endif()
    endif()
    get_target_property(iface ${t} INTERFACE_LINK_LIBRARIES)
    if(iface)
      list(APPEND libs ${iface})
    endif()
    foreach(lib IN LISTS libs)
      if(NOT TARGET "${lib}")
        continue()
      endif()
      get_target_property(real "${lib}" ALIASED_TARGET)
      if(real)
        set(lib "${real}")
      endif()
      get_target_property(imported "${lib}" IMPORTED)
      if(imported OR lib IN_LIST seen)
        continue()
      endif()
      list(APPEND seen "${lib}")
      list(APPEND queue "${lib}")
      set(chain_of_${lib} "${chain_of_${t}}>${lib}")
      list(APPEND chains "${chain_of_${lib}}")
    endforeach()
  endwhile()
  set(${out} ${chains} PARENT_SCOPE)
endfunction()

# Fails when a target under `dir` links (transitively) a target matching `forbidden`.
function(_sqpose_forbid dir forbidden why)
  _sqpose_targets_under("${PROJECT_SOURCE_DIR}/${dir}" targets)
  foreach(t IN LISTS targets)
    _sqpose_link_closure(${t} chains)
    foreach(c IN LISTS chains)
      string(REGEX MATCH "[^>]+$" last "${c}")
      if(last MATCHES "${forbidden}")
        message(FATAL_ERROR "layering: ${t} links ${last} (${c}): ${why}")
      endif()
    endforeach()
  endforeach()
endfunction()

function(sqpose_check_layering)
  # Targets by room: core/ sqpose_core, sqpose_scene, sqpose_protocol; hal/ sqpose_hal*;
  # board/ sqpose_board*; firmware_app/ sqpose_app, sqpose_can_tool, sqposed, sqpose-can;
  # tools/ sqpose_io, sqpose_synth, sqpose_replay, sqpose_cli_lib, sqpose; sim/ sqpose_sim.
  set(tools_or_above "^(sqpose_io|sqpose_synth|sqpose_replay|sqpose_cli_lib|sqpose|sqpose_sim|sqposed-sim|sqpose_app|sqpose_can_tool|sqposed|sqpose-can)$")
  _sqpose_forbid(core "^sqpose_(hal|board|app|io|synth|replay|cli_lib|sim|can_tool)"
                 "core/ stands on nothing but Eigen and the standard library")
  _sqpose_forbid(hal "${tools_or_above}|^sqpose_board" "hal/ stands on core/ only")
  _sqpose_forbid(board "${tools_or_above}" "board/ stands on hal/ and core/ only")
  foreach(exe sqposed sqpose-can)
    if(TARGET ${exe})
      _sqpose_link_closure(${exe} chains)
      foreach(c IN LISTS chains)
        string(REGEX MATCH "[^>]+$" last "${c}")
        if(last MATCHES "^(sqpose_synth|sqpose_sim|sqpose_io|sqpose_replay)$|_mock$")
          message(FATAL_ERROR "layering: the deployed ${exe} links ${last} (${c}): it carries "
                  "no renderer, simulator, mock or host file tool")
        endif()
      endforeach()
    endif()
  endforeach()
endfunction()
