add_executable(servo_gateway main.cpp servo_gateway.cpp backend.cpp)
target_link_libraries(servo_gateway PRIVATE gaze_dds CLI11::CLI11)
install(TARGETS servo_gateway RUNTIME DESTINATION bin)
