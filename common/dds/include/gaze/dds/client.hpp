#pragma once
/// gaze::Client for the project's own tools (gazectl, tests): the installed
/// SDK header gaze/client.hpp (the client, docs/GOALS.md), plus what those
/// tools use beside it: the configuration, the DDS layer and the raw IDL
/// samples (gaze_msgs_GazeEvent, gaze_msgs_ControllerStatus) of the
/// next_event and status overloads. Applications include gaze/client.hpp.
#include "gaze/client.hpp"
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/goals.hpp"
