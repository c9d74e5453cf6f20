// What the bridge's independent decoders share (decode.js, decode_system.js,
// decode_action.js): the checks' reporting, ROS 2 message definitions as the
// concatenated .msg text rosbag2 and MCAP's ros2msg schemas carry (the root,
// then "MSG: pkg/Type" sections), and the payload files the C++ tests write.
"use strict";
const fs = require("fs");
const path = require("path");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const { parse, stringify } = require("@foxglove/rosmsg");
const { ros2jazzy } = require("@foxglove/rosmsg-msgs-common");

let failures = 0;
function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures++;
}
const exitWithChecks = () => process.exit(failures === 0 ? 0 : 1);

const BUILTIN = new Set(["bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
                         "uint64", "float32", "float64", "string", "wstring", "time", "duration"]);
function usedTypes(text) {
  const out = [];
  for (const line of text.split("\n")) {
    const m = line.trim().match(/^([A-Za-z0-9_]+\/[A-Za-z0-9_]+)(\[\d*\])?\s+[A-Za-z0-9_]+\s*$/);
    if (m && !BUILTIN.has(m[1])) out.push(m[1]);
  }
  return out;
}
// The parsed definition of `root` and every type it uses: from `custom`
// (name -> .msg text) first, else ROS 2 Jazzy's in @foxglove/rosmsg-msgs-common.
function definitionsOf(root, custom = {}) {
  const textOf = (name) => {
    if (custom[name]) return custom[name];
    const d = ros2jazzy[name];
    if (!d) throw new Error(`no definition of ${name}`);
    return stringify([d]);
  };
  const seen = new Set([root]);
  const order = [];
  const pending = usedTypes(textOf(root));
  while (pending.length) {
    const t = pending.shift();
    if (seen.has(t)) continue;
    seen.add(t);
    order.push(t);
    pending.push(...usedTypes(textOf(t)));
  }
  const sep = "\n" + "=".repeat(80) + "\n";
  return parse(textOf(root) + order.map((t) => `${sep}MSG: ${t}\n${textOf(t)}`).join(""), { ros2: true });
}

const encapsulation = (buf) => buf.readUInt16BE(0);  // 0x0001: CDR_LE (XCDR1, as ROS 2 writes)

// DIR/FILE: [u32 LE length][payload]... decoded as `type`, each checked CDR_LE.
function readAll(dir, file, type, custom = {}) {
  const reader = new MessageReader(definitionsOf(type, custom));
  const buf = fs.readFileSync(path.join(dir, file));
  const out = [];
  let badEnc = 0;
  for (let off = 0; off + 4 <= buf.length;) {
    const n = buf.readUInt32LE(off);
    const p = buf.subarray(off + 4, off + 4 + n);
    if (encapsulation(p) !== 0x0001) badEnc++;
    out.push(reader.readMessage(p));
    off += 4 + n;
  }
  check(badEnc === 0, `${file}: ${out.length} samples, every one CDR_LE (${badEnc} not)`);
  return out;
}

module.exports = { check, exitWithChecks, definitionsOf, encapsulation, readAll };
