// SPDX-License-Identifier: BSD-3-Clause
// Judges what the daemon put on vcan0 in a system-test guest (candump -L, recorded by the
// guest, split out by run-vm.sh), independently of the project's codec: every frame is
// decoded with docs/sqpose.dbc by the npm decoder candied, and checked byte by byte here
// (CRC-8/SAE-J1850 over id low, id high, bytes 1..7; each PM identifier's alive counter
// +1 mod 16). A result counts only as the protocol says: the four data frames with tag T,
// then PM_Status RESULT_READY with ResultTag T. Its centre must be within 20 mm of the
// nearest object of the rendered scene (truth.txt, camera frame) and ObjectsSeen must be
// the scene's object count.
//   daemon_can:    LOCATE 7 answered: ack ACCEPTED, a committed result matching the truth.
//   daemon_kinect: the same, then TRACK 8: at least two commits before the e-stop marker
//                  (0x7FF), a PM_Status with RequestState ESTOP and FaultEstop after it,
//                  and no data frame or commit after that status.
//   node check_daemon.cjs MODE OUT DBC CANDIED_DIR
'use strict';
const fs = require('fs');
const path = require('path');
const [mode, out, dbcPath, candiedArg] = process.argv.slice(2);
const fail = (m) => { console.log(`FAIL: ${m}`); process.exitCode = 1; };
let candied;
try {
  candied = require(path.resolve(candiedArg || ''));
} catch (e) {
  console.log(`FAIL: the npm package candied is not in ${candiedArg} (run scripts/setup)`);
  process.exit(1);
}
const logPath = path.join(out, 'files', `${mode}.candump`);
if (!fs.existsSync(logPath)) { console.log(`FAIL: no CAN log ${logPath} from the guest`); process.exit(1); }
const truthPath = path.join(out, '..', 'scene', 'truth.txt');
const truth = fs.readFileSync(truthPath, 'utf8').trim().split('\n').map((l) => l.trim().split(/\s+/).map(Number));

const db = new candied.Dbc().load(fs.readFileSync(dbcPath, 'utf8'));
const can = new candied.Can();
can.database = db;

// CRC-8/SAE-J1850: poly 0x1D, init 0xFF, xorout 0xFF, not reflected.
function crc8(bytes) {
  let c = 0xff;
  for (const b of bytes) {
    c ^= b;
    for (let i = 0; i < 8; i++) c = c & 0x80 ? ((c << 1) ^ 0x1d) & 0xff : (c << 1) & 0xff;
  }
  return c ^ 0xff;
}

const frames = [];
const lastCounter = new Map();
let badCrc = 0, badCounter = 0;
for (const line of fs.readFileSync(logPath, 'utf8').split('\n')) {
  const m = line.match(/^\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]{3})#([0-9A-Fa-f]*)\s*$/);
  if (!m) continue;
  const id = parseInt(m[2], 16);
  const data = (m[3].match(/../g) || []).map((h) => parseInt(h, 16));
  const f = { t: Number(m[1]), id, data };
  frames.push(f);
  if (id < 0x680 || id > 0x68f) continue;
  if (data.length !== 8) { fail(`0x${m[2]} with ${data.length} bytes`); continue; }
  if (crc8([id & 0xff, id >> 8, ...data.slice(1)]) !== data[0]) badCrc++;
  if (id >= 0x688) {  // PM frames: one counter per identifier, every frame +1
    const c = data[1] & 0x0f;
    if (lastCounter.has(id) && c !== ((lastCounter.get(id) + 1) & 0x0f)) badCounter++;
    lastCounter.set(id, c);
  }
  const msg = can.decode(can.createFrame(id, data));
  if (!msg) { fail(`0x${m[2]} is not in the DBC`); continue; }
  f.name = msg.name;
  f.s = {};
  for (const [k, v] of msg.boundSignals) f.s[k.replace(`${msg.name}_`, '')] = v.value;
}
const pm = frames.filter((f) => f.id >= 0x688 && f.id <= 0x68c);
console.log(`${frames.length} frames on the bus, ${pm.length} from the daemon; CRC errors ${badCrc}, counter errors ${badCounter}`);
if (badCrc) fail(`${badCrc} frames with a wrong CRC`);
if (badCounter) fail(`${badCounter} PM frames whose alive counter did not advance by 1`);
if (!pm.length) { fail('the daemon sent nothing'); process.exit(1); }

