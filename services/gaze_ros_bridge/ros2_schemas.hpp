#pragma once
/// The ROS 2 message definitions of the bridge's topics as `ros2msg`
/// schema text (the root type's fields, then each type it uses under
/// "MSG: pkg/Type" after a line of 80 '='), the form rosbag2 writes in MCAP
/// and Foxglove's WebSocket protocol advertises. Written from ROS 2's own
/// .msg files (builtin_interfaces, std_msgs, sensor_msgs, geometry_msgs,
/// tf2_msgs, diagnostic_msgs; constants left out, as they carry no data).
#include <string>

namespace gaze::ros_bridge::schema {

inline const std::string kSep = "\n================================================================================\n";
inline const std::string kTime = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec";
inline const std::string kHeader = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id";

inline const std::string kJointState = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                                       "float64[] effort" + kSep + kHeader + kSep + kTime;
inline const std::string kString = "string data";
inline const std::string kPointStamped = "std_msgs/Header header\ngeometry_msgs/Point point" + kSep + kHeader + kSep + kTime +
                                         kSep + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z";
inline const std::string kTFMessage =
    "geometry_msgs/TransformStamped[] transforms" + kSep +
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform" +
    kSep + kHeader + kSep + kTime + kSep +
    "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation" + kSep +
    "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z" + kSep +
    "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w";
inline const std::string kDiagnosticArray =
    "std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status" + kSep + kHeader + kSep + kTime + kSep +
    "MSG: diagnostic_msgs/DiagnosticStatus\nbyte level\nstring name\nstring message\nstring hardware_id\n"
    "diagnostic_msgs/KeyValue[] values" +
    kSep + "MSG: diagnostic_msgs/KeyValue\nstring key\nstring value";

}  // namespace gaze::ros_bridge::schema
