#pragma once
/// The start-up check of the services that write for a head (issue 22):
/// before a vision source, controller or servo gateway creates any writer,
/// it looks through DDS discovery for a live writer of its own role for the
/// same robot id (the DDS partition gaze.<robot id> of its domain), and if
/// it finds one, it says which (role, host, process, pid: Cyclone's
/// participant properties __Hostname, __Pid, __ProcessName) and how to start
/// beside it, and exits with kExitHeadTaken having written nothing. The
/// runtime INTRUSION detection (gaze::SoleSource) stays for writers that
/// appear anyway (docs/FAULTS.md "A second system for the same head").
#include "gaze/dds/dds.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace gaze::dds {

/// The exit status of a service (and of deploy/launch.sh, gazectl
/// check-head) that found the head already driven: refused before writing.
inline constexpr int kExitHeadTaken = 5;

/// The roles that write for a head, each recognised by the writers of one topic.
enum class HeadRole {
  kVisionSource,  ///< gaze/target_observation (vision_gateway)
  kController,    ///< gaze/joint_command (gaze_controller)
  kServoGateway,  ///< gaze/joint_state (servo_gateway)
};
const char* role_name(HeadRole r);   ///< "vision source", "controller", "servo gateway"
const char* role_topic(HeadRole r);  ///< its topic

/// One live writer of a role found by discovery.
struct HeadWriter {
  HeadRole role = HeadRole::kServoGateway;
  std::string host;     ///< __Hostname of its participant ("" when DDS does not say)
  std::string process;  ///< __ProcessName
  long pid = -1;        ///< __Pid (-1: unknown)
  int32_t strength = 0; ///< its ownership strength (the controller's command writer)
  long controller_id = -1;  ///< a controller's id (from its gaze/controller_status), -1 unknown
  std::string describe() const;  ///< "pid 123 (gaze_controller) on host vm, ..."
};

struct StartCheckOptions {
  /// How long discovery is given to find the writers already there
  /// (dds.start_check_s): what the check adds to the service's start-up.
  double wait_s = 0.3;
  /// A controller: its ownership strength and id. A live controller that
  /// differs in both is a hot standby (or the primary beside a standby):
  /// not in the way, as the servo gateway's own rule (gaze::ServoNode).
  int32_t own_strength = -1;
  long own_controller_id = -1;
};

/// The live writers of `role` in `p`'s partition and domain that are in the
/// way, seen within o.wait_s (it returns as soon as one is found). Creates
/// readers only (never a writer). A writer of a process on this host that is
/// gone (its discovery lingers up to the participant lease after a kill -9)
/// or whose liveliness lease has expired is not counted.
/// Several roles are looked for at once (one wait). Under DDS Security, where
/// a service may not read its own role's topic, the discovered writers
/// (DCPSPublication) are used, without their liveliness.
std::vector<HeadWriter> find_head_writers(Participant& p, const std::vector<HeadRole>& roles, const StartCheckOptions& o);

/// The wait for this process: dds.start_check_s, or on a Cyclone
/// configuration with DDS Security (CYCLONEDDS_URI) dds.start_check_secure_s
/// if longer (the handshakes and key exchanges take longer than discovery).
double start_check_wait_s(const DdsConfig& d);

/// The message for the log: which writer, and how to start beside it.
std::string head_taken_message(const std::string& service, HeadRole role, const Participant& p,
                               const std::vector<HeadWriter>& found);

/// For a service's main(), before any writer exists: joins the domain with a
/// participant of its own (deleted on return), looks, logs the outcome
/// (error level when taken) and returns kExitHeadTaken when the head is
/// taken, 0 when it is free. Throws DdsError as Participant does.
int check_head_free(const std::string& service, HeadRole role, int domain_id, const std::string& robot_id,
                    const StartCheckOptions& o);

}  // namespace gaze::dds
