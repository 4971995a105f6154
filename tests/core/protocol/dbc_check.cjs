// SPDX-License-Identifier: BSD-3-Clause
// Decodes the frames printed by sqpose_protocol_dbc_vectors with an independent DBC
// decoder (npm candied, installed by scripts/setup into .cache/node) reading
// docs/sqpose.dbc, and compares every signal with our codec's value. Also checks that the
// DBC and our codec name the same signals. Exit 0: all match; 1: a mismatch; 77: skipped
// (candied not installed).
//
//   node dbc_check.cjs DBC_FILE CANDIED_DIR < vectors.jsonl
'use strict';
const fs = require('fs');
const path = require('path');
const [dbcPath, candiedArg] = process.argv.slice(2);
const candiedDir = path.resolve(candiedArg || '');
let candied;
try {
  candied = require(candiedDir);
} catch (e) {
  console.log(`SKIPPED: the npm package candied is not installed in ${candiedDir} (run scripts/setup)`);
  process.exit(77);
}
const dbc = new candied.Dbc();
const db = dbc.load(fs.readFileSync(dbcPath, 'utf8'));
const can = new candied.Can();
can.database = db;
const lines = fs.readFileSync(0, 'utf8').split('\n').filter((l) => l.trim());
let frames = 0, signals = 0, bad = 0;
const seen = new Set();
for (const line of lines) {
  const v = JSON.parse(line);
  const msg = can.decode(can.createFrame(v.id, v.data));
  if (!msg) { console.log(`FAIL: id 0x${v.id.toString(16)} is not in the DBC`); bad++; continue; }
  frames++;
  seen.add(msg.name);
  const theirs = msg.boundSignals;
  const ours = Object.keys(v.signals);
  for (const name of theirs.keys()) {
    if (!(name in v.signals)) { console.log(`FAIL: ${name} is in the DBC but not in our codec`); bad++; }
  }
  for (const name of ours) {
    const b = theirs.get(name);
    if (!b) { console.log(`FAIL: ${name} is in our codec but not in the DBC`); bad++; continue; }
    const want = v.signals[name];
    const got = b.value;
    if (!(Math.abs(got - want) <= 1e-6 * Math.max(1, Math.abs(want)))) {
      console.log(`FAIL: 0x${v.id.toString(16)} [${v.data.join(' ')}] ${name}: DBC ${got}, codec ${want}`);
      bad++;
    }
    signals++;
  }
}
const expected = ['AC_PoseRequest', 'AC_Alive', 'PM_Status', 'PM_ObjPosition', 'PM_ObjOrientation',
                  'PM_ObjSize', 'PM_ObjShapeQuality'];
for (const m of expected) if (!seen.has(m)) { console.log(`FAIL: no frame of ${m} checked`); bad++; }
if (db.messages.size !== expected.length) {
  console.log(`FAIL: the DBC has ${db.messages.size} messages, the codec ${expected.length}`); bad++;
}
console.log(`${frames} frames, ${signals} signals compared with candied ${require(candiedDir + '/package.json').version}: ${bad} mismatches`);
process.exit(bad ? 1 : 0);
