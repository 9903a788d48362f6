//! A Blickfeld .bfpc recording (gzip of varint-delimited protobuf), through a temp file.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let path = common::temp_file("fuzz.bfpc", data);
    let _ = startrack::internals::io::bfpc::scan(&path);
    common::read_frames(&path);
});
