//! A frames folder's timestamps.csv (the input) beside two small PCD frames.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

const FRAME: &[u8] = b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n\
WIDTH 1\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n1 2 3\n";

fuzz_target!(|data: &[u8]| {
    let csv = common::temp_file("frames/timestamps.csv", data);
    let dir = csv.parent().expect("in a folder");
    for name in ["000000.pcd", "000001.pcd"] {
        std::fs::write(dir.join(name), FRAME).expect("writable");
    }
    common::read_frames(dir);
});
