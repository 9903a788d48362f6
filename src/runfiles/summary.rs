//! `summary.json` (docs/design.md, "Files the tool writes"): the run's counts, per-stage latencies,
//! fitted ground plane and configuration. [`Summary`] is what `track` writes and what
//! [`read_summary`] gives back.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::{FileError, WriteError};
use crate::config::Config;

/// A stage's latency over a run, in milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencyStats {
    pub median: f64,
    pub p95: f64,
}

impl LatencyStats {
    /// The median and 95th percentile (nearest rank) of per-frame samples; zeros when there are none.
    pub fn of_samples(samples_ms: &mut [f64]) -> Self {
        if samples_ms.is_empty() {
            return Self {
                median: 0.0,
                p95: 0.0,
            };
        }
        samples_ms.sort_by(f64::total_cmp);
        let at = |q: f64| samples_ms[((samples_ms.len() - 1) as f64 * q).round() as usize];
        Self {
            median: at(0.5),
            p95: at(0.95),
        }
    }
}

/// What `summary.json` holds. Read back, a key the file lacks is `None` (or an empty map), and
/// `config` is not read (evaluation needs the counts and latencies only).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Summary {
    pub frames: Option<usize>,
    pub detected_frames: Option<usize>,
    /// Detected frames / frames: how the paper counts its 98 % / 91 % (no truth needed).
    pub detected_fraction: Option<f64>,
    /// `latency_ms`: per stage (`read`, `detect`, `track`, `write`) and `total` (detect + track),
    /// sorted by stage name.
    pub latency_ms: BTreeMap<String, LatencyStats>,
    /// The fitted ground plane `[a, b, c, d]` in the sensor frame.
    pub ground_plane: Option<[f64; 4]>,
    /// The full configuration used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub config: Option<Config>,
}

impl Summary {
    /// The median total latency per frame, when the file gives a `total`.
    pub fn ms_per_frame(&self) -> Option<f64> {
        self.latency_ms.get("total").map(|s| s.median)
    }

    /// Writes the summary as pretty-printed JSON.
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| WriteError {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
        std::fs::write(path, text + "\n").map_err(|source| WriteError {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Reads `summary.json`.
pub fn read_summary(path: &Path) -> Result<Summary, FileError> {
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_summary(&text, path)
}

/// Parses `summary.json` text; `path` names it in errors. `latency_ms` must be an object of
/// `{ "median": ms, "p95": ms }` objects when present.
pub fn parse_summary(text: &str, path: &Path) -> Result<Summary, FileError> {
    let invalid = |message: String| FileError::Summary {
        path: path.to_path_buf(),
        message,
    };
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|source| FileError::Json {
            path: path.to_path_buf(),
            source,
        })?;
    let obj = value
        .as_object()
        .ok_or_else(|| invalid("the top level is not an object".into()))?;
    let count = |key: &str| -> Result<Option<usize>, FileError> {
        match obj.get(key) {
            None | Some(serde_json::Value::Null) => Ok(None),
            Some(v) => v
                .as_u64()
                .map(|n| Some(n as usize))
                .ok_or_else(|| invalid(format!("`{key}` is not a non-negative integer: {v}"))),
        }
    };
    let mut summary = Summary {
        frames: count("frames")?,
        detected_frames: count("detected_frames")?,
        detected_fraction: match obj.get("detected_fraction") {
            None | Some(serde_json::Value::Null) => None,
            Some(v) => Some(
                v.as_f64()
                    .ok_or_else(|| invalid(format!("`detected_fraction` is not a number: {v}")))?,
            ),
        },
        latency_ms: BTreeMap::new(),
        ground_plane: match obj.get("ground_plane") {
            None | Some(serde_json::Value::Null) => None,
            Some(v) => Some(
                serde_json::from_value::<[f64; 4]>(v.clone())
                    .map_err(|_| invalid(format!("`ground_plane` is not four numbers: {v}")))?,
            ),
        },
        config: None,
    };
    if let Some(latency) = obj.get("latency_ms") {
        let stages = latency
            .as_object()
            .ok_or_else(|| invalid("`latency_ms` is not an object".into()))?;
        for (stage, stats) in stages {
            let get = |key: &str| {
                stats
                    .get(key)
                    .and_then(serde_json::Value::as_f64)
                    .ok_or_else(|| {
                        invalid(format!(
                            "`latency_ms.{stage}.{key}` is missing or not a number"
                        ))
                    })
            };
            summary.latency_ms.insert(
                stage.clone(),
                LatencyStats {
                    median: get("median")?,
                    p95: get("p95")?,
                },
            );
        }
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_latency_and_total() {
        let s = parse_summary(
            r#"{"frames": 10, "detected_frames": 9, "detected_fraction": 0.9,
                "latency_ms": {"detect": {"median": 1.5, "p95": 2.0},
                               "total": {"median": 1.75, "p95": 2.5}}, "config": {}}"#,
            Path::new("summary.json"),
        )
        .unwrap();
        assert_eq!(s.frames, Some(10));
        assert_eq!(s.ms_per_frame(), Some(1.75));
        assert_eq!(s.latency_ms["detect"].p95, 2.0);
        let e = parse_summary(
            r#"{"latency_ms": {"detect": {"median": "x"}}}"#,
            Path::new("s.json"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("s.json") && e.contains("latency_ms.detect.median"),
            "{e}"
        );
    }

    #[test]
    fn what_is_written_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("summary.json");
        let mut samples = [3.0, 1.0, 2.0];
        let written = Summary {
            frames: Some(3),
            detected_frames: Some(2),
            detected_fraction: Some(2.0 / 3.0),
            latency_ms: [("total".to_string(), LatencyStats::of_samples(&mut samples))].into(),
            ground_plane: Some([0.0, -1.0, 0.0, 0.5]),
            config: Some(Config::preset(crate::config::Sensor::Cube1)),
        };
        written.write(&path).unwrap();
        let read = read_summary(&path).unwrap();
        assert_eq!(
            read.latency_ms["total"],
            LatencyStats {
                median: 2.0,
                p95: 3.0
            }
        );
        assert_eq!(
            Summary {
                config: None,
                ..written
            },
            read
        );
    }
}
