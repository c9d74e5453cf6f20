// The independent decoder of the bridge's system test (tests/ros2_wire_test.cpp,
// RosBridge.TfPointsDiagnosticsAndLookAtOnTheWholeSystem): decodes rt/tf,
// rt/tf_static, rt/<ns>/target_point, rt/<ns>/fixation_point and
// rt/diagnostics with npm's @foxglove/rosmsg2-serialization and ROS 2 Jazzy's
// definitions, composes the transform tree from the decoded messages alone
// and compares it with the core's forward kinematics at the same joint-state
// stamps (expect_system.json, written by the test from its own readers).
//
// usage: node decode_system.js DIR
// Prints one line per check; exit status 0 when all pass, 1 otherwise.
"use strict";
const fs = require("fs");
const path = require("path");
const { check, exitWithChecks, readAll: readPayloads } = require("./common");

const dir = process.argv[2];
const readAll = (file, type) => readPayloads(dir, file, type);

const stampOf = (h) => BigInt(h.stamp.sec) * 1000000000n + BigInt(h.stamp.nanosec);

// Rigid transforms as {t: [x,y,z], q: [x,y,z,w]}.
function qmul(a, b) {
  return [a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
          a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
          a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
          a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2]];
}
function rotate(q, v) {
  const p = qmul(qmul(q, [v[0], v[1], v[2], 0]), [-q[0], -q[1], -q[2], q[3]]);
  return [p[0], p[1], p[2]];
}
function compose(a, b) {  // a * b
  const r = rotate(a.q, b.t);
  return { t: [a.t[0] + r[0], a.t[1] + r[1], a.t[2] + r[2]], q: qmul(a.q, b.q) };
}
const fromMsg = (tr) => ({ t: [tr.translation.x, tr.translation.y, tr.translation.z],
                           q: [tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w] });

const expect = JSON.parse(fs.readFileSync(path.join(dir, "expect_system.json"), "utf8"));

// tf_static: the fixed joints and the optical frames.
const statics = readAll("tf_static.bin", "tf2_msgs/TFMessage");
check(statics.length === 1, `one tf_static message for a late joiner (${statics.length})`);
const parent = new Map();  // child -> {parent, T}
for (const t of statics[0].transforms) parent.set(t.child_frame_id, { parent: t.header.frame_id, T: fromMsg(t.transform) });
const optical = `${expect.camera_link}_optical_frame`;
check(parent.has(optical) && parent.get(optical).parent === expect.camera_link,
      `tf_static has ${optical} under ${expect.camera_link}`);
if (parent.has(optical)) {
  // The optical frame's z axis is the camera link's x (the pointing direction).
  const z = rotate(parent.get(optical).T.q, [0, 0, 1]), y = rotate(parent.get(optical).T.q, [0, 1, 0]);
  check(Math.abs(z[0] - 1) < 1e-12 && Math.abs(y[2] + 1) < 1e-12,
        `optical frame: z along the camera's x, y down (z ${z.map((v) => v.toFixed(3))}, y ${y.map((v) => v.toFixed(3))})`);
}

