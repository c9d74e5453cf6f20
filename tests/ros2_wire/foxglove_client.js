// An independent Foxglove WebSocket client for the bridge's Foxglove test
// (tests/ros2_foxglove_test.cpp): npm's @foxglove/ws-protocol client (what
// Foxglove itself speaks) over npm's ws, and @foxglove/rosmsg2-serialization
// to decode each channel with the ros2msg schema the server advertised.
//
// usage: node foxglove_client.js URL MODE SECONDS OUT.json
//   check   subscribe to every channel, decode everything for SECONDS; also
//           try a client publish and a malformed request (both must be refused)
//   slow    subscribe to joint_states 64 times, then stop reading for SECONDS
//   flood   2000 subscribe requests, then a 200 kB frame (the server must cut us off),
//           and on a raw connection a frame announcing 2 GiB (refused at once)
// Writes what it saw to OUT.json; prints one line per check; exit 0 when all pass.
"use strict";
const fs = require("fs");
const net = require("net");
const crypto = require("crypto");
const WebSocket = require("ws");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const { parse } = require("@foxglove/rosmsg");

const [url, mode, secondsText, outFile] = process.argv.slice(2);
const seconds = Number(secondsText);
let failures = 0;
function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures++;
}
const t0 = Date.now();
const out = { channels: [], counts: {}, first_joint_state_ms: null, joint_states: [], statuses: [], closed: false };
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const readers = new Map();  // subscription id -> {topic, reader}
let nextSub = 1;

client.on("error", (e) => console.log(`client error: ${e && e.message ? e.message : e}`));
client.on("close", () => { out.closed = true; });
client.on("status", (s) => out.statuses.push(s));
client.on("advertise", (channels) => {
  for (const ch of channels) {
    out.channels.push({ id: ch.id, topic: ch.topic, encoding: ch.encoding, schemaName: ch.schemaName,
                        schemaEncoding: ch.schemaEncoding, schemaLength: ch.schema.length });
    const wanted = mode === "check" || (mode === "slow" && ch.topic.endsWith("/joint_states"));
    if (!wanted) continue;
    // slow: the most subscriptions the server allows, all to joint_states, so
    // that its queue for us fills within a second once we stop reading
    for (let k = 1; mode === "slow" && k < 64; k++) client.subscribe(ch.id);
    let reader = null;
    try {
      reader = new MessageReader(parse(ch.schema, { ros2: true }));
    } catch (e) {
      console.log(`schema of ${ch.topic} does not parse: ${e.message}`);
    }
    const id = client.subscribe(ch.id);
    readers.set(id, { topic: ch.topic, reader });
    out.counts[ch.topic] = 0;
  }
  if (mode === "slow") setTimeout(() => ws._socket.pause(), 200);  // a client that stops reading
  if (mode === "flood") {
    // A raw connection that announces a 2 GiB text frame and sends 1 kB of it.
    const u = new URL(url);
    const raw = net.connect(Number(u.port), u.hostname, () => {
      raw.write(`GET / HTTP/1.1\r\nHost: ${u.host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n` +
                `Sec-WebSocket-Key: ${crypto.randomBytes(16).toString("base64")}\r\nSec-WebSocket-Version: 13\r\n` +
                "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n");
    });
    let upgraded = false;
    raw.on("data", (d) => {
      if (upgraded || !d.toString().startsWith("HTTP/1.1 101")) return;
      upgraded = true;
      const hdr = Buffer.alloc(14);
      hdr[0] = 0x81; hdr[1] = 0x80 | 127;
      hdr.writeBigUInt64BE(2n ** 31n, 2);
      crypto.randomBytes(4).copy(hdr, 10);
      raw.write(hdr);
      raw.write(Buffer.alloc(1000, 0x78));
    });
    out.huge_frame_closed = false;
    raw.on("close", () => { out.huge_frame_closed = upgraded; });
    raw.on("error", () => {});
    for (let i = 0; i < 2000; i++) client.subscribe(channels[0].id);
    setTimeout(() => { try { ws.send("x".repeat(200000)); } catch (e) { /* closed */ } }, 300);
  }
  if (mode === "check") {
    setTimeout(() => {
      ws.send(JSON.stringify({ op: "advertise", channels: [{ id: 1, topic: "/head0/look_at", encoding: "cdr", schemaName: "geometry_msgs/msg/PointStamped" }] }));
      ws.send("{not json");
    }, 500);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const r = readers.get(subscriptionId);
  if (!r) return;
  out.counts[r.topic]++;
  if (!r.reader) return;
  let m;
  try {
    m = r.reader.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  } catch (e) {
    out.counts[`${r.topic} undecodable`] = (out.counts[`${r.topic} undecodable`] || 0) + 1;
    return;
  }
  if (r.topic.endsWith("/joint_states")) {
    if (out.first_joint_state_ms === null) out.first_joint_state_ms = Date.now() - t0;
    if (out.joint_states.length < 5000) {
      out.joint_states.push({ stamp_ns: (BigInt(m.header.stamp.sec) * 1000000000n + BigInt(m.header.stamp.nanosec)).toString(),
                              name: m.name, position: Array.from(m.position) });
    }
  } else if (r.topic === "/tf_static") {
    out.tf_static_children = m.transforms.map((t) => t.child_frame_id);
  } else if (r.topic.endsWith("/robot_description")) {
    out.robot_description_length = m.data.length;
  } else if (r.topic === "/diagnostics") {
    out.diagnostics_names = m.status.map((s) => s.name);
  }
});

setTimeout(() => {
  fs.writeFileSync(outFile, JSON.stringify(out));
  if (mode === "check") {
    check(out.channels.length >= 7 && out.channels.every((c) => c.encoding === "cdr" && c.schemaEncoding === "ros2msg" && c.schemaLength > 0),
          `${out.channels.length} channels advertised, each cdr with a ros2msg schema`);
    check(out.first_joint_state_ms !== null && out.first_joint_state_ms < 2000, `first joint state decoded ${out.first_joint_state_ms} ms after connecting (< 2000)`);
    check(Array.isArray(out.tf_static_children) && out.tf_static_children.length > 0, `tf_static (latched) decoded: ${out.tf_static_children}`);
    check(out.robot_description_length > 1000, `robot_description (latched): ${out.robot_description_length} characters`);
    const undecodable = Object.keys(out.counts).filter((k) => k.endsWith("undecodable"));
    check(undecodable.length === 0, `every message decodes with its advertised schema (${undecodable.join(", ") || "none failed"})`);
    check(out.statuses.filter((s) => s.level === 2).length >= 2, `client publish and malformed JSON refused: ${out.statuses.map((s) => s.message).join(" | ")}`);
  }
  if (mode === "flood") {
    check(out.closed, "the server closed a flooding client's connection");
    check(out.huge_frame_closed === true, "a frame announcing 2 GiB is refused: the connection closed at once");
  }
  console.log(`counts ${JSON.stringify(out.counts)}`);
  try { ws.terminate(); } catch (e) { /* gone */ }
  process.exit(failures === 0 ? 0 : 1);
}, seconds * 1000);
