// gaze_client (the application SDK): the DDS layer logs nothing unless the
// application gives a sink (gaze::ClientOptions::log; gaze/dds/dds.hpp,
// default_log_sink). No spdlog in the SDK's link closure.
#include "gaze/dds/dds.hpp"

namespace gaze::dds {

LogSink* default_log_sink() { return nullptr; }

}  // namespace gaze::dds
