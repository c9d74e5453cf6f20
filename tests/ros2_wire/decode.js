// The independent decoder of the gaze_ros_bridge wire test (tests/ros2_wire_test.cpp):
// decodes the serialized CDR payloads that a raw DDS reader took from
// rt/<ns>/joint_states and rt/<ns>/robot_description with npm's ROS 2 CDR
// decoder (@foxglove/rosmsg2-serialization) and ROS's own message definitions
// (@foxglove/rosmsg-msgs-common, ROS 2 Jazzy; passed through @foxglove/rosmsg's
// .msg text parser), then checks them against what the servo gateway published.
//
// usage: node decode.js DIR   (DIR: js_*.cdr, rd.cdr, reference.json, expect.json)
// Prints one line per check; exit status 0 when all pass, 1 otherwise.
"use strict";
const fs = require("fs");
const path = require("path");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const { check, exitWithChecks, definitionsOf, encapsulation } = require("./common");

const dir = process.argv[2];

const expect = JSON.parse(fs.readFileSync(path.join(dir, "expect.json"), "utf8"));
const reference = JSON.parse(fs.readFileSync(path.join(dir, "reference.json"), "utf8"));
const byStamp = new Map(reference.map((r) => [BigInt(r.stamp_ns), r]));

// robot_description: std_msgs/String holding the URDF.
const rdReader = new MessageReader(definitionsOf("std_msgs/String"));
const rdBuf = fs.readFileSync(path.join(dir, "rd.cdr"));
check(encapsulation(rdBuf) === 0x0001, `robot_description encapsulation 0x${encapsulation(rdBuf).toString(16)} (CDR_LE)`);
const rd = rdReader.readMessage(rdBuf);
check(rd.data === expect.urdf, `robot_description: ${rd.data.length} characters, equal to the URDF file (${expect.urdf.length})`);
const urdfJoints = new Set([...rd.data.matchAll(/<joint\s+name="([^"]+)"\s+type="revolute"/g)].map((m) => m[1]));

// joint_states: sensor_msgs/JointState.
const jsReader = new MessageReader(definitionsOf("sensor_msgs/JointState"));
const files = fs.readdirSync(dir).filter((f) => /^js_\d+\.cdr$/.test(f)).sort();
check(files.length >= expect.min_samples, `${files.length} joint_states samples (at least ${expect.min_samples})`);
let matched = 0, exact = 0, badEnc = 0, badNames = 0, notInUrdf = 0, emptyEffort = 0;
let pmin = Infinity, pmax = -Infinity;
for (const f of files) {
  const buf = fs.readFileSync(path.join(dir, f));
  if (encapsulation(buf) !== 0x0001) badEnc++;
  const m = jsReader.readMessage(buf);
  if (JSON.stringify(m.name) !== JSON.stringify(expect.names)) badNames++;
  for (const n of m.name) if (!urdfJoints.has(n)) notInUrdf++;
  if (m.effort.length === 0) emptyEffort++;
  const stamp = BigInt(m.header.stamp.sec) * 1000000000n + BigInt(m.header.stamp.nanosec);
  const r = byStamp.get(stamp);
  if (!r) continue;
  matched++;
  const same = (a, b) => a.length === b.length && a.every((v, i) => v === b[i]);
  if (same(Array.from(m.position), r.position) && same(Array.from(m.velocity), r.velocity) && m.header.frame_id === "") exact++;
  const p = m.position[expect.moving_joint];
  pmin = Math.min(pmin, p);
  pmax = Math.max(pmax, p);
}
check(badEnc === 0, `every joint_states sample CDR_LE (${badEnc} not)`);
check(badNames === 0, `joint names ${JSON.stringify(expect.names)} in every sample (${badNames} differ)`);
check(notInUrdf === 0, `every joint name is a revolute joint of the decoded robot_description (${notInUrdf} not)`);
check(emptyEffort === files.length, `effort empty in every sample (${files.length - emptyEffort} not)`);
check(matched >= 0.9 * files.length, `${matched} of ${files.length} stamps are stamps of gaze/joint_state samples`);
check(exact === matched, `${exact} of ${matched} matched samples carry exactly the servo gateway's positions and velocities`);
check(pmax - pmin >= expect.min_travel_rad,
      `joint ${expect.moving_joint} moved ${(pmax - pmin).toFixed(3)} rad in the samples (at least ${expect.min_travel_rad})`);
exitWithChecks();