// tf: compose base -> camera from the decoded messages alone.
const tfs = readAll("tf.bin", "tf2_msgs/TFMessage");
const ref = new Map(expect.joint_states.map((r) => [BigInt(r.stamp_ns), r]));
let matched = 0, worstT = 0, worstR = 0, broken = 0;
for (const m of tfs) {
  const tree = new Map(parent);
  let stamp = null;
  for (const t of m.transforms) {
    tree.set(t.child_frame_id, { parent: t.header.frame_id, T: fromMsg(t.transform) });
    stamp = stampOf(t.header);
  }
  const r = ref.get(stamp);
  if (!r) continue;
  let frame = expect.camera_link, T = { t: [0, 0, 0], q: [0, 0, 0, 1] }, hops = 0;
  while (frame !== expect.base_link && tree.has(frame) && hops++ < 32) {
    const e = tree.get(frame);
    T = compose(e.T, T);
    frame = e.parent;
  }
  if (frame !== expect.base_link) { broken++; continue; }
  matched++;
  worstT = Math.max(worstT, Math.hypot(T.t[0] - r.t[0], T.t[1] - r.t[1], T.t[2] - r.t[2]));
  const dot = Math.abs(T.q[0] * r.q[0] + T.q[1] * r.q[1] + T.q[2] * r.q[2] + T.q[3] * r.q[3]);
  worstR = Math.max(worstR, 2 * Math.acos(Math.min(1, dot)));
}
check(broken === 0, `every tf message connects ${expect.camera_link} to ${expect.base_link} (${broken} do not)`);
check(matched >= 0.9 * tfs.length, `${matched} of ${tfs.length} tf stamps are joint-state stamps`);
check(worstT < 1e-9 && worstR < 1e-7,
      `composed tf = forward kinematics: worst ${worstT.toExponential(2)} m, ${worstR.toExponential(2)} rad`);

// target_point and fixation_point: the controller's figures, bit for bit.
const statuses = new Map(expect.statuses.map((s) => [BigInt(s.stamp_ns), s]));
for (const [file, key] of [["target.bin", "estimate"], ["fixation.bin", "fixation"]]) {
  const pts = readAll(file, "geometry_msgs/PointStamped");
  let same = 0, seen = 0, badFrame = 0;
  for (const p of pts) {
    if (p.header.frame_id !== expect.base_link) badFrame++;
    const s = statuses.get(stampOf(p.header));
    if (!s) continue;
    seen++;
    if (p.point.x === s[key][0] && p.point.y === s[key][1] && p.point.z === s[key][2]) same++;
  }
  check(badFrame === 0, `${file}: frame_id ${expect.base_link} in every message (${badFrame} not)`);
  check(seen >= 0.9 * pts.length && same === seen, `${file}: ${same} of ${seen} (of ${pts.length}) equal the controller status of their cycle`);
}
const targets = readAll("target.bin", "geometry_msgs/PointStamped");
const first = targets.slice(10, 150);  // tracking the static target, before the look_at goals
const tr = expect.truth;
const dev = first.map((p) => Math.hypot(p.point.x - tr[0], p.point.y - tr[1], p.point.z - tr[2]));
const meanDev = dev.reduce((a, b) => a + b, 0) / Math.max(1, dev.length);
check(dev.length > 100 && meanDev < 0.05, `target_point ${(meanDev * 1000).toFixed(1)} mm from the true target on average (< 50)`);

// diagnostics: every service OK while running; the killed vision gateway STALE.
const diags = readAll("diag.bin", "diagnostic_msgs/DiagnosticArray");
const levelAt = (i, name) => {
  const s = diags[i] && diags[i].status.find((x) => x.name === name || x.name.startsWith(`${name}/`));
  return s ? s.level : -1;
};
const running = Math.max(0, expect.diag_running_index - 1);
for (const name of expect.services) {
  check(levelAt(running, name) === 0, `diagnostics: ${name} OK while running (level ${levelAt(running, name)})`);
}
const last = diags.length - 1;
check(last > expect.diag_killed_index, `${last - expect.diag_killed_index} diagnostics after the kill -9`);
check(levelAt(last, "gaze/vision_gateway") === 3, `diagnostics: gaze/vision_gateway STALE 5 s after kill -9 (level ${levelAt(last, "gaze/vision_gateway")})`);
const vg = diags[last] && diags[last].status.find((x) => x.name.startsWith("gaze/vision_gateway"));
console.log(`names: ${diags[last] ? diags[last].status.map((s) => `${s.name} ${s.level} "${s.message}"`).join("; ") : ""}`);
check(vg && vg.message.startsWith("no report for") && vg.values.some((kv) => kv.key === "state"),
      `its message says why: "${vg ? vg.message : ""}"`);
check(diags.length > 0 && diags[0].status.every((s) => s.hardware_id !== ""), "every status has a hardware_id (the robot id)");
exitWithChecks();
