// gaze_dds (the services and tools): the DDS layer logs to spdlog's default
// logger unless given another sink (gaze/dds/dds.hpp, default_log_sink).
#include "gaze/dds/dds.hpp"
#include "gaze/dds/service.hpp"

namespace gaze::dds {

LogSink* default_log_sink() {
  static service::SpdlogSink sink;
  return &sink;
}

}  // namespace gaze::dds
