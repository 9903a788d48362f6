//! Live: startrack as a ROS 2 node on Zenoh. `startrack serve` subscribes to a
//! `sensor_msgs/msg/PointCloud2` topic (or a depth `sensor_msgs/msg/Image` and its
//! `sensor_msgs/msg/CameraInfo`), runs each frame through the [`Pipeline`](crate::Pipeline)
//! and publishes the tracks; `startrack replay` publishes a recording's frames as live PointCloud2
//! (or its depth images with their camera info).
//! Both speak rmw_zenoh, ROS 2's Zenoh middleware, so `ros2 topic echo` sees them (docs/live.md).
//!
//! Everything but the network is here and always built: the rmw_zenoh names and attachment
//! ([`rmw`]), the message types and their hashes ([`types`]), the messages ([`messages`]), depth
//! images paired with their camera info ([`pairing`]), the hand-over between receiving and
//! processing ([`queue`]) and one frame through the pipeline ([`serve`]). The Zenoh sessions
//! themselves (`transport`) need the cargo feature `zenoh`.

pub mod messages;
pub mod pairing;
pub mod queue;
pub mod rmw;
pub mod serve;
#[cfg(feature = "zenoh")]
pub mod transport;
pub mod types;

pub use messages::{OdometryMessage, PolygonMessage, Status};
pub use pairing::StampPairer;
pub use queue::{FrameQueue, QueueCounts, QueuePolicy};
pub use rmw::{Attachment, EndpointKind, NameError, Node, Qos, Topic};
pub use serve::{Published, ServeError, Server};
pub use types::RosType;

/// The topics `serve` publishes on.
pub mod topics {
    /// Each track, `nav_msgs/msg/Odometry` (the same as `track --mcap` writes).
    pub const TRACK: &str = crate::io::topics::TRACK;
    /// Each track's contour, `geometry_msgs/msg/PolygonStamped`.
    pub const CONTOUR: &str = crate::io::topics::CONTOUR;
    /// The once-a-second [`Status`](super::Status), JSON in a `std_msgs/msg/String`.
    pub const STATUS: &str = "/startrack/status";
}
