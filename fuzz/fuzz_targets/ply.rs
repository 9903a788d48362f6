//! PLY (ascii, binary little and big endian) from bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = startrack::internals::io::ply::read_ply_bytes(data, std::path::Path::new("fuzz.ply"));
});
