//! A rosbag2 SQLite (.db3) file, through a temp file: every message, then the frames.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let path = common::temp_file("fuzz.db3", data);
    common::read_messages(&path);
    common::read_frames(&path);
});
