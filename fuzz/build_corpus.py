#!/usr/bin/env python3
"""Builds the seed corpora of the fuzz targets in fuzz/corpus/<target>/ (not committed).

Seeds are the repository's own test data (tests/data/realdata, assets/), cut where a file is
larger than the fuzzers' -max_len, a few small messages encoded here by hand (CDR
PointCloud2, Image, CameraInfo; a 16-bit PNG; LZF streams taken from the PCD files), and
a short simulated run (`startrack simulate`, Cube 1, 3 frames): one frame as a PCD (thinned to 64
points, and cut), the run's timestamps.csv, a one-frame MCAP as the simulator writes it, the MCAP
`startrack track --mcap` writes from the frames thinned to ~1000 points, and the frames thinned to
64 points re-encoded here as PointCloud2 messages, rosbag2 .db3 files, ROS 1 bags (uncompressed,
bz2 and lz4 chunks) and .bfpc recordings (nested and packed), a few kB each, so that the slow bag
targets get small seeds.

Needs the main crate's release binary (target/release/startrack: `cargo build --release`) for
the simulator and the config presets; stops with a message when it is missing. Run from
anywhere: python3 fuzz/build_corpus.py
"""
import bz2
import gzip
import math
import os
import shutil
import sqlite3
import struct
import subprocess
import sys
import tempfile
import zlib

FUZZ = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(FUZZ)
DATA = os.path.join(ROOT, "tests", "data", "realdata")
CORPUS = os.path.join(FUZZ, "corpus")
STARTRACK = os.path.join(ROOT, "target", "release", "startrack")
if not os.access(STARTRACK, os.X_OK):
    sys.exit("build_corpus.py: target/release/startrack is missing: run `cargo build --release` in the "
             "repository first (the simulator and the config presets make seeds)")


