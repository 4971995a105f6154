#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""Writes the seed corpora of the fuzz targets (tests/fuzz/corpus/NAME/*), small inputs
made here from the formats' rules, never copied from captures. Deterministic: running it
again rewrites the same bytes. Usage: tests/fuzz/make_corpus.py [OUT_DIR]"""
import os
import struct
import sys
import zlib

OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def put(target, name, data):
    d = os.path.join(OUT, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def lzf_literal(data):
    """LZF without back-references: runs of up to 32 literal bytes (a valid LZF stream)."""
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i:i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


# ---- PCD ----
HDR = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
put("pcd", "ascii_xyz.pcd", HDR + "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\n"
    "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n0.1 0.2 1.5\nnan nan nan\n-0.25 1e-3 2\n")
put("pcd", "ascii_label_rgb.pcd", HDR + "FIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F F U\n"
    "COUNT 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3 4.2e-38 7\n4 5 6 0 1\n")
pts = [(0.1 * i, -0.05 * i, 1.0 + 0.01 * i) for i in range(12)]
pts[5] = (float("nan"),) * 3
binary = b"".join(struct.pack("<fff", *p) for p in pts)
put("pcd", "binary_organised_4x3.pcd", (HDR + "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\n"
    "HEIGHT 3\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 12\nDATA binary\n").encode() + binary)
put("pcd", "binary_f8_i2label.pcd", (HDR + "FIELDS x y z label\nSIZE 8 8 8 2\nTYPE F F F I\nCOUNT 1 1 1 1\n"
    "WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n").encode() +
    struct.pack("<dddh", 1.0, 2.0, 3.0, -1) + struct.pack("<dddh", 1e40, -0.0, 5.0, 3))
cols = b"".join(struct.pack("<f", p[a]) for a in range(3) for p in pts)
put("pcd", "compressed_4x3.pcd", (HDR + "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\n"
    "HEIGHT 3\nPOINTS 12\nDATA binary_compressed\n").encode() +
    struct.pack("<II", len(lzf_literal(cols)), len(cols)) + lzf_literal(cols))
put("pcd", "v06_no_width.pcd", "VERSION .6\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 1 1\n")

# ---- PLY ----
put("ply", "ascii.ply", "ply\nformat ascii 1.0\ncomment made by make_corpus.py\nelement vertex 3\n"
    "property float x\nproperty float y\nproperty float z\nproperty uchar red\nend_header\n"
    "0 0 1 255\n0.5 -0.5 1.2 0\nnan 1 2 7\n")
put("ply", "ascii_faces_first.ply", "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
    "element vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
    "3 0 1 1\n1 2 3\n4 5 6\n")
le = b"".join(struct.pack("<fffB", *p, 9) for p in pts[:4])
put("ply", "binary_le.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
    b"property float y\nproperty float z\nproperty uint8 alpha\nend_header\n" + le)
be = b"".join(struct.pack(">hih", 1, 2, 3) for _ in range(2))
put("ply", "binary_be_ints.ply", b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty short x\n"
    b"property int y\nproperty short z\nend_header\n" + be)
put("ply", "binary_list_before.ply", b"ply\nformat binary_little_endian 1.0\nelement tri 1\n"
    b"property list uchar ushort idx\nelement vertex 1\nproperty float x\nproperty float y\n"
    b"property float z\nend_header\n" + bytes([2]) + struct.pack("<HH", 0, 1) + struct.pack("<fff", 1, 2, 3))


# ---- depth images (byte 0: 0 = PNG, 1 = PGM, 2 = PCD) ----
def png16(w, h, pixel):
    raw = b"".join(b"\x00" + b"".join(struct.pack(">H", pixel(u, v)) for u in range(w)) for v in range(h))

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


# 640x480 (what the replay source takes): a table at 1.2 m with a box at 0.9 m, 0 = no reading.
def scene_mm(u, v):
    if 250 <= u < 330 and 200 <= v < 260:
        return 900
    if u < 8:
        return 0
    return 1200 + v // 4


put("depth_image", "png_640x480_mm", b"\x00" + png16(640, 480, scene_mm))
put("depth_image", "png_4x3", b"\x00" + png16(4, 3, lambda u, v: 1000 + 10 * u + v))
le_vals = [600 + 3 * i for i in range(12)]
put("depth_image", "pgm_le_4x3", b"\x01" + b"P5\n# fakenect\n4 3\n65535\n" + b"".join(struct.pack("<H", x) for x in le_vals))
put("depth_image", "pgm_be_4x3", b"\x01" + b"P5 4 3 4095\n" + b"".join(struct.pack(">H", 3000 + x) for x in le_vals))
put("depth_image", "pcd_organised_4x3", b"\x02" + (HDR + "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
    "WIDTH 4\nHEIGHT 3\nPOINTS 12\nDATA binary\n").encode() + binary)


# ---- CAN codec: [base selector] then frames (id, id>>8, dlc, data[8], gap | 0x80 = fix CRC) ----
def frame(offset, data, gap=0x81, dlc=8):
    return bytes([offset & 0xFF, 0, dlc]) + bytes(data) + bytes([gap])


def with_counter(d, counter, tag=0):
    d = list(d)
    d[1] = (counter & 0x0F) | ((tag & 0x0F) << 4)
    return d


BASE = bytes([(0x680 - 0x10) // 0x10])  # the default base id 0x680
req = frame(0x0, with_counter([0, 0, 1, 1, 0, 0x00, 0, 0], 0))         # LOCATE, id 1
alive = frame(0x1, with_counter([0, 0, 1, 1, 0, 0, 0, 0], 0))
status_ack = frame(0x8, with_counter([0, 0, 1, 1, 0x01, 0, 0, 0], 0))
pos = frame(0x9, with_counter([0, 0] + list(struct.pack("<hhh", 400, -200, 3600)), 1, 1), gap=0x82)
ori = frame(0xA, with_counter([0, 0] + list(struct.pack("<hhh", 0, 9000, -4500)), 1, 1))
size = frame(0xB, with_counter([0, 0] + list(struct.pack("<HHH", 300, 300, 600)), 1, 1))
shape = frame(0xC, with_counter([0, 0, 50, 100, 12, 3] + list(struct.pack("<H", 1500)), 1, 1))
commit = frame(0x8, with_counter([0, 0, 1, 5, 0x01, 180, 0, 9], 2, 1))
put("can_codec", "request_alive", BASE + req + alive + alive)
put("can_codec", "result_commit", BASE + status_ack + pos + ori + size + shape + commit)
put("can_codec", "late_commit", BASE + pos + ori + size + shape + frame(0x8, with_counter([0, 0, 1, 5, 1, 0, 0, 0], 1, 1), gap=0xBF))
put("can_codec", "garbage", BASE + frame(0x3, [1] * 8, gap=0x01) + frame(0x9, [0] * 8, dlc=9) + bytes(range(40)))


# ---- Kinect: byte 0 even = control reply + raw packets, odd = scripted stream ----
def rb_reply(cmd, tag, payload):
    return b"RB" + struct.pack("<HHH", len(payload) // 2, cmd, tag) + payload


payload = bytearray(322)
payload[94:110] = struct.pack("<ffff", 7.5, 2.3, 120.0, 0.1042)
reply = rb_reply(0x04, 0x1234, bytes(payload))


def packet(flag, seq, ts, data):
    return b"RB\x00" + bytes([flag, 0, seq, 0, 0]) + struct.pack("<I", ts) + data


def raw(p):
    return struct.pack("<H", len(p)) + p


pk = [packet(0x71, 0, 100, bytes(range(256)) * 6 + bytes(212)),
      packet(0x72, 1, 100, bytes(1748)), packet(0x72, 3, 100, bytes(100)), b"",
      packet(0x75, 4, 200, bytes(1132)), packet(0x81, 5, 0, b"video")]
put("kinect", "reply_and_packets", bytes([0, len(reply) // 2]) + reply + struct.pack("<HH", 0x1234, 200) +
    b"".join(raw(p) for p in pk))
put("kinect", "stream_clean", bytes([1, 0, 250]) + bytes(31))
put("kinect", "stream_lossy", bytes([1, 2, 0]) + bytes([0x01, 0x02, 0x13, 0x04, 0x05, 0x06, 0x07, 0x08, 0x19, 0x0A]) * 3)

# ---- V4L2 camera: answers in the order the camera asks (see v4l2_camera_fuzz.cpp) ----
start = bytes([0,      # YUYV
               0x10,   # open succeeds
               0x00,   # QUERYCAP
               0x00, 32, 24,  # S_FMT: 64x48
               0x00,   # REQBUFS
               0x00, 0x00, 0x00, 0x00,  # QUERYBUF x4
               0x00, 0x00, 0x00, 0x00,  # QBUF x4
               0x00])  # STREAMON
frame_ok = bytes([10, 0x80, 0x00, 1])  # next_frame: poll POLLIN, DQBUF ok, index 1
put("v4l2_camera", "stream", start + frame_ok + bytes([170]) + bytes([0x00]) + frame_ok)
put("v4l2_camera", "unplug", start + bytes([10, 0x40]) + bytes([10, 0x10, 0x00]) + bytes([200]))
put("v4l2_camera", "odd_driver", bytes([1, 0x10, 0xC0, 0xFF, 0xFF, 0xFF, 0xFF, 0x0F, 0, 0, 0, 0x0C, 5, 5]) +
    struct.pack("<II", 0x80000000, 64) + bytes([0x80, 3]) + bytes(8))

# ---- config ----
conf_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "firmware_app", "sqposed.conf")
with open(conf_path, "rb") as f:
    put("config", "sqposed.conf", f.read())
put("config", "manual.conf", "[can]\ninterface = vcan0\nbase_id = 0x120\n[depth]\nsource = replay\n"
    "replay_dir = /tmp/rec\n[intrinsics]\nsource = manual\nfx = 580\nfy = 580\ncx = 320\ncy = 240\n"
    "[extrinsics]\ntranslation_m = 0.1, -0.2, 0.4\nrpy_deg = 0 45 90\n[scene]\nmin_cluster_points = 200\n")
put("config", "bad_line.conf", "[timeouts]\nstatus_period_ms = 5\nnot a key value line\n")
put("config", "empty.conf", "")


# ---- model store: byte 0 bit 0 = the target wraps header + checksum around the rest ----
def fnv1a(b):
    h = 2166136261
    for c in b:
        h = ((h ^ c) * 16777619) & 0xFFFFFFFF
    return h


models = b"sqpose-models 1\nslot 1 a 0.030000 0.050000 0.100000 e 0.5000 1.0000\n"
put("model_store", "complete_file", b"\x00" + models + b"end %08x\n" % fnv1a(models))
put("model_store", "wrapped_lines", b"\x01slot 2 a 0.01 0.02 0.03 e 1.0 1.0\nslot 15 a 1 1 1 e 0.1 1.9\n")
put("model_store", "torn_file", b"\x00" + models[:40])


# ---- daemon: [flags] then operations (tests/fuzz/daemon_fuzz.cpp); bit 7 of an op byte =
# delivered inside the next analysis (from the stage hook) ----
def d_step():
    return bytes([0])


def d_advance(ms, hook=False):
    return bytes([1 | (0x80 if hook else 0)]) + struct.pack("<H", ms)


def d_run(n, k_ms, alive=True):
    return bytes([2, n, k_ms | (0x80 if alive else 0)])


def d_alive(state=1, counter=0):
    return bytes([3, state, counter])


def d_request(rid, cmd, cls=0, sel=0, timeout=0, counter=0, hook=False):
    return bytes([4 | (0x80 if hook else 0), rid, cmd, cls, sel]) + struct.pack("<H", timeout) + bytes([counter])


def d_raw(can_id, data, length=8, hook=False):
    return bytes([5 | (0x80 if hook else 0)]) + struct.pack("<H", can_id) + bytes([0x80 | length]) + bytes(data)


def d_estop(hook=False):
    return bytes([6 | (0x80 if hook else 0)])


def d_fault(k, arg=None, hook=False):
    return bytes([7 | (0x80 if hook else 0), k]) + (bytes([arg]) if arg is not None else b"")


LOCATE, TRACK, CANCEL, LEARN, CLEAR = 1, 2, 3, 4, 5
warm = d_run(25, 10)  # 250 ms with AC_Alive: the controller is present, frames flow
put("daemon", "locate", b"\x00" + warm + d_request(1, LOCATE, timeout=1000) + d_run(40, 5))
put("daemon", "locate_base_largest", b"\x00" + warm + d_request(9, LOCATE, sel=0b011, timeout=800) + d_run(40, 5) +
    d_request(9, LOCATE) + d_run(4, 5))  # the resend of an answered request
put("daemon", "track_cancel_mid_analysis", b"\x00" + warm + d_request(2, TRACK) + d_run(12, 11) +
    d_request(3, CANCEL, hook=True) + d_run(20, 5))
put("daemon", "learn_then_locate_class", b"\x00" + warm + d_request(4, LEARN, cls=1) + d_run(30, 5) +
    d_request(5, LOCATE, cls=1) + d_run(30, 5) + d_request(6, LOCATE, cls=2) + d_run(2, 5))
put("daemon", "learn_store_failed", b"\x01" + warm + d_request(4, LEARN, cls=3) + d_run(30, 5))
put("daemon", "estop_mid_analysis", b"\x00" + warm + d_request(7, LOCATE) + d_run(10, 5) + d_estop(hook=True) +
    d_run(20, 5) + d_request(8, LOCATE) + d_run(2, 5) + d_estop() + d_request(8, TRACK) + d_run(20, 5))
put("daemon", "arm_estop", b"\x00" + warm + d_request(10, TRACK) + d_run(6, 5, alive=False) + d_alive(4) +
    d_run(10, 5, alive=False) + d_request(11, LOCATE) + d_alive(1) + d_request(12, LOCATE) + d_run(30, 5))
put("daemon", "deadline_mid_analysis", b"\x00" + warm + d_request(13, LOCATE, timeout=60) + d_run(10, 5) +
    d_advance(200, hook=True) + d_run(10, 5))
put("daemon", "depth_fault_clear", b"\x00" + warm + d_request(14, LOCATE) + d_fault(0) + d_run(10, 5) +
    d_request(15, LOCATE) + d_fault(3) + d_request(16, CLEAR) + d_run(30, 5) + d_request(17, LOCATE) + d_run(30, 5))
put("daemon", "stall_timeout", b"\x00" + warm + d_fault(2) + d_request(18, LOCATE, timeout=100) + d_run(30, 10) +
    d_fault(3) + d_request(19, TRACK) + d_fault(4, 30) + d_run(10, 5) + d_fault(4, 0) + d_fault(5, 60) + d_run(10, 5))
put("daemon", "clear_faults_while_running", b"\x00" + warm + d_request(20, TRACK) + d_run(3, 5) +
    d_request(21, CLEAR) + d_run(20, 5) + d_request(22, CANCEL) + d_run(2, 5))
put("daemon", "controller_lost_track", b"\x00" + warm + d_request(23, TRACK) + d_run(10, 5) + d_run(40, 10, alive=False) +
    d_alive(1, 0x85) + d_alive(1, 0x86) + d_run(10, 10))
put("daemon", "tx_faults_bus_off", b"\x00" + warm + d_request(24, TRACK) + d_run(8, 5) + d_fault(7) + d_run(10, 5) +
    d_fault(7) + d_fault(8) + d_run(10, 5) + d_fault(9) + d_run(10, 5) + d_fault(9 | 0x10) + d_run(20, 5))
put("daemon", "garbage_frames", b"\x04" + d_raw(0x0, [0] * 8) + d_raw(0x1, [1] * 8, length=9) +
    d_raw(0x4680, [0xAD, 1, 7, 1, 0, 1, 0xDC, 5]) + d_raw(0x8000 | 0x680, [0] * 8) + d_raw(0xC040, [0] * 8) +
    d_request(0, LOCATE) + d_request(30, 6) + d_request(31, LOCATE, sel=0b110) + d_request(32, LEARN, cls=0) +
    d_request(33, LOCATE, cls=10) + d_request(34, LOCATE, counter=0x8F) + d_run(20, 10) + d_estop() +
    d_request(35, LOCATE) + d_run(5, 10))
