//! An MCAP file: opened as a bag (summary, or a pass over the messages), every message read, then
//! read again as frames.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let path = common::temp_file("fuzz.mcap", data);
    common::read_messages(&path);
    common::read_frames(&path);
});
