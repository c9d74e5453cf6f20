// The independent decoder of the PointHead action test (tests/ros2_action_test.cpp):
// decodes every request, reply, feedback and status payload taken from the
// wire with npm's @foxglove/rosmsg2-serialization and the definitions as ROS
// ships them: control_msgs's PointHead.action, action_msgs's CancelGoal.srv,
// and rosidl's action and service derivation (SendGoal, GetResult,
// FeedbackMessage; rmw_cyclonedds's request header: uint64 guid, int64 seq,
// in front of every request and reply). The common types (UUID, Time,
// Duration, GoalInfo, GoalStatusArray, PointStamped, Vector3) come from
// @foxglove/rosmsg-msgs-common (ROS 2 Jazzy).
//
// usage: node decode_action.js DIR   (DIR: *.bin written by the test, expect_action.json)
"use strict";
const fs = require("fs");
const path = require("path");
const { check, exitWithChecks, readAll: readPayloads } = require("./common");

const dir = process.argv[2];

// control_msgs/action/PointHead.action (ROS 2, control_msgs), split by rosidl.
const HEADER = "uint64 request_guid\nint64 request_seq\n";  // rmw_cyclonedds's cdds_request_header_t
const custom = {
  "control_msgs/PointHead_Goal":
    "geometry_msgs/PointStamped target\ngeometry_msgs/Vector3 pointing_axis\nstring pointing_frame\n" +
    "builtin_interfaces/Duration min_duration\nfloat64 max_velocity\n",
  "control_msgs/PointHead_Result": "uint8 structure_needs_at_least_one_member\n",
  "control_msgs/PointHead_Feedback": "float64 pointing_angle_error\n",
  "control_msgs/PointHead_SendGoal_Request": HEADER + "unique_identifier_msgs/UUID goal_id\ncontrol_msgs/PointHead_Goal goal\n",
  "control_msgs/PointHead_SendGoal_Response": HEADER + "bool accepted\nbuiltin_interfaces/Time stamp\n",
  "control_msgs/PointHead_GetResult_Request": HEADER + "unique_identifier_msgs/UUID goal_id\n",
  "control_msgs/PointHead_GetResult_Response": HEADER + "int8 status\ncontrol_msgs/PointHead_Result result\n",
  "control_msgs/PointHead_FeedbackMessage": "unique_identifier_msgs/UUID goal_id\ncontrol_msgs/PointHead_Feedback feedback\n",
  // action_msgs/srv/CancelGoal.srv
  "action_msgs/CancelGoal_Request": HEADER + "action_msgs/GoalInfo goal_info\n",
  "action_msgs/CancelGoal_Response": HEADER + "int8 return_code\naction_msgs/GoalInfo[] goals_canceling\n",
};
const readAll = (file, type) => readPayloads(dir, file, type, custom);
const idOf = (uuid) => String(uuid[0]);  // the test fills a goal's 16 bytes with one value
const expect = JSON.parse(fs.readFileSync(path.join(dir, "expect_action.json"), "utf8"));
const guid = BigInt(expect.guid);

// Requests as the test wrote them (our IDL on the wire = ROS's definition).
const sendRq = readAll("send_goal_rq.bin", "control_msgs/PointHead_SendGoal_Request");
let sameRq = 0;
for (const e of expect.requests) {
  const r = sendRq.find((x) => Number(x.request_seq) === e.seq);
  if (!r) continue;
  const g = r.goal;
  const ok = r.request_guid === guid && idOf(r.goal_id.uuid) === String(e.id) && r.goal_id.uuid.every((b) => b === e.id) &&
    g.target.point.x === e.point[0] && g.target.point.y === e.point[1] && g.target.point.z === e.point[2] &&
    g.pointing_frame === e.pointing_frame && g.pointing_axis.x === e.axis[0] && g.pointing_axis.y === e.axis[1] &&
    g.pointing_axis.z === e.axis[2] && g.max_velocity === e.max_velocity &&
    Math.abs(g.min_duration.sec + g.min_duration.nanosec * 1e-9 - e.min_duration_s) < 1e-9;
  if (ok) sameRq++;
}
check(sameRq === expect.requests.length, `${sameRq} of ${expect.requests.length} send_goal requests decode to what was sent`);

