// The independent reader of the monitor's MCAP test (tests/mcap_test.cpp):
// reads DIR/recording.mcap with npm's @mcap/core (the indexed reader through
// the summary, chunk and message indexes; the streaming reader over the whole
// file; zstd chunks decompressed by fzstd), decodes every message with the
// schema stored in the file (omgidl: @foxglove/omgidl-parser and
// @foxglove/omgidl-serialization; ros2msg: @foxglove/rosmsg and
// @foxglove/rosmsg2-serialization), and compares with what the C++ test read
// from the SQLite recording of the same run (expect.json).
//
// usage: node check.js full FILE.mcap EXPECT.json   (a finished recording)
//        node check.js cut  FILE.mcap EXPECT.json   (a recording cut by kill -9)
// In full mode the comparisons with SQLite are made for the keys EXPECT has
// (counts, health_rows, joint_states, cycles); min_chunks (default 2) is the
// fewest chunks expected: the writer's own edge cases use the same checks.
// Prints one line per check; exit status 0 when all pass, 1 otherwise.
"use strict";
const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const fzstd = require("fzstd");
const { crc32 } = require("@foxglove/crc");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader: IdlReader } = require("@foxglove/omgidl-serialization");
const { parse: parseMsg } = require("@foxglove/rosmsg");
const { MessageReader: Ros2Reader } = require("@foxglove/rosmsg2-serialization");
const { ros2jazzy } = require("@foxglove/rosmsg-msgs-common");

const [mode, file, expectPath] = process.argv.slice(2);
const expect = JSON.parse(fs.readFileSync(expectPath, "utf8"));
const bytes = new Uint8Array(fs.readFileSync(file));
let failures = 0;
function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures++;
}
const decompressHandlers = { zstd: (buf, size) => fzstd.decompress(buf, new Uint8Array(Number(size))) };

// A decoder per schema, from the schema's own text.
function decoderOf(schema) {
  if (schema.encoding === "omgidl") {
    const r = new IdlReader(schema.name, parseIDL(new TextDecoder().decode(schema.data)));
    return (data) => r.readMessage(data);
  }
  if (schema.encoding === "ros2msg") {
    const r = new Ros2Reader(parseMsg(new TextDecoder().decode(schema.data), { ros2: true }));
    return (data) => r.readMessage(data);
  }
  throw new Error(`schema ${schema.id} ${schema.name}: unexpected encoding '${schema.encoding}'`);
}

const stampNs = (t) => BigInt(t.sec) * 1000000000n + BigInt(t.nanosec);
const same = (a, b) => a.length === b.length && a.every((v, i) => v === b[i]);

// Reads every record of bytes with the streaming reader; returns what it saw.
function stream(data) {
  const r = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  r.append(data);
  const out = { schemas: new Map(), channels: new Map(), messages: [], chunks: 0, error: null, done: false };
  try {
    for (let rec; (rec = r.nextRecord()); ) {
      if (rec.type === "Schema") out.schemas.set(rec.id, rec);
      else if (rec.type === "Channel") out.channels.set(rec.id, rec);
      else if (rec.type === "Message") out.messages.push(rec);
      else if (rec.type === "MessageIndex") out.chunks += 0;  // counted through the chunks' messages
    }
  } catch (e) {
    out.error = e.message;
  }
  out.done = r.done();
  out.remaining = r.bytesRemaining();
  return out;
}

// A ros2msg schema of a mirror against ROS's own definition (rosmsg-msgs-common, Jazzy).
function checkRosSchema(schema) {
  const ours = parseMsg(new TextDecoder().decode(schema.data), { ros2: true });
  const def = ros2jazzy[schema.name.replace("/msg/", "/")];
  if (!def) return check(false, `ros2msg schema ${schema.name}: not a ROS message (@foxglove/rosmsg-msgs-common)`);
  const theirs = def.definitions.filter((f) => !f.isConstant).map((f) => `${f.type}${f.isArray ? "[]" : ""} ${f.name}`);
  const root = ours[0].definitions.filter((f) => !f.isConstant).map((f) => `${f.type}${f.isArray ? "[]" : ""} ${f.name}`);
  check(same(root, theirs), `ros2msg schema ${schema.name}: fields ${root.join(", ")} are ROS's own (${theirs.join(", ")})`);
}

