//! The integration tests, one crate with a module per area: one library link and one test binary
//! instead of one per file, which is what dominates building the tests on two cores. Run one area
//! with `cargo test --release --test integration quality::`.

mod bank;
mod cli;
mod config_table;
mod detect;
mod eval;
mod fusion;
mod fuzz_regressions;
mod io_bags;
mod io_compressed;
mod io_cube_csv;
mod io_pcl;
mod layers;
#[cfg(feature = "zenoh")]
mod live;
mod mcap_lies;
mod memory;
mod multi_robot;
mod peers;
mod person;
mod quality;
mod range_eps;
mod robots;
mod shape;
mod silhouette;
mod sim;
mod soak;
mod soak_pipeline;
mod threads;
mod track;
mod truth_odometry;