const RS = { accepted: 1, result_ready: 5, estop: 10 };
const dataNames = ['PM_ObjPosition', 'PM_ObjOrientation', 'PM_ObjSize', 'PM_ObjShapeQuality'];
// Results as an arm controller takes them: the latest data frame of each kind with the
// commit's tag, all after the previous commit.
function commitsOf(requestId) {
  const out = [];
  let parts = {};
  for (const f of frames) {
    if (dataNames.includes(f.name)) parts[f.name] = f;
    if (f.name === 'PM_Status' && f.s.ResultTag !== 0) {
      const tag = f.s.ResultTag;
      const complete = dataNames.every((n) => parts[n] && parts[n].s.Tag === tag);
      if (f.s.RequestState === RS.result_ready && f.s.RequestId === requestId) {
        if (!complete) fail(`commit of tag ${tag} without its four data frames`);
        else out.push({ commit: f, pos: parts.PM_ObjPosition.s, size: parts.PM_ObjSize.s, shape: parts.PM_ObjShapeQuality.s });
      }
      parts = {};
    }
  }
  return out;
}

function checkRequest(id) {
  const ack = frames.find((f) => f.name === 'PM_Status' && f.s.RequestId === id);
  if (!ack) { fail(`request ${id}: no PM_Status echoed it`); return []; }
  if (ack.s.RequestState !== RS.accepted) fail(`request ${id}: ack state ${ack.s.RequestState}, not ACCEPTED (1)`);
  const cs = commitsOf(id);
  if (!cs.length) { fail(`request ${id}: no committed result`); return cs; }
  const nearest = truth.reduce((b, o) => (Math.hypot(o[0], o[1], o[2]) < Math.hypot(b[0], b[1], b[2]) ? o : b));
  for (const c of cs) {
    const p = [c.pos.X / 1000, c.pos.Y / 1000, c.pos.Z / 1000];
    const err = Math.hypot(p[0] - nearest[0], p[1] - nearest[1], p[2] - nearest[2]);
    console.log(`request ${id} tag ${c.commit.s.ResultTag}: centre (${c.pos.X.toFixed(1)}, ${c.pos.Y.toFixed(1)}, ` +
      `${c.pos.Z.toFixed(1)}) mm, truth (${(nearest[0] * 1000).toFixed(1)}, ${(nearest[1] * 1000).toFixed(1)}, ` +
      `${(nearest[2] * 1000).toFixed(1)}) mm: ${(err * 1000).toFixed(1)} mm off; semi-axes ${c.size.A1.toFixed(1)} ` +
      `${c.size.A2.toFixed(1)} ${c.size.A3.toFixed(1)} mm; ${c.shape.ObjectsSeen} objects seen; confidence ` +
      `${c.commit.s.Confidence} %; module state ${c.commit.s.ModuleState}`);
    if (!(err < 0.02)) fail(`request ${id}: the centre is ${(err * 1000).toFixed(1)} mm from the nearest object`);
    if (c.shape.ObjectsSeen !== truth.length) fail(`request ${id}: ${c.shape.ObjectsSeen} objects seen, the scene has ${truth.length}`);
  }
  return cs;
}

checkRequest(7);
if (mode === 'daemon_kinect') {
  const marker = frames.findIndex((f) => f.id === 0x7ff);
  if (marker < 0) { fail('no e-stop marker (0x7FF) on the bus'); process.exit(1); }
  const before = checkRequest(8).filter((c) => frames.indexOf(c.commit) < marker);
  if (before.length < 2) fail(`TRACK 8: ${before.length} commits before the e-stop, expected at least 2`);
  const estop = frames.findIndex((f, i) => i > marker && f.name === 'PM_Status' && f.s.RequestState === RS.estop &&
    f.s.RequestId === 8 && f.s.FaultEstop === 1);
  if (estop < 0) {
    fail('no PM_Status with RequestState ESTOP, request 8 and FaultEstop after the e-stop');
  } else {
    const late = frames.slice(estop + 1).filter((f) => dataNames.includes(f.name) ||
      (f.name === 'PM_Status' && f.s.ResultTag !== 0));
    const between = frames.slice(marker, estop).filter((f) => dataNames.includes(f.name)).length;
    console.log(`e-stop: ${between} data frames between the marker and the ESTOP status, ${late.length} after it; ` +
      `${frames.length - estop - 1} frames after it in all`);
    if (late.length) fail(`${late.length} result frames after the ESTOP status`);
    const after = frames.slice(estop + 1).filter((f) => f.name === 'PM_Status');
    if (!after.length) fail('no status frames after the e-stop: the daemon stopped talking');
    if (after.some((f) => f.s.FaultEstop !== 1)) fail('a status after the e-stop without FaultEstop');
  }
}
if (!process.exitCode) console.log(`${mode}: the daemon's answers decode with the DBC and match the scene`);