async function full() {
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
  };
  let reader;
  try {
    reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  } catch (e) {
    check(false, `McapIndexedReader opens the file: ${e.message}`);
    return;
  }
  check(true, `McapIndexedReader opens the file (footer, summary CRC, ${reader.chunkIndexes.length} chunk indexes)`);
  const st = reader.statistics;
  check(st !== undefined, "a Statistics record in the summary");
  if (!st) return;
  const minChunks = expect.min_chunks ?? 2;
  check(reader.chunkIndexes.length >= minChunks && st.chunkCount === reader.chunkIndexes.length,
        `statistics chunk_count ${st.chunkCount} = chunk indexes ${reader.chunkIndexes.length} (>= ${minChunks})`);
  check(reader.chunkIndexes.every((c) => c.compression === "zstd"), "every chunk zstd-compressed");
  check(st.schemaCount === reader.schemasById.size && st.channelCount === reader.channelsById.size,
        `statistics: ${st.schemaCount} schemas, ${st.channelCount} channels, as in the summary`);
  // The data section CRC (DataEnd), computed here over the bytes before the DataEnd record.
  const dataCrc = crc32(bytes.subarray(0, Number(reader.dataEndOffset)));
  check(reader.dataSectionCrc !== undefined && reader.dataSectionCrc === dataCrc,
        `data section CRC ${reader.dataSectionCrc} = ${dataCrc} computed over ${reader.dataEndOffset} bytes`);
  // Every chunk index points at a chunk record of its length, followed by its message indexes.
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  let badChunkIndex = 0;
  for (const ci of reader.chunkIndexes) {
    const at = Number(ci.chunkStartOffset);
    if (bytes[at] !== 0x06 || view.getBigUint64(at + 1, true) + 9n !== ci.chunkLength) badChunkIndex++;
    for (const [id, off] of ci.messageIndexOffsets) {
      if (bytes[Number(off)] !== 0x07 || view.getUint16(Number(off) + 9, true) !== id) badChunkIndex++;
    }
  }
  check(badChunkIndex === 0, `every chunk index points at its chunk and its message indexes (${badChunkIndex} wrong)`);

  // Channels: each with its schema, cdr.
  const decoders = new Map();
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    const ok = ch.schemaId !== 0 && schema !== undefined && schema.data.length > 0 && ch.messageEncoding === "cdr";
    check(ok, `channel ${id} ${ch.topic}: schema ${ch.schemaId} ${schema ? `${schema.name} (${schema.encoding})` : "MISSING"}, ${ch.messageEncoding}`);
    if (ok) decoders.set(id, decoderOf(schema));
    if (schema && schema.encoding === "ros2msg") checkRosSchema(schema);
  }
  const topicId = new Map([...reader.channelsById].map(([id, ch]) => [ch.topic, id]));

  // Every message through the indexes (CRCs validated), decoded with its schema.
  const counts = new Map();
  let total = 0, decodeErrors = 0, minT = null, maxT = null;
  const decoded = new Map([...reader.channelsById.keys()].map((id) => [id, []]));
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    total++;
    counts.set(m.channelId, (counts.get(m.channelId) ?? 0) + 1);
    if (minT === null || m.logTime < minT) minT = m.logTime;
    if (maxT === null || m.logTime > maxT) maxT = m.logTime;
    try {
      decoded.get(m.channelId).push(decoders.get(m.channelId)(m.data));
    } catch (e) {
      if (decodeErrors++ < 3) console.log(`     decode ${reader.channelsById.get(m.channelId).topic}: ${e.message}`);
    }
  }
  check(total === Number(st.messageCount), `statistics message_count ${st.messageCount} = messages read ${total}`);
  check((minT ?? 0n) === st.messageStartTime && (maxT ?? 0n) === st.messageEndTime,
        "statistics message start and end times = the messages' log times (0 without messages)");
  let badCounts = 0;
  for (const [id] of reader.channelsById) {
    if (BigInt(counts.get(id) ?? 0) !== (st.channelMessageCounts.get(id) ?? -1n)) badCounts++;
  }
  check(badCounts === 0, `statistics channel_message_counts = the messages read per channel (${badCounts} differ)`);
  check(decodeErrors === 0, `every message decodes with its channel's schema (${decodeErrors} do not)`);

  // The streaming reader over the whole file: the same messages.
  const s = stream(bytes);
  check(s.error === null && s.done, `McapStreamReader reads the whole file to its footer${s.error ? ": " + s.error : ""}`);
  check(s.messages.length === total, `streaming read: ${s.messages.length} messages = indexed read ${total}`);

  // Against the SQLite recording of the same run.
  for (const [topic, rows] of Object.entries(expect.counts ?? {})) {
    const id = topicId.get(topic);
    const n = id === undefined ? -1 : counts.get(id) ?? 0;
    const nonzero = (expect.nonzero ?? []).includes(topic);
    check(n === rows && (rows > 0 || !nonzero), `${topic}: ${n} messages = ${rows} ${expect.reference ?? "SQLite rows"}${nonzero ? " (> 0)" : ""}`);
  }
  if (expect.health_rows === undefined) return;
  const health = decoded.get(topicId.get("gaze/health")) ?? [];
  const withTopics = health.filter((h) => h.n_topics > 0);
  const healthRows = health.reduce((a, h) => a + Math.min(h.n_topics, 8), 0);
  check(withTopics.length === expect.health_snapshots && healthRows === expect.health_rows,
        `gaze/health: ${withTopics.length} samples with topics, ${healthRows} topic rows = SQLite ${expect.health_snapshots} snapshots, ${expect.health_rows} rows`);

  // Joint states: the ROS mirror and our own type, against the SQLite rows (stamp -> positions).
  const byStamp = new Map(expect.joint_states.map((r) => [BigInt(r.stamp_ns), r]));
  const ros = decoded.get(topicId.get(expect.ros_topic)) ?? [];
  let rosExact = 0, rosNames = 0;
  for (const m of ros) {
    const r = byStamp.get(stampNs(m.header.stamp));
    if (r && same(Array.from(m.position), r.position) && same(Array.from(m.velocity), r.velocity) && m.effort.length === 0) rosExact++;
    if (same(m.name, expect.joint_names)) rosNames++;
  }
  check(ros.length > 0 && rosExact === ros.length,
        `${expect.ros_topic} (sensor_msgs/msg/JointState): ${rosExact} of ${ros.length} equal to a SQLite joint_states row (stamp, positions, velocities)`);
  check(rosNames === ros.length, `${expect.ros_topic}: names = the URDF joints ${expect.joint_names.join(",")}`);
  const ours = decoded.get(topicId.get("gaze/joint_state")) ?? [];
  let oursExact = 0;
  for (const m of ours) {
    const r = byStamp.get(BigInt(m.stamp_ns));
    const n = m.n_joints;
    if (r && same(Array.from(m.position_rad).slice(0, n), r.position)) oursExact++;
  }
  check(ours.length > 0 && oursExact === ours.length,
        `gaze/joint_state (omgidl gaze_msgs::JointState): ${oursExact} of ${ours.length} equal to a SQLite row`);
  if (expect.robot_description_topic) {
    const rd = decoded.get(topicId.get(expect.robot_description_topic)) ?? [];
    const urdf = fs.readFileSync(expect.urdf_path, "utf8");
    check(rd.length === 1 && rd[0].data === urdf,
          `${expect.robot_description_topic} (std_msgs/msg/String): ${rd.length} message, equal to the URDF file (${urdf.length} characters)`);
  }
  const cycles = decoded.get(topicId.get("gaze/controller_status")) ?? [];
  const cycleSet = new Set(expect.cycles.map((c) => `${c[0]}:${c[1]}`));
  const cyclesMatched = cycles.filter((c) => cycleSet.has(`${c.controller_id}:${c.cycle}`)).length;
  check(cycles.length > 0 && cyclesMatched === cycles.length,
        `gaze/controller_status (omgidl): ${cyclesMatched} of ${cycles.length} (controller_id, cycle) in the SQLite cycles`);
}