def put(target, name, data):
    d = os.path.join(CORPUS, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def copy(target, rel):
    with open(os.path.join(DATA, rel), "rb") as f:
        put(target, os.path.basename(rel), f.read())


# --- files as they are ------------------------------------------------------------------------
for rel in ["pcl/bunny.pcd", "pcl/colored_cloud.pcd", "pcl/milk.pcd", "pcl/sac_plane_test.pcd"]:
    copy("pcd", rel)
copy("ply", "pcl/cube.ply")
for rel in ["rosbag2/talker_mcap/talker.mcap", "rosbags-rs/test_bag_mcap/test_bag_mcap.mcap"]:
    copy("mcap", rel)
for rel in ["rosbag2/talker_sqlite3/talker.db3", "rosbags-rs/test_bag_sqlite3/test_bag_sqlite3.db3"]:
    copy("sqlite", rel)
with open(os.path.join(ROOT, "assets", "turtlebot4.urdf"), "rb") as f:
    put("urdf", "turtlebot4.urdf", f.read())
with open(os.path.join(ROOT, "assets", "turtlebot4_payload.urdf"), "rb") as f:
    put("urdf", "turtlebot4_payload.urdf", f.read())

# --- cut to a few messages ----------------------------------------------------------------------
def varint(b, i):
    v, s = 0, 0
    while True:
        c = b[i]
        i += 1
        v |= (c & 0x7F) << s
        s += 7
        if c < 0x80:
            return v, i


def pb_fields(b):
    """A protobuf message's fields as (number, the field's bytes with its key)."""
    i, out = 0, []
    while i < len(b):
        key, j = varint(b, i)
        wire = key & 7
        if wire == 0:
            _, j = varint(b, j)
        elif wire == 1:
            j += 8
        elif wire == 2:
            n, j = varint(b, j)
            j += n
        elif wire == 5:
            j += 4
        else:
            raise ValueError(f"wire type {wire} at {i}")
        out.append((key >> 3, b[i:j]))
        i = j
    return out


def pb_varint(v):
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


# The real recording: its header, two frames cut to their first two scanlines (of 36; the stated
# point and return counts left as they were) and its footer. The header and two whole frames (795
# kB of gzip, 2 MB of protobuf) took 6 s per execution (ASan).
raw = gzip.decompress(open(os.path.join(DATA, "blickfeld/dump.bfpc"), "rb").read())
i, msgs = 0, []
while i < len(raw):
    n, j = varint(raw, i)
    msgs.append(raw[j:j + n])
    i = j + n
cut = [msgs[0]]
for m in msgs[1:3]:
    (field, frame), = pb_fields(m)
    assert field == 1
    assert frame[0] == 0x0A  # field 1, length-delimited
    n, j = varint(frame, 1)
    kept, lines = [], 0
    for number, f in pb_fields(frame[j:j + n]):
        if number == 2:
            lines += 1
            if lines > 2:
                continue
        kept.append(f)
    body = b"".join(kept)
    cut.append(b"\x0a" + pb_varint(len(body)) + body)
footer = [m for m in msgs[3:] if pb_fields(m)[0][0] == 2]
cut += footer[-1:]
put("bfpc", "dump_cut_2_lines.bfpc", gzip.compress(b"".join(pb_varint(len(m)) + m for m in cut), mtime=0))

# The table scene, organized 640x480: the header and the first 200 kB (a truncated LZF block).
scene = open(os.path.join(DATA, "pcl/table_scene_mug_stereo_textured.pcd"), "rb").read()
put("pcd", "table_scene_cut.pcd", scene[:200_000])

# --- LZF streams: the compressed blocks of the binary_compressed PCDs ------------------------
for name in ["milk.pcd", "table_scene_mug_stereo_textured.pcd"]:
    b = open(os.path.join(DATA, "pcl", name), "rb").read()
    at = b.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    compressed, size = struct.unpack_from("<II", b, at)
    block = b[at + 8 : at + 8 + compressed]
    if len(block) > 300_000:
        continue
    put("lzf", name + ".lzf", struct.pack("<I", size) + block)
put("lzf", "literal.lzf", struct.pack("<I", 4) + b"\x03abcd")


# --- CDR messages -----------------------------------------------------------------------------
class Cdr:
    def __init__(self):
        self.b = bytearray(b"\x00\x01\x00\x00")  # CDR little endian

    def align(self, n):
        while (len(self.b) - 4) % n:
            self.b.append(0)

    def u8(self, v):
        self.b.append(v)

    def u32(self, v):
        self.align(4)
        self.b += struct.pack("<I", v)

    def i32(self, v):
        self.align(4)
        self.b += struct.pack("<i", v)

    def f64(self, v):
        self.align(8)
        self.b += struct.pack("<d", v)

    def string(self, s):
        s = s.encode() + b"\0"
        self.u32(len(s))
        self.b += s

    def header(self, secs, frame):
        self.i32(secs)
        self.u32(0)
        self.string(frame)


def pointcloud2(points):
    e = Cdr()
    e.header(1, "lidar")
    e.u32(1)
    e.u32(len(points))
    e.u32(3)
    for name, off in [("x", 0), ("y", 4), ("z", 8)]:
        e.string(name)
        e.u32(off)
        e.u8(7)
        e.u32(1)
    e.u8(0)
    e.u32(12)
    e.u32(12 * len(points))
    e.u32(12 * len(points))
    for p in points:
        e.b += struct.pack("<fff", *p)
    e.u8(1)
    return bytes(e.b)


put("cdr_pointcloud2", "three_points", b"\x00" + pointcloud2([(1, 2, 3), (0, 0, 0), (-1, 0.5, 2)]))


def camera_info(w, h):
    e = Cdr()
    e.header(1, "cam")
    e.u32(h)
    e.u32(w)
    e.string("plumb_bob")
    e.u32(5)
    for _ in range(5):
        e.f64(0.0)
    for v in [2.0, 0, w / 2, 0, 2.0, h / 2, 0, 0, 1]:
        e.f64(v)
    return bytes(e.b)


def image(w, h, encoding, px):
    e = Cdr()
    e.header(1, "cam")
    e.u32(h)
    e.u32(w)
    e.string(encoding)
    e.u8(0)
    e.u32(w * px)
    e.u32(w * h * px)
    e.b += bytes(range(w * h * px))
    return bytes(e.b)


for enc, px in [("16UC1", 2), ("32FC1", 4)]:
    info = camera_info(4, 3)
    put("cdr_image", "depth_" + enc, b"\x00" + struct.pack("<H", len(info)) + info + image(4, 3, enc, px))

# --- depth PNG and camera YAML ---------------------------------------------------------------
def png16(w, h):
    rows = b"".join(b"\x00" + b"".join(struct.pack(">H", 500 + 10 * (x + y)) for x in range(w)) for y in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


put("depth_png", "4x3.png", png16(4, 3))
put("camera_yaml", "camera_info.yaml",
    b"image_width: 640\nimage_height: 480\ncamera_name: depth\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
    b"  data: [615.0, 0.0, 320.0, 0.0, 615.0, 240.0, 0.0, 0.0, 1.0]\n"
    b"distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")

# --- config and timestamps -------------------------------------------------------------------
for sensor in ["cube1", "d435i"]:
    text = subprocess.run([STARTRACK, "config", "--sensor", sensor], check=True,
                          capture_output=True).stdout
    put("config_toml", sensor + ".toml", text)
put("config_toml", "small.toml", b"[cluster]\neps_m = 0.05\n[tracker.manager]\nmax_tracks = 4\n")
put("timestamps_csv", "timestamps.csv", b"file,stamp_s\n000000.pcd,0.0\n000001.pcd,0.1\n")
put("timestamps_csv", "bare.csv", b"file,stamp_s\n000001.pcd,1e9\n000000.pcd,1e9\n")

# --- simulator output ------------------------------------------------------------------------
# A short Cube 1 run (straight trajectory, 0.7 s: 3 frames of ~22 k points, 280 kB each) in PCD,
# and its first frame in MCAP (zstd chunks, 230 kB).
SIM = tempfile.mkdtemp(prefix="startrack-corpus-")


def simulate(out, duration_s, *extra):
    subprocess.run([STARTRACK, "simulate", "--sensor", "cube1", "--trajectory", "straight",
                    "--duration-s", duration_s, "--seed", "7", "--out", out, *extra],
                   check=True, capture_output=True)


simulate(os.path.join(SIM, "pcd"), "0.7")
simulate(os.path.join(SIM, "mcap"), "0.2", "--format", "mcap")
with open(os.path.join(SIM, "mcap", "run.mcap"), "rb") as f:
    put("mcap", "sim_cube1.mcap", f.read())
with open(os.path.join(SIM, "pcd", "timestamps.csv"), "rb") as f:
    put("timestamps_csv", "sim_timestamps.csv", b"".join(f.read().splitlines(True)[:3]))


def read_pcd(path):
    """A binary PCD as (header lines, field names, field types, per-point byte strings)."""
    b = open(path, "rb").read()
    end = b.index(b"DATA binary\n") + len(b"DATA binary\n")
    lines = b[:end].decode().splitlines()
    h = {l.split()[0]: l.split()[1:] for l in lines if l and not l.startswith("#")}
    step = sum(int(s) * int(c) for s, c in zip(h["SIZE"], h["COUNT"]))
    n = int(h["POINTS"][0])
    types = [t + s for t, s in zip(h["TYPE"], h["SIZE"])]
    return lines, h["FIELDS"], types, [b[end + i * step:end + (i + 1) * step] for i in range(n)]


def write_pcd(lines, points):
    out = []
    for l in lines:
        key = l.split()[0] if l else ""
        if key in ("WIDTH", "POINTS"):
            l = f"{key} {len(points)}"
        elif key == "HEIGHT":
            l = "HEIGHT 1"
        out.append(l)
    return ("\n".join(out) + "\n").encode() + b"".join(points)


frames_in = sorted(f for f in os.listdir(os.path.join(SIM, "pcd", "frames")) if f.endswith(".pcd"))
frames = [read_pcd(os.path.join(SIM, "pcd", "frames", f)) for f in frames_in]
lines, fields, types, _ = frames[0]
assert fields[:3] == ["x", "y", "z"] and types[:3] == ["F4"] * 3, (fields, types)
LABEL = fields.index("label")
offsets = [0]
for t in types:
    offsets.append(offsets[-1] + int(t[1:]))
STEP = offsets[-1]


def label(p):
    t, o = types[LABEL], offsets[LABEL]
    return int.from_bytes(p[o:o + int(t[1:])], "little")


def thin(points, robot, other):
    """Every robot point up to `robot`, then every k-th other point up to `other`."""
    r = [p for p in points if label(p) == 1][:robot]
    rest = [p for p in points if label(p) != 1]
    k = max(1, len(rest) // other)
    return r + rest[::k][:other]


stamps = [float(l.split(b",")[1]) for l in
          open(os.path.join(SIM, "pcd", "timestamps.csv"), "rb").read().splitlines()[1:]]
truth = [l.split(b",") for l in open(os.path.join(SIM, "pcd", "truth.csv"), "rb").read().splitlines()[1:]]
small = [thin(f[3], 24, 40) for f in frames]  # ~64 points a frame
put("pcd", "sim_frame.pcd", write_pcd(lines, small[0]))
put("pcd", "sim_frame_full_cut.pcd", write_pcd(lines, frames[0][3])[:60_000])

# The frames thinned to the robot and a sparse floor and walls, through `startrack track --mcap`:
# points, track odometry and contour polygons (three schemas), as the tool writes them.
tracked = os.path.join(SIM, "thinned")
os.makedirs(os.path.join(tracked, "frames"))
for name, (lines_i, _, _, pts) in zip(frames_in, frames):
    with open(os.path.join(tracked, "frames", name), "wb") as f:
        f.write(write_pcd(lines_i, thin(pts, 400, 600)))
with open(os.path.join(SIM, "pcd", "timestamps.csv"), "rb") as f:
    open(os.path.join(tracked, "frames", "timestamps.csv"), "wb").write(f.read())
subprocess.run([STARTRACK, "track", os.path.join(tracked, "frames"), "--sensor", "cube1",
                "--out", os.path.join(tracked, "out"), "--mcap", os.path.join(tracked, "track.mcap")],
               check=True, capture_output=True)
with open(os.path.join(tracked, "track.mcap"), "rb") as f:
    put("mcap", "sim_track_thinned.mcap", f.read())

ROS_TYPE = {"I1": 1, "U1": 2, "I2": 3, "U2": 4, "I4": 5, "U4": 6, "F4": 7, "F8": 8}


class Ros1:
    """ROS 1 serialisation: no alignment, strings without a terminator, headers with a seq."""

    def __init__(self):
        self.b = bytearray()

    def u8(self, v):
        self.b.append(v)

    def u32(self, v):
        self.b += struct.pack("<I", v)

    def i32(self, v):
        self.b += struct.pack("<i", v)

    def f64(self, v):
        self.b += struct.pack("<d", v)

    def string(self, s):
        s = s.encode()
        self.u32(len(s))
        self.b += s

    def header(self, secs, frame, nsecs=0, seq=0):
        self.u32(seq)
        self.u32(secs)
        self.u32(nsecs)
        self.string(frame)


def stamp(t):
    return int(t), int(round((t - int(t)) * 1e9)) % 1_000_000_000


def sim_cloud(e, t, points, seq=0):
    """A sensor_msgs/PointCloud2 of the simulator's point layout (x y z label)."""
    secs, nsecs = stamp(t)
    if isinstance(e, Ros1):
        e.header(secs, "lidar", nsecs, seq)
    else:
        e.i32(secs)
        e.u32(nsecs)
        e.string("lidar")
    e.u32(1)
    e.u32(len(points))
    e.u32(len(fields))
    for name, t_, off in zip(fields, types, offsets):
        e.string(name)
        e.u32(off)
        e.u8(ROS_TYPE[t_])
        e.u32(1)
    e.u8(0)
    e.u32(STEP)
    e.u32(STEP * len(points))
    e.u32(STEP * len(points))
    for p in points:
        e.b += p
    e.u8(1)
    return bytes(e.b)


def odometry(e, row):
    """nav_msgs/Odometry of a truth.csv row (frame,stamp_s,x_m,y_m,heading_rad,vx_mps,vy_mps,...)."""
    t, x, y, yaw, vx, vy = (float(v) for v in row[1:7])
    secs, nsecs = stamp(t)
    if isinstance(e, Ros1):
        e.header(secs, "floor", nsecs)
    else:
        e.i32(secs)
        e.u32(nsecs)
        e.string("floor")
    e.string("robot")
    for v in [x, y, 0.0, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)] + [0.0] * 36:
        e.f64(v)
    for v in [vx, vy, 0.0, 0.0, 0.0, 0.0] + [0.0] * 36:
        e.f64(v)
    return bytes(e.b)


put("cdr_pointcloud2", "sim_cdr", b"\x00" + sim_cloud(Cdr(), stamps[0], small[0]))
put("cdr_pointcloud2", "sim_ros1", b"\x01" + sim_cloud(Ros1(), stamps[0], small[0]))

# --- rosbag2 .db3 of the thinned frames and the truth (rosbag2's schema, as db3_write.rs) -------
DB3_SCHEMA = """
CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
INSERT INTO schema VALUES (4, 'jazzy');
CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
  serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL,
  encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL,
  type_description_hash TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
  timestamp INTEGER NOT NULL, data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
"""


def db3(name, page_size, with_truth):
    path = os.path.join(SIM, name)
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA page_size = {page_size}")
    conn.executescript(DB3_SCHEMA)
    topics = [("/points", "sensor_msgs/msg/PointCloud2")]
    if with_truth:
        topics.append(("/truth", "nav_msgs/msg/Odometry"))
    for topic, ty in topics:
        conn.execute("INSERT INTO message_definitions (topic_type, encoding, encoded_message_definition,"
                     " type_description_hash) VALUES (?, 'ros2msg', '', '')", (ty,))
        conn.execute("INSERT INTO topics (name, type, serialization_format, offered_qos_profiles,"
                     " type_description_hash) VALUES (?, ?, 'cdr', '', '')", (topic, ty))
    for i, (t, pts) in enumerate(zip(stamps, small)):
        ns = int(round(t * 1e9))
        conn.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (1, ?, ?)",
                     (ns, sim_cloud(Cdr(), t, pts)))
        if with_truth:
            conn.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (2, ?, ?)",
                         (ns, odometry(Cdr(), truth[i])))
    conn.commit()
    conn.close()
    with open(path, "rb") as f:
        put("sqlite", name, f.read())


