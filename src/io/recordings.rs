//! Recordings: ROS 2 bags (MCAP, SQLite), ROS 1 bags, Blickfeld .bfpc, depth images (to be written).

use std::path::Path;

use super::{FrameSource, OpenOptions, ReadError};

/// Opens `path` when it is a recording this module reads; `Ok(None)` when it is not one.
pub(crate) fn open(
    path: &Path,
    options: &OpenOptions,
) -> Result<Option<Box<dyn FrameSource>>, ReadError> {
    let _ = (path, options);
    Ok(None)
}
