//! ROS recordings: the storage-independent message store ([`bag`]) over rosbag2 MCAP
//! ([`mcap_read`]) and SQLite ([`sqlite3`]) storage, zstd-compressed or not ([`compressed`]), and
//! ROS 1 bags ([`ros1bag`]); CDR ([`cdr`]) and `sensor_msgs/PointCloud2` ([`pointcloud2`]); the
//! librealsense bag layout ([`realsense`]); the short lists of topics in "no such topic" errors
//! ([`topic_list`]). Writing: the message types startrack writes ([`msgs`], shared with the readers)
//! and one [`Recorder`](recorder::Recorder) trait with its MCAP ([`mcap_write`]) and `.db3`
//! ([`db3_write`]) storages.

pub mod bag;
pub mod cdr;
pub mod compressed;
pub mod db3_write;
pub mod depth_messages;
pub mod mcap_read;
pub mod mcap_records;
pub mod mcap_write;
pub mod msgs;
mod open;
pub mod pointcloud2;
pub mod realsense;
pub mod recorder;
pub mod ros1bag;
pub mod sqlite3;
pub mod topic_list;

pub use open::open_bag;
