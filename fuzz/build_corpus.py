#!/usr/bin/env python3
"""Builds the seed corpora of the fuzz targets in fuzz/corpus/<target>/ (not committed).

Seeds are the repository's own test data (tests/data/realdata, assets/), cut where a file is
larger than the fuzzers' -max_len, and a few small messages encoded here by hand (CDR
PointCloud2, Image, CameraInfo; a 16-bit PNG; LZF streams taken from the PCD files). Run from
anywhere: python3 fuzz/build_corpus.py
"""
import gzip
import os
import shutil
import struct
import subprocess
import zlib

FUZZ = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(FUZZ)
DATA = os.path.join(ROOT, "tests", "data", "realdata")
CORPUS = os.path.join(FUZZ, "corpus")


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
for rel in ["ros1/example-bz2.bag", "ros1/example-lz4.bag"]:
    copy("ros1bag", rel)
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


raw = gzip.decompress(open(os.path.join(DATA, "blickfeld/dump.bfpc"), "rb").read())
i = 0
for _ in range(3):  # the header and two frames
    n, j = varint(raw, i)
    i = j + n
put("bfpc", "dump_3_messages.bfpc", gzip.compress(raw[:i]))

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
startrack = os.path.join(ROOT, "target", "release", "startrack")
for sensor in ["cube1", "d435i"]:
    if os.path.exists(startrack):
        text = subprocess.run([startrack, "config", "--sensor", sensor], check=True,
                              capture_output=True).stdout
        put("config_toml", sensor + ".toml", text)
put("config_toml", "small.toml", b"[cluster]\neps_m = 0.05\n[tracker.manager]\nmax_tracks = 4\n")
put("timestamps_csv", "timestamps.csv", b"file,stamp_s\n000000.pcd,0.0\n000001.pcd,0.1\n")
put("timestamps_csv", "bare.csv", b"file,stamp_s\n000001.pcd,1e9\n000000.pcd,1e9\n")

for t in sorted(os.listdir(CORPUS)):
    files = os.listdir(os.path.join(CORPUS, t))
    size = sum(os.path.getsize(os.path.join(CORPUS, t, f)) for f in files)
    print(f"{t}: {len(files)} seeds, {size} bytes")
