add_subdirectory(gaze_sim)
