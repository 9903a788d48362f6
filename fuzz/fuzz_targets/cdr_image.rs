//! sensor_msgs/CameraInfo and sensor_msgs/Image (16UC1 / 32FC1 depth), CDR or ROS 1: the first
//! byte chooses the encoding, the next two the CameraInfo's length; the rest is the Image. Each is
//! parsed; when both parse, the image is deprojected with the camera.
#![no_main]
use libfuzzer_sys::fuzz_target;
use startrack::PointCloud;
use startrack::internals::io::cdr::Encoding;
use startrack::internals::io::depth::{CameraModel, DepthImage};

fuzz_target!(|data: &[u8]| {
    let Some((&[kind, l0, l1], rest)) = data.split_first_chunk::<3>() else {
        return;
    };
    let encoding = if kind & 1 == 0 {
        Encoding::Cdr
    } else {
        Encoding::Ros1
    };
    let split = usize::from(u16::from_le_bytes([l0, l1])).min(rest.len());
    let (info, image) = rest.split_at(split);
    let camera = CameraModel::parse_camera_info(info, encoding);
    let image = DepthImage::parse(image, encoding);
    if let (Ok(mut camera), Ok(image)) = (camera, image) {
        let mut cloud = PointCloud::default();
        let _ = camera.deproject(&image, &mut cloud);
    }
});
