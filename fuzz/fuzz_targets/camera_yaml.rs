//! A ROS camera_info YAML (the depth PNG folder's intrinsics).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = startrack::internals::io::depth::parse_camera_yaml(text);
    }
});
