//! PCD (ascii, binary, binary_compressed) from bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = startrack::internals::io::pcd::read_pcd_bytes(data, std::path::Path::new("fuzz.pcd"));
});
