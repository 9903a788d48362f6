//! Cloud files: PCD (with its LZF decompressor), PLY, and folders of such frames.

pub mod frames;
mod lzf;
pub mod pcd;
pub mod ply;

pub use frames::{FramesDir, SingleFile, is_cloud_file};
