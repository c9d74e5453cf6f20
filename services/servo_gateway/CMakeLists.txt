add_executable(servo_gateway main.cpp servo_gateway.cpp backend.cpp)
# backend.cpp's simulated head (the sim backend) is the simulator's SimHead.
target_link_libraries(servo_gateway PRIVATE gaze_dds gaze_simulator CLI11::CLI11)
install(TARGETS servo_gateway RUNTIME DESTINATION bin)
