//! A folder of one 16-bit depth PNG (the input) with a valid camera_info YAML.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

const CAMERA_YAML: &str = "image_width: 4\nimage_height: 3\ncamera_name: fuzz\n\
camera_matrix:\n  rows: 3\n  cols: 3\n  data: [2.0, 0.0, 2.0, 0.0, 2.0, 1.5, 0.0, 0.0, 1.0]\n";

fuzz_target!(|data: &[u8]| {
    let png = common::temp_file("depth/000000.png", data);
    let dir = png.parent().expect("in a folder");
    std::fs::write(dir.join("camera_info.yaml"), CAMERA_YAML).expect("writable");
    common::read_frames(dir);
});