db3("sim_thinned_512.db3", 512, True)
db3("sim_thinned_4096.db3", 4096, False)


# --- ROS 1 bags of the thinned frames (format 2.0, as tests/io_bags.rs's ros1_bag) -------------
def ros1_record(fields_, data):
    h = b"".join(struct.pack("<I", len(k) + 1 + len(v)) + k.encode() + b"=" + v for k, v in fields_)
    return struct.pack("<I", len(h)) + h + struct.pack("<I", len(data)) + data


def ros1_time(t):
    return struct.pack("<II", *stamp(t))


P1, P2, P3, P4, P5 = 2654435761, 2246822519, 3266489917, 668265263, 374761393


def xxh32(data, seed=0):
    m = 0xFFFFFFFF

    def rotl(x, r):
        return ((x << r) | (x >> (32 - r))) & m

    n, i = len(data), 0
    if n >= 16:
        v = [(seed + P1 + P2) & m, (seed + P2) & m, seed & m, (seed - P1) & m]
        while i + 16 <= n:
            for k in range(4):
                v[k] = rotl((v[k] + struct.unpack_from("<I", data, i)[0] * P2) & m, 13) * P1 & m
                i += 4
        h = (rotl(v[0], 1) + rotl(v[1], 7) + rotl(v[2], 12) + rotl(v[3], 18)) & m
    else:
        h = (seed + P5) & m
    h = (h + n) & m
    while i + 4 <= n:
        h = rotl((h + struct.unpack_from("<I", data, i)[0] * P3) & m, 17) * P4 & m
        i += 4
    while i < n:
        h = rotl((h + data[i] * P5) & m, 11) * P1 & m
        i += 1
    h ^= h >> 15
    h = h * P2 & m
    h ^= h >> 13
    h = h * P3 & m
    return h ^ (h >> 16)


