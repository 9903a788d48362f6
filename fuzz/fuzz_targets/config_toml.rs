//! A configuration file over each sensor's preset, validated; a valid one builds the pipeline.
#![no_main]
use libfuzzer_sys::fuzz_target;
use startrack::{Config, Sensor};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for sensor in [Sensor::Cube1, Sensor::D435i] {
        if let Ok(config) = Config::preset_with_overrides(sensor, text)
            && config.validate().is_ok()
        {
            let _ = config.to_toml();
            let _ = startrack::Pipeline::new(&config, &startrack::RobotModel::turtlebot4());
        }
    }
});
