//! A URDF robot description: the model, then the quantities the detector derives from it.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(robot) = startrack::RobotModel::from_urdf_str(text, std::path::Path::new("fuzz.urdf"))
    {
        let _ = robot.bounds();
        let _ = robot.box_edges();
        let _ = robot.footprint(16);
        let _ = robot.footprint_inner_radius_m();
        let _ = robot.footprint_min_width_m();
    }
});
