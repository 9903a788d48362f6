//! PCD files (Point Cloud Library): the writer (binary, `x y z` F4 plus an optional `label` U1).

use std::io::Write;
use std::path::Path;

use crate::cloud::PointCloud;

/// Writes `cloud` as a binary PCD v0.7 (fields `x y z` F4, plus `label` U1 when the cloud has labels).
pub fn write_binary<W: Write>(w: &mut W, cloud: &PointCloud) -> std::io::Result<()> {
    let n = cloud.points.len();
    let labels = cloud.labels.as_deref().filter(|l| l.len() == n);
    let (fields, size, ty, count) = if labels.is_some() {
        ("x y z label", "4 4 4 1", "F F F U", "1 1 1 1")
    } else {
        ("x y z", "4 4 4", "F F F", "1 1 1")
    };
    write!(
        w,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {ty}\nCOUNT {count}\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )?;
    let stride = if labels.is_some() { 13 } else { 12 };
    let mut buf = Vec::with_capacity(n * stride);
    for (i, p) in cloud.points.iter().enumerate() {
        for c in p {
            buf.extend_from_slice(&c.to_le_bytes());
        }
        if let Some(l) = labels {
            buf.push(l[i]);
        }
    }
    w.write_all(&buf)
}

/// Writes `cloud` to a binary PCD file at `path`.
pub fn write_file(path: &Path, cloud: &PointCloud) -> Result<(), super::ReadError> {
    let file = std::fs::File::create(path).map_err(|e| super::ReadError::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    write_binary(&mut w, cloud)
        .and_then(|()| w.flush())
        .map_err(|e| super::ReadError::io(path, e))
}
