add_subdirectory(gaze_sim)
# The four services of the distributed system (each one executable in build/bin/).
foreach(_svc vision_gateway vision_tools gaze_controller servo_gateway gaze_sim_base gaze_monitor gazectl gaze_ros_bridge)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_svc}/CMakeLists.txt)
    add_subdirectory(${_svc})
  endif()
endforeach()
