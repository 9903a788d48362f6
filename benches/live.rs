//! What `serve` adds to the pipeline per frame, without the network: decoding the received
//! message into the frame buffer (a PointCloud2 as `replay` sends it, or a depth Image with its
//! CameraInfo) and encoding the frame's tracks for publication (docs/live.md, "Cost"). Simulated
//! frames: a Cube 1 scan and a D435i 848×480 frame with the robot in view.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use startrack::live::Server;
use startrack::live::messages::{encode_camera_info, encode_cloud, encode_depth_image};
use startrack::sim::{self, Scenario, Trajectory};
use startrack::{Config, Frame, RobotModel, Sensor};

/// The last frame of a short simulated run (the robot in view); with `organized`, a D435i frame
/// keeps its invalid pixels as NaN (a full grid, to make a depth image of).
fn frame(sensor: Sensor, organized: bool) -> Frame {
    let mut scenario = Scenario {
        duration_s: 0.5,
        ..Scenario::preset(sensor, Trajectory::straight())
    };
    scenario.stereo.organized = organized;
    sim::run(&scenario)
        .expect("a preset scenario runs")
        .last()
        .expect("a run of 0.5 s has frames")
        .0
}

fn server(sensor: Sensor) -> Server {
    Server::new(&Config::preset(sensor), &RobotModel::turtlebot4(), "floor")
        .expect("the preset configures a tracker")
}

fn bench_serve(c: &mut Criterion) {
    for (name, sensor) in [("cube1", Sensor::Cube1), ("d435i", Sensor::D435i)] {
        let f = frame(sensor, false);
        let payload = encode_cloud(f.stamp_s, "sensor", &f.cloud);
        eprintln!(
            "{name}: {} points, a PointCloud2 of {} bytes",
            f.cloud.len(),
            payload.len()
        );
        let mut s = server(sensor);
        // The floor: the payload's bytes copied once into a reused buffer.
        let mut copy = Vec::with_capacity(payload.len());
        c.bench_function(&format!("baseline_copy_{name}_payload"), |b| {
            b.iter(|| {
                copy.clear();
                copy.extend_from_slice(black_box(&payload));
            })
        });
        c.bench_function(&format!("serve_decode_{name}_pointcloud2"), |b| {
            b.iter(|| {
                s.decode(black_box(&payload))
                    .expect("a valid cloud")
                    .cloud
                    .len()
            })
        });
        // As a driver sends it: no label field (x y z only, point_step 12).
        let unlabelled = startrack::PointCloud::from_points(f.cloud.points.clone());
        let payload = encode_cloud(f.stamp_s, "sensor", &unlabelled);
        c.bench_function(
            &format!("serve_decode_{name}_pointcloud2_unlabelled"),
            |b| {
                b.iter(|| {
                    s.decode(black_box(&payload))
                        .expect("a valid cloud")
                        .cloud
                        .len()
                })
            },
        );
    }

    let f = frame(Sensor::D435i, true);
    let (width, depth) = startrack::io::depth_image_mm(&f.cloud).expect("an organized frame");
    let m = Scenario::preset(Sensor::D435i, Trajectory::straight()).stereo;
    let image = encode_depth_image(f.stamp_s, "camera", width, &depth);
    eprintln!(
        "d435i depth: {width}x{} pixels, {} valid, an Image of {} bytes",
        depth.len() / width as usize,
        depth.iter().filter(|&&d| d > 0).count(),
        image.len()
    );
    let info = encode_camera_info(
        f.stamp_s,
        "camera",
        (m.width_px, m.height_px),
        [m.fx_px, m.fy_px, m.cx_px, m.cy_px],
    );
    let mut s = server(Sensor::D435i);
    c.bench_function("serve_decode_d435i_depth_image", |b| {
        b.iter(|| {
            s.decode_depth(black_box(&image), black_box(&info))
                .expect("a valid depth image")
                .cloud
                .len()
        })
    });

    // Encoding a frame's track: a Cube 1 run until the track is reported.
    let scenario = Scenario {
        duration_s: 2.0,
        ..Scenario::preset(Sensor::Cube1, Trajectory::straight())
    };
    let mut s = server(Sensor::Cube1);
    let mut last = None;
    for (frame, _) in sim::run(&scenario).expect("a preset scenario runs") {
        let payload = encode_cloud(frame.stamp_s, "lidar", &frame.cloud);
        s.decode(&payload).expect("a valid cloud");
        last = Some(s.step().expect("the pipeline takes the frame"));
    }
    let output = last.expect("frames");
    assert_eq!(s.encode(&output).len(), 1, "the track is reported");
    c.bench_function("serve_encode_one_track", |b| {
        b.iter(|| s.encode(black_box(&output)))
    });
}

criterion_group!(benches, bench_serve);
criterion_main!(benches);
