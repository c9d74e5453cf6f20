# The dependency rules of the libraries (scripts/check-deps.sh, docs/CORE.md
# "Libraries"). At configure time: the transitive link closure of every
# target the rules name, into build/link-deps.txt ("TARGET: LIB LIB ...");
# the test checks the includes of the sources and that closure.
function(_gaze_link_closure target out_var)
  set(_seen "")
  set(_todo ${target})
  while(_todo)
    list(POP_FRONT _todo _t)
    if(NOT TARGET ${_t})
      continue()
    endif()
    get_target_property(_type ${_t} TYPE)
    set(_libs "")
    if(NOT _type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(_direct ${_t} LINK_LIBRARIES)
      if(_direct)
        list(APPEND _libs ${_direct})
      endif()
    endif()
    get_target_property(_iface ${_t} INTERFACE_LINK_LIBRARIES)
    if(_iface)
      list(APPEND _libs ${_iface})
    endif()
    foreach(_l ${_libs})
      # A static library's private dependencies: $<LINK_ONLY:lib>.
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" _l "${_l}")
      if(_l MATCHES "^\\$<" OR _l IN_LIST _seen)
        continue()
      endif()
      list(APPEND _seen ${_l})
      list(APPEND _todo ${_l})
    endforeach()
  endwhile()
  set(${out_var} "${_seen}" PARENT_SCOPE)
endfunction()

set(_gaze_deps_text "")
foreach(_t gaze_core gaze_metrics gaze_simulator gaze_dds gaze_client gaze_controller gazectl servo_gateway vision_gateway
           gaze_vision gaze_vision_render
           gaze_monitor gaze_sim gaze_ros_bridge)
  if(TARGET ${_t})
    _gaze_link_closure(${_t} _closure)
    list(JOIN _closure " " _closure_text)
    string(APPEND _gaze_deps_text "${_t}: ${_closure_text}\n")
  endif()
endforeach()
file(WRITE ${CMAKE_BINARY_DIR}/link-deps.txt "${_gaze_deps_text}")

add_test(NAME deps.rules COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-deps.sh ${CMAKE_BINARY_DIR}
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(deps.rules PROPERTIES TIMEOUT 30)
