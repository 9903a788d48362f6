//! sensor_msgs/PointCloud2, CDR or ROS 1 serialisation (the first byte chooses), decoded.
#![no_main]
use libfuzzer_sys::fuzz_target;
use startrack::PointCloud;
use startrack::internals::io::cdr::Encoding;
use startrack::internals::io::pointcloud2::PointCloud2;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, msg)) = data.split_first() else {
        return;
    };
    let encoding = if kind & 1 == 0 {
        Encoding::Cdr
    } else {
        Encoding::Ros1
    };
    if let Ok(cloud) = PointCloud2::parse(msg, encoding) {
        let _ = cloud.fields_summary();
        let mut out = PointCloud::default();
        let _ = cloud.decode_into(&mut out);
    }
});