// send_goal replies: one per request, the request's header, accepted as expected.
const sendRr = readAll("send_goal_rr.bin", "control_msgs/PointHead_SendGoal_Response");
let rightAnswer = 0;
for (const e of expect.requests) {
  const r = sendRr.filter((x) => Number(x.request_seq) === e.seq && x.request_guid === guid);
  if (r.length === 1 && r[0].accepted === expect.accepted[String(e.id)] && (r[0].stamp.sec > 0 || !r[0].accepted)) rightAnswer++;
  else console.log(`     goal ${e.id}: replies ${JSON.stringify(r.map((x) => x.accepted))}, expected ${expect.accepted[String(e.id)]}`);
}
check(rightAnswer === expect.requests.length, `${rightAnswer} of ${expect.requests.length} send_goal replies: one each, its header, accepted as expected`);

// get_result replies: the final status of each goal.
const resRq = readAll("get_result_rq.bin", "control_msgs/PointHead_GetResult_Request");
const resRr = readAll("get_result_rr.bin", "control_msgs/PointHead_GetResult_Response");
let rightResult = 0;
for (const [id, st] of Object.entries(expect.final_status)) {
  const rq = resRq.find((x) => idOf(x.goal_id.uuid) === id);
  const rr = rq && resRr.find((x) => x.request_seq === rq.request_seq && x.request_guid === guid);
  if (rr && rr.status === st && rr.result.structure_needs_at_least_one_member === 0) rightResult++;
  else console.log(`     goal ${id}: result ${rr ? rr.status : "none"}, expected ${st}`);
}
check(rightResult === Object.keys(expect.final_status).length, `${rightResult} get_result replies with the expected final status`);

// cancel: F canceling (return code 0, F listed), the unknown id: ERROR_UNKNOWN_GOAL_ID (2).
const canRr = readAll("cancel_goal_rr.bin", "action_msgs/CancelGoal_Response");
check(canRr.length === 2, `two cancel replies (${canRr.length})`);
if (canRr.length === 2) {
  check(canRr[0].return_code === 0 && canRr[0].goals_canceling.length === 1 && idOf(canRr[0].goals_canceling[0].goal_id.uuid) === "246",
        `cancel of F: return code ${canRr[0].return_code}, canceling ${canRr[0].goals_canceling.map((g) => idOf(g.goal_id.uuid))}`);
  check(canRr[1].return_code === 2 && canRr[1].goals_canceling.length === 0, `cancel of an unknown goal: return code ${canRr[1].return_code} (2)`);
}

// feedback: for the executing goals only, pointing_angle_error falling to under 1 deg for A.
const fb = readAll("feedback.bin", "control_msgs/PointHead_FeedbackMessage");
const ids = new Set(fb.map((f) => idOf(f.goal_id.uuid)));
check([...ids].every((i) => ["161", "212", "229", "246"].includes(i)) && ids.has("161"),
      `feedback only for accepted goals (${[...ids].join(", ")})`);
const fa = fb.filter((f) => idOf(f.goal_id.uuid) === "161").map((f) => f.feedback.pointing_angle_error);
check(fa.length > 5 && fa[0] > 0.05 && fa[fa.length - 1] < 1 * Math.PI / 180,
      `A's pointing_angle_error from ${fa.length ? (fa[0] * 180 / Math.PI).toFixed(1) : "-"} to ${fa.length ? (fa[fa.length - 1] * 180 / Math.PI).toFixed(2) : "-"} deg in ${fa.length} messages`);

// status: the last array lists the accepted goals with their final status, never the refused ones.
const st = readAll("status.bin", "action_msgs/GoalStatusArray");
const last = st.length ? st[st.length - 1].status_list : [];
const lastById = new Map(last.map((s) => [idOf(s.goal_info.goal_id.uuid), s.status]));
check(!lastById.has("178") && !lastById.has("195"), "refused goals never in the status array");
let rightStatus = 0;
for (const [id, s] of Object.entries(expect.final_status)) if (lastById.get(id) === s) rightStatus++;
check(rightStatus === Object.keys(expect.final_status).length,
      `last status array: ${[...lastById].map(([i, s]) => `${i}:${s}`).join(" ")}`);
check(st.some((a) => a.status_list.some((s) => idOf(s.goal_info.goal_id.uuid) === "161" && s.status === 2)), "A was EXECUTING (2) on the way");
exitWithChecks();