assert xxh32(b"") == 0x02CC5D05


def lz4_length(n):
    return b"\xff" * (n // 255) + bytes([n % 255])


def lz4_block(src):
    """A greedy LZ4 block compressor (4-byte hash matches; the last 5 bytes stay literals)."""
    out, table, anchor, i, n = bytearray(), {}, 0, 0, len(src)
    while i < n - 12:
        cand = table.get(src[i:i + 4])
        table[src[i:i + 4]] = i
        if cand is None or i - cand > 65535:
            i += 1
            continue
        m = 4
        while i + m < n - 5 and src[cand + m] == src[i + m]:
            m += 1
        lit = i - anchor
        out.append(min(lit, 15) << 4 | min(m - 4, 15))
        out += (lz4_length(lit - 15) if lit >= 15 else b"") + src[anchor:i] + struct.pack("<H", i - cand)
        out += lz4_length(m - 19) if m - 4 >= 15 else b""
        i += m
        anchor = i
    lit = n - anchor
    out.append(min(lit, 15) << 4)
    return bytes(out + (lz4_length(lit - 15) if lit >= 15 else b"") + src[anchor:])


def lz4_frame(data):
    """An LZ4 frame in 4 kB blocks: the first stored, the rest compressed by lz4_block."""
    desc = bytes([0x60, 0x40])  # version 01, independent blocks, no checksums; 64 KB blocks
    out = struct.pack("<I", 0x184D2204) + desc + bytes([(xxh32(desc) >> 8) & 0xFF])
    for n, i in enumerate(range(0, len(data), 4096)):
        block = data[i:i + 4096]
        if n == 0:
            out += struct.pack("<I", len(block) | 0x80000000) + block
        else:
            packed = lz4_block(block)
            out += struct.pack("<I", len(packed)) + packed
    return out + struct.pack("<I", 0)


def ros1_bag(compression, per_chunk, indexed, conn_records, conn_count, messages):
    """A ROS 1 bag of `messages` ((conn, 8-byte time, data)), `per_chunk` to a chunk, each chunk
    starting with `conn_records`; with index data after each chunk and the index section when
    `indexed`, else index_pos 0."""
    chunks = [messages[i:i + per_chunk] for i in range(0, len(messages), per_chunk)]
    bag = bytearray(b"#ROSBAG V2.0\n")
    header_at = len(bag)
    bag += ros1_record([("op", b"\x03"), ("index_pos", struct.pack("<Q", 0)),
                        ("conn_count", struct.pack("<I", conn_count)),
                        ("chunk_count", struct.pack("<I", len(chunks)))], b" " * 16)
    infos = []
    for chunk in chunks:
        records = bytearray(conn_records)
        index = {}
        for c, t, data in chunk:
            index.setdefault(c, []).append((t, len(records)))
            records += ros1_record([("op", b"\x02"), ("conn", struct.pack("<I", c)), ("time", t)], data)
        body = {"none": bytes(records), "bz2": bz2.compress(bytes(records)),
                "lz4": lz4_frame(bytes(records))}[compression]
        pos = len(bag)
        bag += ros1_record([("op", b"\x05"), ("compression", compression.encode()),
                            ("size", struct.pack("<I", len(records)))], body)
        if indexed:
            for c, entries in sorted(index.items()):
                bag += ros1_record([("op", b"\x04"), ("ver", struct.pack("<I", 1)), ("conn", struct.pack("<I", c)),
                                    ("count", struct.pack("<I", len(entries)))],
                                   b"".join(t + struct.pack("<I", o) for t, o in entries))
        times = sorted((struct.unpack("<II", t), t) for _, t, _ in chunk)
        infos.append((pos, times[0][1], times[-1][1],
                      {c: len(e) for c, e in index.items()}))
    if indexed:
        index_pos = len(bag)
        bag += conn_records
        for pos, start, end, counts in infos:
            bag += ros1_record([("op", b"\x06"), ("ver", struct.pack("<I", 1)), ("chunk_pos", struct.pack("<Q", pos)),
                                ("start_time", start), ("end_time", end), ("count", struct.pack("<I", len(counts)))],
                               b"".join(struct.pack("<II", c, n) for c, n in sorted(counts.items())))
        at = bag.index(b"index_pos=", header_at) + len(b"index_pos=")
        bag[at:at + 8] = struct.pack("<Q", index_pos)
    return bytes(bag)


def sim_bag(compression, per_chunk, indexed, with_truth):
    conns = [("/points", "sensor_msgs/PointCloud2", "1158d486dd51d683ce2f1be655c3c181")]
    if with_truth:
        conns.append(("/truth", "nav_msgs/Odometry", "cd5e73d190d741a2f92e81eda573aca7"))
    conn_records = b""
    for c, (topic, ty, md5) in enumerate(conns):
        fields_ = ros1_record([("topic", topic.encode()), ("type", ty.encode()), ("md5sum", md5.encode()),
                               ("message_definition", b"...")], b"")
        # A connection record's data is a header block (without the record's length prefixes).
        conn_records += ros1_record([("op", b"\x07"), ("conn", struct.pack("<I", c)),
                                     ("topic", topic.encode())], fields_[4:-4])
    messages = []
    for i, (t, pts) in enumerate(zip(stamps, small)):
        messages.append((0, ros1_time(t), sim_cloud(Ros1(), t, pts, i)))
        if with_truth:
            messages.append((1, ros1_time(t), odometry(Ros1(), truth[i])))
    return ros1_bag(compression, per_chunk, indexed, conn_records, len(conns), messages)


put("ros1bag", "sim_none_indexed.bag", sim_bag("none", 2, True, True))
put("ros1bag", "sim_none_unindexed.bag", sim_bag("none", 3, False, False))
put("ros1bag", "sim_bz2_indexed.bag", sim_bag("bz2", 4, True, True))
put("ros1bag", "sim_lz4_indexed.bag", sim_bag("lz4", 2, True, False))


def ros1_records(b):
    """A ROS 1 record sequence as (header fields, data) pairs."""
    out, i = [], 0
    while i < len(b):
        hl, = struct.unpack_from("<I", b, i)
        h, (dl,) = b[i + 4:i + 4 + hl], struct.unpack_from("<I", b, i + 4 + hl)
        f, j = {}, 0
        while j < hl:
            fl, = struct.unpack_from("<I", h, j)
            k, v = h[j + 4:j + 4 + fl].split(b"=", 1)
            f[k.decode()], j = v, j + 4 + fl
        out.append((f, b[i + 8 + hl:i + 8 + hl + dl]))
        i += 8 + hl + dl
    return out


# The real ROS 1 bag (turtlesim, tf, rosout: 12 connections, 8647 messages in one 748 kB chunk)
# cut to its first 4 messages per connection (48), rechunked. The real bz2 / lz4 bags, 0.3 MB and
# 750 kB of messages each, took 5.3 s and 0.8 s per execution (ASan, bz2 decoding instrumented).
example = ros1_records(open(os.path.join(DATA, "ros1/example.bag"), "rb").read()[13:])
inner = ros1_records(next(d for f, d in example if f["op"] == b"\x05"))
conn_records = b"".join(ros1_record([(k, v) for k, v in f.items()], d) for f, d in inner if f["op"] == b"\x07")
seen = {}
messages = []
for f, d in inner:
    if f["op"] == b"\x02" and seen.get(f["conn"], 0) < 4:
        seen[f["conn"]] = seen.get(f["conn"], 0) + 1
        messages.append((struct.unpack("<I", f["conn"])[0], f["time"], d))
n_conns = conn_records.count(b"op=\x07")
put("ros1bag", "example_cut_bz2.bag", ros1_bag("bz2", 24, True, conn_records, n_conns, messages))
put("ros1bag", "example_cut_lz4.bag", ros1_bag("lz4", 48, True, conn_records, n_conns, messages))
put("ros1bag", "example_cut_none_unindexed.bag", ros1_bag("none", 16, False, conn_records, n_conns, messages))


# --- .bfpc recordings of the thinned frames (gzip of varint-delimited protobuf) ----------------
def pb(field, value):
    """A protobuf field: int -> varint, float -> fixed32, bytes -> length-delimited."""
    if isinstance(value, float):
        return pb_varint(field << 3 | 5) + struct.pack("<f", value)
    if isinstance(value, int):
        return pb_varint(field << 3) + pb_varint(value)
    return pb_varint(field << 3 | 2) + pb_varint(len(value)) + value


def xyz(p):
    return struct.unpack_from("<fff", p)


def bfpc_frame(fid, t, points, packed):
    """A data.Frame: nested scanlines -> points -> returns (the last point's cartesian unpacked),
    or the packed form (big-endian arrays)."""
    body = pb(1, fid) + pb(3, int(round(t * 1e9)))
    if packed:
        cart = b"".join(struct.pack(">fff", *xyz(p)) for p in points)
        rng = b"".join(struct.pack(">f", math.dist((0, 0, 0), xyz(p))) for p in points)
        body += pb(8, pb(1, len(points)) + pb(2, cart) + pb(4, rng))
    else:
        half = len(points) // 2
        for line, pts in enumerate([points[:half], points[half:]]):
            scan = pb(1, line) + pb(2, fid)
            for j, p in enumerate(pts):
                x, y, z = xyz(p)
                r = math.sqrt(x * x + y * y + z * z)
                if j == len(pts) - 1:
                    cart = pb(2, x) + pb(2, y) + pb(2, z)
                else:
                    cart = pb(2, struct.pack("<fff", x, y, z))
                ret = pb(1, 0) + cart + pb(3, r) + pb(4, 100 + j)
                direction = pb(1, math.atan2(x, y)) + pb(2, math.asin(z / r) if r else 0.0)
                scan += pb(3, pb(1, j) + pb(2, ret) + pb(5, direction))
            body += pb(2, scan)
    body += pb(6, len(points)) + pb(7, len(points))
    return body


def delimited(msg):
    return pb_varint(len(msg)) + msg


header = pb(1, pb(1, b"cube-sim") + pb(2, b"startrack simulate"))
frames_pb = [delimited(pb(1, bfpc_frame(i + 1, t, pts, False))) for i, (t, pts) in enumerate(zip(stamps, small))]
footer = delimited(pb(2, pb(1, pb(1, pb(1, len(small)))) + pb(3, int(stamps[-1] * 1e9))))
nested = delimited(header) + b"".join(frames_pb) + footer
# Stored (level 0) gzip, so that the fuzzer mutates the protobuf itself; level 6 as the sensor writes.
put("bfpc", "sim_nested_stored.bfpc", gzip.compress(nested, compresslevel=0, mtime=0))
put("bfpc", "sim_nested.bfpc", gzip.compress(nested, mtime=0))
packed_pb = delimited(header) + b"".join(
    delimited(pb(1, bfpc_frame(i * 2 + 1, t, pts, True))) for i, (t, pts) in enumerate(zip(stamps, small)))
# Two gzip members (the header alone, then the frames), read as one stream.
put("bfpc", "sim_packed_two_members.bfpc",
    gzip.compress(delimited(header), compresslevel=0, mtime=0)
    + gzip.compress(packed_pb[len(delimited(header)):], compresslevel=0, mtime=0))
shutil.rmtree(SIM)

for t in sorted(os.listdir(CORPUS)):
    files = os.listdir(os.path.join(CORPUS, t))
    size = sum(os.path.getsize(os.path.join(CORPUS, t, f)) for f in files)
    print(f"{t}: {len(files)} seeds, {size} bytes")
