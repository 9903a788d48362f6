//! Cloud files: PCD (with its LZF decompressor), PLY, and folders of such frames with their
//! `timestamps.csv`.

pub mod cube_csv;
pub mod frames;
pub mod lzf;
pub mod pcd;
pub mod ply;

pub use frames::{FramesDir, SingleFile, StampRow, is_cloud_file, write_timestamps};
