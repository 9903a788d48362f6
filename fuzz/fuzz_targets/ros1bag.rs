//! A ROS 1 bag (uncompressed, lz4 or bz2 chunks, indexed or not): every message, then the frames.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let path = common::temp_file("fuzz.bag", data);
    common::read_messages(&path);
    common::read_frames(&path);
});
