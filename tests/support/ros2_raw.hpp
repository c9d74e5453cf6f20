#pragma once
// Raw ROS 2 endpoints for the bridge's wire tests (tests/ros2_wire_test.cpp,
// tests/ros2_action_test.cpp): readers and writers with ROS 2's QoS and no
// partition, serialized payloads taken as they are on the wire, and the files
// the independent decoders (tests/ros2_wire/*.js, npm) read.
#include "gaze/dds/dds.hpp"
#include "process.hpp"

#include <dds/ddsi/ddsi_serdata.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace gaze::testing {

inline std::string modules_dir() { return source_dir() + "/tests/ros2_wire/node_modules"; }

inline std::string missing_tools() {
  if (std::system("command -v node >/dev/null 2>&1") != 0) return "node not installed (scripts/install-deps.sh)";
  if (!std::filesystem::exists(modules_dir() + "/@foxglove/rosmsg2-serialization/package.json")) {
    return "@foxglove/rosmsg2-serialization not installed (scripts/install-deps.sh: npm ci --prefix tests/ros2_wire)";
  }
  return "";
}

// A raw reader of a ROS 2 topic: no partition (ROS 2 uses none), reliable.
inline dds_entity_t ros_reader(dds::Participant& p, const dds_topic_descriptor_t* desc, const char* name, bool transient_local,
                        int depth) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(q, transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  const dds_entity_t r = dds_create_reader(p.id(), p.topic(desc, name), q, nullptr);
  dds_delete_qos(q);
  return r;
}

// Takes every serialized sample available; appends the payloads (with their
// 4-byte encapsulation header) to out.
inline void take_cdr(dds_entity_t reader, std::vector<std::vector<unsigned char>>& out) {
  for (;;) {
    ddsi_serdata* sd[16];
    dds_sample_info_t si[16];
    const dds_return_t n = dds_takecdr(reader, sd, 16, si, DDS_ANY_STATE);
    if (n <= 0) return;
    for (int i = 0; i < n; ++i) {
      if (si[i].valid_data) {
        std::vector<unsigned char> b(ddsi_serdata_size(sd[i]));
        ddsi_serdata_to_ser(sd[i], 0, b.size(), b.data());
        out.push_back(std::move(b));
      }
      ddsi_serdata_unref(sd[i]);
    }
  }
}

inline void write_file(const std::string& path, const void* data, size_t size) {
  std::ofstream f(path, std::ios::binary);
  f.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
}

// Every payload of a topic in one file: [u32 little-endian length][payload]...
inline void write_payloads(const std::string& path, const std::vector<std::vector<unsigned char>>& payloads) {
  std::ofstream f(path, std::ios::binary);
  for (const auto& b : payloads) {
    const uint32_t n = static_cast<uint32_t>(b.size());
    const unsigned char len[4] = {static_cast<unsigned char>(n), static_cast<unsigned char>(n >> 8),
                                  static_cast<unsigned char>(n >> 16), static_cast<unsigned char>(n >> 24)};
    f.write(reinterpret_cast<const char*>(len), 4);
    f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
  }
}

// A raw writer of a ROS 2 topic as `ros2 topic pub` makes one: reliable,
// volatile, keep last 10, no partition, XCDR1.
inline dds_entity_t ros_writer(dds::Participant& p, const dds_topic_descriptor_t* desc, const char* name) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 10);
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(q, 1, xcdr1);
  const dds_entity_t w = dds_create_writer(p.id(), p.topic(desc, name), q, nullptr);
  dds_delete_qos(q);
  return w;
}

}  // namespace gaze::testing