function cut() {
  const s = stream(bytes);
  check(s.error === null, `McapStreamReader reads the cut file without an error${s.error ? ": " + s.error : ""}`);
  check(!s.done, "the cut file has no footer (as expected after kill -9)");
  const chunkBound = expect.chunk_bytes + 65536;
  check(s.remaining < chunkBound, `unread tail ${s.remaining} bytes: at most the open chunk (< ${chunkBound})`);
  const jsId = [...s.channels.values()].find((c) => c.topic === "gaze/joint_state")?.id;
  const everyWithSchema = [...s.channels.values()].every((c) => s.schemas.has(c.schemaId));
  check(s.channels.size >= 10 && everyWithSchema, `${s.channels.size} channels, each with its schema, before the cut`);
  const js = s.messages.filter((m) => m.channelId === jsId);
  check(js.length > 0, `gaze/joint_state: ${js.length} messages in the complete chunks`);
  if (js.length === 0) return;
  const decode = decoderOf(s.schemas.get(s.channels.get(jsId).schemaId));
  const stamps = js.map((m) => BigInt(decode(m.data).stamp_ns));
  const sql = expect.joint_state_stamps.map((x) => BigInt(x));
  const common = Math.min(stamps.length, sql.length);
  let agree = 0;
  for (let i = 0; i < common; ++i) if (stamps[i] === sql[i]) agree++;
  check(common > 0 && agree === common, `the first ${common} joint states agree with SQLite's (${agree})`);
  const last = js.reduce((a, m) => (m.logTime > a ? m.logTime : a), 0n);
  const lostS = Number(BigInt(expect.kill_time_ns) - last) * 1e-9;
  const lost = Math.round(lostS * expect.joint_state_hz);
  const bound = expect.chunk_s + expect.slack_s;
  check(lostS >= 0 && lostS <= bound,
        `lost before the kill: ${lostS.toFixed(3)} s of joint states (~${lost} messages at ${expect.joint_state_hz} Hz) <= one chunk interval ${expect.chunk_s} s + ${expect.slack_s} s`);
  console.log(JSON.stringify({ messages: s.messages.length, joint_states: js.length, lost_s: lostS, lost_joint_states: lost }));
}

(async () => {
  if (mode === "full") await full();
  else if (mode === "cut") cut();
  else throw new Error(`unknown mode ${mode}`);
  console.log(failures === 0 ? "all checks passed" : `${failures} checks failed`);
  process.exit(failures === 0 ? 0 : 1);
})().catch((e) => {
  console.log(`FAIL ${e.stack}`);
  process.exit(1);
});
