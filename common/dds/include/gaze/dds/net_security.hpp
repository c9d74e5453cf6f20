#pragma once
/// Secure by default on a network (docs/SECURITY.md, "Secure by default"):
/// what the Cyclone configuration in CYCLONEDDS_URI says about the network
/// (its interfaces, its <Security> section, its identity certificate), the
/// start-up check every service and gaze::Client run (dds.hpp,
/// require_cyclone_config), and the notice the health state then carries.
#include "gaze/dds/dds.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace gaze::dds {

/// Exit status of a service whose own identity certificate is expired or not
/// yet valid (docs/SECURITY.md; the systemd units do not restart it).
inline constexpr int kExitCertificateNotValid = 6;

/// Thrown by the start-up check when this process's identity certificate is
/// outside its validity (or unreadable): the message names the file, the dates
/// and how to renew. Services exit kExitCertificateNotValid.
class CertificateError : public DdsError {
 public:
  using DdsError::DdsError;
};

/// ${VAR} and ${VAR:-default} expanded from the environment, as Cyclone does
/// (an unset or empty VAR takes the default; ${VAR} unset: empty).
std::string expand_cyclone_vars(const std::string& text);

/// What a Cyclone configuration (the text of CYCLONEDDS_URI's files, comments
/// removed, variables expanded) says about the network.
struct CycloneProfile {
  bool has_security = false;            ///< a <Security> section
  std::vector<std::string> interfaces;  ///< NetworkInterface name= / address= (and the old NetworkInterfaceAddress)
  bool loopback_only = false;           ///< at least one interface, all of them loopback (lo*, 127.*, ::1)
  std::string identity_certificate;     ///< <IdentityCertificate> path ("file:" removed), "" if none
};
/// Inspects the configuration text (one XML document or several concatenated).
CycloneProfile inspect_cyclone_xml(const std::string& xml);
/// Reads CYCLONEDDS_URI's value: "file://PATH", "PATH" or inline "<CycloneDDS>…",
/// several separated by ','. Throws DdsError naming a file it cannot read.
CycloneProfile inspect_cyclone_uri(const std::string& uri);

/// The validity of an X.509 certificate (PEM) [s since 1970, UTC].
struct CertificateValidity {
  int64_t not_before_s = 0;
  int64_t not_after_s = 0;
};
/// Reads the first certificate of a PEM file; nullopt and `error` on failure.
std::optional<CertificateValidity> read_certificate_validity(const std::string& pem_path, std::string& error);
/// "2025-01-31 12:00:00 UTC"
std::string format_utc(int64_t epoch_s);

/// The start-up check (called by require_cyclone_config; `uri` may be empty:
/// Cyclone's default configuration, which is plain and on the main interface):
///  - a configuration without <Security> on an interface other than loopback
///    is refused (DdsError) unless allow_plain (dds.allow_plain_network or
///    GAZE_ALLOW_PLAIN_NETWORK=1); allowed, it is logged as a warning now and
///    every minute, and the health state starts with "PLAIN NETWORK";
///  - a secure configuration's identity certificate outside its validity at
///    `now_s` throws CertificateError; within `warn_days` of its end it is
///    logged now and every minute, and the health state starts with
///    "CERT EXPIRES in N days".
void check_network_security(const std::string& uri, bool allow_plain, int warn_days, int64_t now_s, LogSink* log);

/// GAZE_ALLOW_PLAIN_NETWORK=1 (or "yes", "true") in the environment.
bool plain_network_allowed_by_env();

/// The notice the health state starts with ("" when none), for a given time
/// [s since 1970]; fill_health prepends it. No allocation.
void security_notice(char* out, size_t size, int64_t now_s);

/// A health state without the notices fill_health put in front of it
/// ("PLAIN NETWORK; ", "CERT EXPIRES in N days; ", "CERT EXPIRED; "): what
/// the service itself said, for the readers that look at its words.
inline std::string_view without_security_notice(std::string_view state) {
  for (bool again = true; again;) {
    again = false;
    for (std::string_view n : {std::string_view("PLAIN NETWORK; "), std::string_view("CERT EXPIRED; "),
                               std::string_view("CERT EXPIRES in ")}) {
      if (!state.starts_with(n)) continue;
      const size_t end = state.find("; ");
      if (end == std::string_view::npos) return state;
      state.remove_prefix(end + 2);
      again = true;
    }
  }
  return state;
}

}  // namespace gaze::dds
