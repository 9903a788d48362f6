//! Point clouds and frames: the data every stage passes along.
//!
//! A [`PointCloud`] stores points as `f32` triples in the frame of the sensor that produced them, with
//! an optional per-point label (the simulator marks robot points with 1) and an optional per-point
//! time (a scanning sensor fires its points one after another). A [`Frame`] is a cloud with its time
//! stamp.

/// A cloud of 3D points in one frame, optionally labelled point by point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Finite points, in metres.
    pub points: Vec<[f32; 3]>,
    /// One label per point when present (`labels.len() == points.len()`); 1 = robot in simulator output.
    pub labels: Option<Vec<u8>>,
    /// `(width, height)` of the source when it was organized (height > 1), before invalid points were
    /// dropped; `None` for an unorganized source.
    pub organized: Option<(u32, u32)>,
    /// Each point's time, in seconds after the frame's stamp (negative before it), when the source
    /// gives one (`times.len() == points.len()`): the Cube 1 fires one pulse at a time over 0.23 s,
    /// so a moving robot's points were taken at different places. The tracker moves them to where
    /// the robot was at the stamp (docs/tracker.md, "Points taken over a scan").
    pub times: Option<Vec<f32>>,
}

impl PointCloud {
    /// An unorganized, unlabelled cloud of these points.
    pub fn from_points(points: Vec<[f32; 3]>) -> Self {
        Self {
            points,
            labels: None,
            organized: None,
            times: None,
        }
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cloud holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Empties the cloud, keeping its allocations for reuse.
    pub fn clear(&mut self) {
        self.points.clear();
        if let Some(labels) = &mut self.labels {
            labels.clear();
        }
        if let Some(times) = &mut self.times {
            times.clear();
        }
        self.organized = None;
    }
}

/// One sensor frame: a cloud and the time it was taken.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    /// Time stamp in seconds (the recording's clock; the simulator starts at 0).
    pub stamp_s: f64,
    /// The points, in the sensor frame.
    pub cloud: PointCloud,
}
