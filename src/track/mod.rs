//! The GP star-convex extended object tracker (paper section 3.2, `GP_EOT.md`).

mod config;

pub use config::TrackerConfig;
