//! PCD files (Point Cloud Library): the reader (PCD v0.5–v0.7, ascii, binary and binary_compressed)
//! and the writer (binary, `x y z` F4 plus an optional `label` U1 and an optional `time` F4).
//!
//! The reader takes the file's bytes and gives a [`PcdCloud`]: the finite points as a [`PointCloud`]
//! (with `label` when the file has one, `time` — seconds after the frame's stamp — when it has one,
//! organized when HEIGHT > 1) and the number of non-finite points it dropped. A kept point whose
//! `time` is not finite is an error naming the file and the point: a cloud with times for some
//! points only cannot be moved to its stamp, and a time the sensor did not give is not ours to make
//! up (a dropped point's `time` is not looked at). It follows PCL's `pcd_io.cpp` layout: binary data is point after point, binary_compressed
//! data is one LZF block holding field after field. Every size the header claims is checked against the
//! bytes that are really there before anything is allocated.

use std::io::{Read, Write};
use std::path::Path;

use super::lzf;
use crate::cloud::PointCloud;
use crate::io::ReadError;

mod header;

use header::bytes4;
pub use header::{FieldType, PcdEncoding, PcdField, PcdHeader, read_header};

/// A PCD file read into memory.
#[derive(Debug, Clone, PartialEq)]
pub struct PcdCloud {
    /// The finite points; `labels` when the file has a `label` field; `times` when it has a `time`
    /// field; `organized` when HEIGHT > 1.
    pub cloud: PointCloud,
    /// Points dropped because x, y or z was not finite (NaN marks invalid pixels in organized clouds).
    pub dropped_non_finite: usize,
    pub header: PcdHeader,
}

/// Where one field's values are in the decoded data: value `i` starts at `base + i * step`.
#[derive(Debug, Clone, Copy)]
struct Column {
    base: usize,
    step: usize,
    ty: FieldType,
}

impl Column {
    fn f64_at(self, data: &[u8], i: usize) -> f64 {
        self.ty.read_f64(&data[self.base + i * self.step..])
    }
}

/// The columns the reader takes: x, y, z, and `label` and `time` when the file has them.
#[derive(Debug, Clone, Copy)]
struct Columns {
    xyz: [Column; 3],
    label: Option<Column>,
    time: Option<Column>,
}

/// Reads the PCD file at `path`.
///
/// Binary files are streamed through a small buffer straight into the cloud (one large allocation,
/// not two); the other encodings are read whole.
pub fn read_pcd_file(path: &Path) -> Result<PcdCloud, ReadError> {
    let io = |e| ReadError::io(path, e);
    let mut file = std::fs::File::open(path).map_err(io)?;
    let file_len = file.metadata().map_err(io)?.len();
    let mut buf = Vec::with_capacity(STREAM_BLOCK_BYTES);
    (&mut file)
        .take(STREAM_BLOCK_BYTES as u64)
        .read_to_end(&mut buf)
        .map_err(io)?;
    let whole_file = buf.len() as u64 >= file_len;
    let header = match read_header(&buf, path) {
        // The DATA line ends inside the buffer (a cut `DATA binary_compressed` must not pass).
        Ok(h)
            if h.encoding == PcdEncoding::Binary && buf.get(h.data_offset - 1) == Some(&b'\n') =>
        {
            h
        }
        Err(e) if whole_file => return Err(e),
        _ => {
            file.read_to_end(&mut buf).map_err(io)?;
            return read_pcd_bytes(&buf, path);
        }
    };
    let need = data_size(&header, path)?;
    let present = file_len.saturating_sub(header.data_offset as u64);
    if need as u64 > present {
        return Err(truncated_binary(&header, need, present, path));
    }
    let mut cloud = PointCloud::default();
    cloud.points.reserve_exact(header.points);
    let columns = aos_columns(&header);
    let block_points = (STREAM_BLOCK_BYTES / header.point_size).max(1);
    buf.drain(..header.data_offset);
    let mut left = header.points;
    let mut non_finite = false;
    while left > 0 {
        let whole = (buf.len() / header.point_size).min(left);
        let used = whole * header.point_size;
        non_finite |= decode_columns(whole, header.point_size, &buf[..used], columns, &mut cloud);
        left -= whole;
        buf.drain(..used);
        let want = left.min(block_points) * header.point_size;
        if want > buf.len() {
            let start = buf.len();
            buf.resize(want, 0);
            file.read_exact(&mut buf[start..]).map_err(io)?;
        }
    }
    check_times(&cloud, path)?;
    let dropped_non_finite = if non_finite {
        drop_non_finite(&mut cloud)
    } else {
        0
    };
    if header.height > 1 {
        cloud.organized = Some((header.width, header.height));
    }
    Ok(PcdCloud {
        cloud,
        dropped_non_finite,
        header,
    })
}

/// The buffer size for streaming binary data from a file (below glibc's mmap threshold).
const STREAM_BLOCK_BYTES: usize = 64 * 1024;

fn truncated_binary(header: &PcdHeader, need: usize, present: u64, path: &Path) -> ReadError {
    ReadError::malformed(
        path,
        format!("byte {}", header.data_offset),
        format!(
            "binary data truncated: {} points x {} bytes = {need} bytes declared, {present} present",
            header.points, header.point_size
        ),
    )
}

/// Reads a PCD file from its bytes; `path` names it in errors.
///
/// Non-finite points are dropped and counted; a `label` field of any type becomes
/// [`PointCloud::labels`] (values saturated to 0..=255), a `time` field of any type
/// [`PointCloud::times`] (seconds after the frame's stamp; not finite on a kept point is an error).
///
/// ```
/// let text = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\nnan 0 0\n";
/// let pcd = startrack::internals::io::pcd::read_pcd_bytes(text, "a.pcd".as_ref()).unwrap();
/// assert_eq!(pcd.cloud.points, vec![[1.0, 2.0, 3.0]]);
/// assert_eq!(pcd.dropped_non_finite, 1);
/// ```
pub fn read_pcd_bytes(bytes: &[u8], path: &Path) -> Result<PcdCloud, ReadError> {
    let header = read_header(bytes, path)?;
    let data = &bytes[header.data_offset..];
    let mut cloud = PointCloud::default();
    let dropped_non_finite = match header.encoding {
        PcdEncoding::Ascii => decode_ascii(&header, data, path, &mut cloud)?,
        PcdEncoding::Binary => {
            let need = data_size(&header, path)?;
            if need > data.len() {
                return Err(truncated_binary(&header, need, data.len() as u64, path));
            }
            let columns = aos_columns(&header);
            let non_finite =
                decode_columns(header.points, header.point_size, data, columns, &mut cloud);
            check_times(&cloud, path)?;
            if non_finite {
                drop_non_finite(&mut cloud)
            } else {
                0
            }
        }
        PcdEncoding::BinaryCompressed => {
            let raw = decompress(&header, data, path)?;
            let columns = soa_columns(&header);
            let non_finite =
                decode_columns(header.points, header.point_size, &raw, columns, &mut cloud);
            check_times(&cloud, path)?;
            if non_finite {
                drop_non_finite(&mut cloud)
            } else {
                0
            }
        }
    };
    if header.height > 1 {
        cloud.organized = Some((header.width, header.height));
    }
    Ok(PcdCloud {
        cloud,
        dropped_non_finite,
        header,
    })
}

/// points × point_size, the size of the data in bytes (binary, and binary_compressed once decompressed).
fn data_size(header: &PcdHeader, path: &Path) -> Result<usize, ReadError> {
    header.points.checked_mul(header.point_size).ok_or_else(|| {
        ReadError::malformed(
            path,
            "header",
            format!(
                "{} points x {} bytes overflows",
                header.points, header.point_size
            ),
        )
    })
}

/// Where x, y, z, label and time are in point-after-point data.
fn aos_columns(header: &PcdHeader) -> Columns {
    let column = |k: usize| Column {
        base: header.offset(k),
        step: header.point_size,
        ty: header.fields[k].ty,
    };
    Columns {
        xyz: header.xyz.map(column),
        label: header.label.map(column),
        time: header.time.map(column),
    }
}

/// Where x, y, z, label and time are in field-after-field data (binary_compressed).
fn soa_columns(header: &PcdHeader) -> Columns {
    let column = |k: usize| Column {
        base: header.offset(k) * header.points,
        step: header.fields[k].ty.size(),
        ty: header.fields[k].ty,
    };
    Columns {
        xyz: header.xyz.map(column),
        label: header.label.map(column),
        time: header.time.map(column),
    }
}

/// Appends the `n` points of `data` (and their labels and times) to `cloud`, finite or not; true
/// when one of them is not finite.
fn decode_columns(
    n: usize,
    point_size: usize,
    data: &[u8],
    Columns { xyz, label, time }: Columns,
    cloud: &mut PointCloud,
) -> bool {
    let mut non_finite = false;
    let f32_le = |b: &[u8]| f32::from_le_bytes(bytes4(b));
    // Every point is decoded, then the non-finite ones removed in one pass: the decoding loops have
    // exact lengths, so they run without per-point capacity checks.
    let [cx, cy, cz] = xyz;
    if xyz
        .iter()
        .all(|c| c.ty == FieldType::F32 && c.step == point_size)
    {
        // The fast path of binary files: point after point, three f32 at fixed offsets.
        let [ox, oy, oz] = xyz.map(|c| c.base);
        let points = data.chunks_exact(point_size).take(n);
        cloud.points.extend(points.map(|b| {
            let p = [f32_le(&b[ox..]), f32_le(&b[oy..]), f32_le(&b[oz..])];
            non_finite |= !is_finite(&p);
            p
        }));
    } else if xyz.iter().all(|c| c.ty == FieldType::F32 && c.step == 4) {
        // The fast path of binary_compressed files: three f32 blocks walked in step.
        let [xs, ys, zs] = xyz.map(|c| data[c.base..c.base + 4 * n].chunks_exact(4));
        let points = xs.zip(ys).zip(zs);
        cloud.points.extend(points.map(|((x, y), z)| {
            let p = [f32_le(x), f32_le(y), f32_le(z)];
            non_finite |= !is_finite(&p);
            p
        }));
    } else {
        let at = |c: Column, i: usize| c.f64_at(data, i) as f32;
        cloud.points.extend((0..n).map(|i| {
            let p = [at(cx, i), at(cy, i), at(cz, i)];
            non_finite |= !is_finite(&p);
            p
        }));
    }
    if let Some(c) = label {
        let labels = cloud.labels.get_or_insert_with(Vec::new);
        labels.extend((0..n).map(|i| saturate_label(c.f64_at(data, i))));
    }
    if let Some(c) = time {
        let times = cloud.times.get_or_insert_with(Vec::new);
        if c.ty == FieldType::F32 {
            times.extend((0..n).map(|i| f32_le(&data[c.base + i * c.step..])));
        } else {
            times.extend((0..n).map(|i| c.f64_at(data, i) as f32));
        }
    }
    non_finite
}

/// Checks that every point with finite coordinates has a finite time (before the non-finite
/// points are dropped, so that the index is the point's in the file).
fn check_times(cloud: &PointCloud, path: &Path) -> Result<(), ReadError> {
    let Some(times) = &cloud.times else {
        return Ok(());
    };
    let bad = cloud
        .points
        .iter()
        .zip(times)
        .position(|(p, t)| is_finite(p) && !t.is_finite());
    match bad {
        None => Ok(()),
        Some(i) => Err(bad_time(path, format!("point {i}"), times[i])),
    }
}

fn bad_time(path: &Path, at: String, t: f32) -> ReadError {
    ReadError::malformed(
        path,
        at,
        format!(
            "field time is {t} for a point with finite x y z (expected seconds after the frame's stamp)"
        ),
    )
}

fn is_finite(p: &[f32; 3]) -> bool {
    // Non-short-circuiting: branch-free in the decoding loops.
    p[0].is_finite() & p[1].is_finite() & p[2].is_finite()
}

/// Removes the points with a non-finite coordinate (and their labels and times); returns how many.
fn drop_non_finite(cloud: &mut PointCloud) -> usize {
    let before = cloud.points.len();
    let finite = cloud.points.iter().filter(|p| is_finite(p)).count();
    if finite == before {
        return 0;
    }
    if let Some(labels) = &mut cloud.labels {
        let mut points = cloud.points.iter();
        labels.retain(|_| points.next().is_some_and(is_finite));
    }
    if let Some(times) = &mut cloud.times {
        let mut points = cloud.points.iter();
        times.retain(|_| points.next().is_some_and(is_finite));
    }
    cloud.points.retain(is_finite);
    before - finite
}

/// A label value as u8: clamped to 0..=255 (NaN becomes 0), so large PCL labels stay non-robot.
fn saturate_label(v: f64) -> u8 {
    v.round() as u8
}

/// Decompresses binary_compressed data, checking its size fields against the header and the file.
fn decompress(header: &PcdHeader, data: &[u8], path: &Path) -> Result<Vec<u8>, ReadError> {
    let at = |k: usize| format!("byte {}", header.data_offset + k);
    let expected = data_size(header, path)?;
    if data.is_empty() && expected == 0 {
        return Ok(Vec::new());
    }
    let (Some(c), Some(u)) = (data.get(0..4), data.get(4..8)) else {
        return Err(ReadError::malformed(
            path,
            at(0),
            "binary_compressed data truncated: the 8-byte size prefix is missing",
        ));
    };
    let compressed = u32::from_le_bytes(bytes4(c)) as usize;
    let uncompressed = u32::from_le_bytes(bytes4(u)) as usize;
    let body = &data[8..];
    if compressed > body.len() {
        return Err(ReadError::malformed(
            path,
            at(0),
            format!(
                "binary_compressed data truncated: {compressed} compressed bytes declared, {} present",
                body.len()
            ),
        ));
    }
    if uncompressed != expected {
        return Err(ReadError::malformed(
            path,
            at(4),
            format!(
                "uncompressed size {uncompressed} is not {} points x {} bytes = {expected}",
                header.points, header.point_size
            ),
        ));
    }
    if expected > compressed.saturating_mul(lzf::MAX_RATIO) {
        return Err(ReadError::malformed(
            path,
            at(4),
            format!(
                "uncompressed size {expected} cannot come from {compressed} LZF bytes (at most {}x)",
                lzf::MAX_RATIO
            ),
        ));
    }
    let mut out = Vec::new();
    lzf::decompress_into(&body[..compressed], expected, &mut out).map_err(|e| {
        ReadError::malformed(
            path,
            at(8),
            format!("corrupt LZF data in binary_compressed block: {e}"),
        )
    })?;
    Ok(out)
}

/// Decodes ascii data (one point per line) into `cloud`; returns the non-finite count.
fn decode_ascii(
    header: &PcdHeader,
    data: &[u8],
    path: &Path,
    cloud: &mut PointCloud,
) -> Result<usize, ReadError> {
    let values_per_point: usize = header.fields.iter().map(|f| f.count).sum();
    let token = |k: usize| header.fields[..k].iter().map(|f| f.count).sum::<usize>();
    let [tx, ty, tz] = header.xyz.map(token);
    let tl = header.label.map(token);
    let tt = header.time.map(token);
    // Each value takes at least two bytes (a digit and a separator): bounds the allocation.
    let n = header
        .points
        .min(data.len() / values_per_point.saturating_mul(2) + 1);
    cloud.points.reserve_exact(n);
    let mut labels = tl.map(|_| Vec::with_capacity(n));
    let mut times = tt.map(|_| Vec::with_capacity(n));
    let mut dropped = 0;
    let mut found = 0;
    for (k, line) in data.split(|&b| b == b'\n').enumerate() {
        let at = || format!("line {}", header.header_lines + k + 1);
        let line = std::str::from_utf8(line)
            .map_err(|_| ReadError::malformed(path, at(), "ascii data is not text"))?;
        if line.trim().is_empty() {
            continue;
        }
        if found == header.points {
            return Err(ReadError::malformed(
                path,
                at(),
                format!("more data lines than the {} points declared", header.points),
            ));
        }
        found += 1;
        let mut p = [0.0f32; 3];
        let mut label = 0.0;
        let mut time = 0.0;
        let mut count = 0;
        for (t, word) in line.split_ascii_whitespace().enumerate() {
            count += 1;
            let slot = if t == tx {
                Some(0)
            } else if t == ty {
                Some(1)
            } else if t == tz {
                Some(2)
            } else if Some(t) == tl {
                Some(3)
            } else if Some(t) == tt {
                Some(4)
            } else {
                None
            };
            if let Some(slot) = slot {
                let v: f64 = word.parse().map_err(|_| {
                    ReadError::malformed(path, at(), format!("value `{word}` is not a number"))
                })?;
                match slot {
                    3 => label = v,
                    4 => time = v as f32,
                    s => p[s] = v as f32,
                }
            }
        }
        if count != values_per_point {
            return Err(ReadError::malformed(
                path,
                at(),
                format!("{count} values, expected {values_per_point}"),
            ));
        }
        if !p.iter().all(|v| v.is_finite()) {
            dropped += 1;
            continue;
        }
        cloud.points.push(p);
        if let Some(labels) = &mut labels {
            labels.push(saturate_label(label));
        }
        if let Some(times) = &mut times {
            if !time.is_finite() {
                return Err(bad_time(path, at(), time));
            }
            times.push(time);
        }
    }
    if found != header.points {
        return Err(ReadError::malformed(
            path,
            "end of file",
            format!(
                "ascii data truncated: {} points declared, {found} found",
                header.points
            ),
        ));
    }
    cloud.labels = labels;
    cloud.times = times;
    Ok(dropped)
}

/// Writes `cloud` as a binary PCD v0.7: fields `x y z` F4, then `label` U1 when the cloud has labels,
/// then `time` F4 (seconds after the frame's stamp) when it has times.
pub fn write_binary<W: Write>(w: &mut W, cloud: &PointCloud) -> std::io::Result<()> {
    let n = cloud.points.len();
    let labels = cloud.labels.as_deref().filter(|l| l.len() == n);
    let times = cloud.times.as_deref().filter(|t| t.len() == n);
    let (mut fields, mut size, mut ty, mut count) = (
        String::from("x y z"),
        String::from("4 4 4"),
        String::from("F F F"),
        String::from("1 1 1"),
    );
    let mut stride = 12;
    for (present, name, bytes, letter) in [
        (labels.is_some(), "label", 1, 'U'),
        (times.is_some(), "time", 4, 'F'),
    ] {
        if present {
            fields += &format!(" {name}");
            size += &format!(" {bytes}");
            ty += &format!(" {letter}");
            count += " 1";
            stride += bytes;
        }
    }
    write!(
        w,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {ty}\nCOUNT {count}\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )?;
    let mut buf = Vec::with_capacity(n * stride);
    for (i, p) in cloud.points.iter().enumerate() {
        for c in p {
            buf.extend_from_slice(&c.to_le_bytes());
        }
        if let Some(l) = labels {
            buf.push(l[i]);
        }
        if let Some(t) = times {
            buf.extend_from_slice(&t[i].to_le_bytes());
        }
    }
    w.write_all(&buf)
}

/// Writes `cloud` to a binary PCD file at `path`.
pub fn write_file(path: &Path, cloud: &PointCloud) -> Result<(), ReadError> {
    let file = std::fs::File::create(path).map_err(|e| ReadError::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    write_binary(&mut w, cloud)
        .and_then(|()| w.flush())
        .map_err(|e| ReadError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> &'static Path {
        Path::new("t.pcd")
    }

    /// A v0.7 header with these FIELDS/SIZE/TYPE/COUNT lines, WIDTH × HEIGHT points and DATA.
    fn header(
        fields: &str,
        size: &str,
        ty: &str,
        count: &str,
        w: u64,
        h: u64,
        data: &str,
    ) -> String {
        format!(
            "# .PCD v0.7\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {ty}\nCOUNT {count}\nWIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {data}\n",
            w * h
        )
    }

    /// An LZF stream of literal runs only (valid, if not small).
    fn lzf_literals(data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        for chunk in data.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
        out
    }

    fn compressed(head: &str, raw: &[u8]) -> Vec<u8> {
        let lzf = lzf_literals(raw);
        let mut file = head.as_bytes().to_vec();
        file.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
        file.extend_from_slice(&(raw.len() as u32).to_le_bytes());
        file.extend_from_slice(&lzf);
        file
    }

    fn error_text(bytes: &[u8]) -> String {
        match read_pcd_bytes(bytes, path()) {
            Ok(pcd) => panic!("expected an error, read {} points", pcd.cloud.len()),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn empty_cloud_in_every_encoding() {
        for data in ["ascii", "binary", "binary_compressed"] {
            let text = header("x y z", "4 4 4", "F F F", "1 1 1", 0, 1, data);
            let pcd = read_pcd_bytes(text.as_bytes(), path()).unwrap();
            assert!(pcd.cloud.is_empty(), "{data}");
            assert_eq!(pcd.dropped_non_finite, 0);
            assert_eq!(pcd.cloud.organized, None);
        }
    }

    #[test]
    fn one_point_ascii_and_binary() {
        let text = header("x y z", "4 4 4", "F F F", "1 1 1", 1, 1, "ascii") + "1.5 -2 3e-1\n";
        let pcd = read_pcd_bytes(text.as_bytes(), path()).unwrap();
        assert_eq!(pcd.cloud.points, vec![[1.5, -2.0, 0.3]]);
        let mut bin = header("x y z", "4 4 4", "F F F", "1 1 1", 1, 1, "binary").into_bytes();
        for v in [1.5f32, -2.0, 0.3] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        let pcd = read_pcd_bytes(&bin, path()).unwrap();
        assert_eq!(pcd.cloud.points, vec![[1.5, -2.0, 0.3]]);
        assert_eq!(pcd.header.point_size, 12);
    }

    #[test]
    fn all_nan_points_are_dropped_and_counted() {
        let text = header("x y z", "4 4 4", "F F F", "1 1 1", 2, 2, "ascii")
            + "nan nan nan\nNaN 0 0\n0 inf 0\n0 0 -inf\n";
        let pcd = read_pcd_bytes(text.as_bytes(), path()).unwrap();
        assert!(pcd.cloud.is_empty());
        assert_eq!(pcd.dropped_non_finite, 4);
        assert_eq!(pcd.cloud.organized, Some((2, 2)));
    }

    #[test]
    fn count_3_field_and_padding_before_xyz() {
        // normal F4 x3, then a 2-byte pad, then x y z F8, then label U1.
        let head = header(
            "normal _ x y z label",
            "4 1 8 8 8 1",
            "F U F F F U",
            "3 2 1 1 1 1",
            2,
            1,
            "binary",
        );
        let mut bin = head.into_bytes();
        for (k, p) in [[1.0f64, 2.0, 3.0], [-4.0, 5.5, 6.25]].iter().enumerate() {
            for n in [9.0f32, 8.0, 7.0] {
                bin.extend_from_slice(&n.to_le_bytes());
            }
            bin.extend_from_slice(&[0xAA, 0xBB]);
            for v in p {
                bin.extend_from_slice(&v.to_le_bytes());
            }
            bin.push(k as u8 + 1);
        }
        let pcd = read_pcd_bytes(&bin, path()).unwrap();
        assert_eq!(pcd.header.point_size, 12 + 2 + 24 + 1);
        assert_eq!(pcd.cloud.points, vec![[1.0, 2.0, 3.0], [-4.0, 5.5, 6.25]]);
        assert_eq!(pcd.cloud.labels, Some(vec![1, 2]));
        assert_eq!(pcd.header.fields[0].to_string(), "normal F4x3");

        // The same in ascii: 3 + 2 + 3 + 1 values per line.
        let text = header(
            "normal _ x y z label",
            "4 1 8 8 8 1",
            "F U F F F U",
            "3 2 1 1 1 1",
            2,
            1,
            "ascii",
        ) + "9 8 7 0 0 1 2 3 1\n9 8 7 0 0 -4 5.5 6.25 2\n";
        let ascii = read_pcd_bytes(text.as_bytes(), path()).unwrap();
        assert_eq!(ascii.cloud, pcd.cloud);
    }

    #[test]
    fn integer_coordinates_and_label_types() {
        // x I2, y U1, z I8, label I2 (negative saturates to 0, large to 255).
        let head = header(
            "x y z label",
            "2 1 8 2",
            "I U I I",
            "1 1 1 1",
            3,
            1,
            "binary",
        );
        let mut bin = head.into_bytes();
        for (x, y, z, l) in [(-3i16, 200u8, -7i64, 1i16), (5, 0, 9, -4), (0, 1, 2, 300)] {
            bin.extend_from_slice(&x.to_le_bytes());
            bin.push(y);
            bin.extend_from_slice(&z.to_le_bytes());
            bin.extend_from_slice(&l.to_le_bytes());
        }
        let pcd = read_pcd_bytes(&bin, path()).unwrap();
        assert_eq!(
            pcd.cloud.points,
            vec![[-3.0, 200.0, -7.0], [5.0, 0.0, 9.0], [0.0, 1.0, 2.0]]
        );
        assert_eq!(pcd.cloud.labels, Some(vec![1, 0, 255]));
    }

    #[test]
    fn binary_compressed_is_field_after_field() {
        // Two points, fields x y z label(U4) with a pad `_` U2 between: the LZF block holds all x, all y,
        // all z, all pads, all labels.
        let head = header(
            "x y z _ label",
            "4 4 4 2 4",
            "F F F U U",
            "1 1 1 1 1",
            1,
            2,
            "binary_compressed",
        );
        let mut raw = Vec::new();
        for v in [1.0f32, 4.0, 2.0, f32::NAN, 3.0, 6.0] {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        raw.extend_from_slice(&[0; 4]);
        for l in [7u32, 1] {
            raw.extend_from_slice(&l.to_le_bytes());
        }
        let pcd = read_pcd_bytes(&compressed(&head, &raw), path()).unwrap();
        assert_eq!(pcd.cloud.points, vec![[1.0, 2.0, 3.0]]);
        assert_eq!(pcd.cloud.labels, Some(vec![7]));
        assert_eq!(pcd.dropped_non_finite, 1);
        assert_eq!(pcd.cloud.organized, Some((1, 2)));
    }

    #[test]
    fn version_05_header_without_size_type_count() {
        let text =
            "VERSION .5\nFIELDS x y z\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n";
        let pcd = read_pcd_bytes(text.as_bytes(), path()).unwrap();
        assert_eq!(pcd.cloud.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(pcd.header.version, ".5");
        // v0.7 requires SIZE.
        let text = "VERSION 0.7\nFIELDS x y z\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
        assert!(error_text(text.as_bytes()).contains("SIZE line missing"));
    }

    #[test]
    fn write_then_read_gives_the_same_cloud() {
        let cloud = PointCloud {
            points: vec![[0.1, -2.5, 3.0], [1e-7, 4e6, -0.0]],
            labels: Some(vec![1, 0]),
            organized: None,
            times: None,
        };
        let mut bytes = Vec::new();
        write_binary(&mut bytes, &cloud).unwrap();
        let pcd = read_pcd_bytes(&bytes, path()).unwrap();
        assert_eq!(pcd.cloud, cloud);
        let unlabelled = PointCloud::from_points(cloud.points.clone());
        bytes.clear();
        write_binary(&mut bytes, &unlabelled).unwrap();
        assert_eq!(read_pcd_bytes(&bytes, path()).unwrap().cloud, unlabelled);
    }

    /// A cloud with labels and times whose second point is not finite, as the reader keeps it.
    fn timed_cloud() -> PointCloud {
        PointCloud {
            points: vec![[0.5, -1.0, 2.0], [3.0, 4.0, -5.5], [1e-3, 7.0, 0.0]],
            labels: Some(vec![1, 0, 1]),
            organized: None,
            times: Some(vec![-0.115, 0.0, 0.114_9]),
        }
    }

    #[test]
    fn times_round_trip_with_and_without_labels() {
        let cloud = timed_cloud();
        let mut bytes = Vec::new();
        write_binary(&mut bytes, &cloud).unwrap();
        let pcd = read_pcd_bytes(&bytes, path()).unwrap();
        assert_eq!(
            pcd.header.fields_text(),
            "x F4, y F4, z F4, label U1, time F4"
        );
        assert_eq!(pcd.cloud, cloud);
        let mut unlabelled = cloud.clone();
        unlabelled.labels = None;
        bytes.clear();
        write_binary(&mut bytes, &unlabelled).unwrap();
        let pcd = read_pcd_bytes(&bytes, path()).unwrap();
        assert_eq!(pcd.header.fields_text(), "x F4, y F4, z F4, time F4");
        assert_eq!(pcd.cloud, unlabelled);
        // Times of the wrong length are not written (the cloud breaks its own invariant).
        let mut short = cloud.clone();
        short.times = Some(vec![0.0]);
        bytes.clear();
        write_binary(&mut bytes, &short).unwrap();
        assert_eq!(read_pcd_bytes(&bytes, path()).unwrap().cloud.times, None);
    }

    #[test]
    fn times_through_the_streamed_file_reader() {
        // More points than one stream block holds, with NaN points spread over the blocks.
        let n = 3 * STREAM_BLOCK_BYTES / 17 + 5;
        let mut cloud = PointCloud::default();
        let mut times = Vec::new();
        for i in 0..n {
            let x = if i % 1000 == 7 { f32::NAN } else { i as f32 };
            cloud.points.push([x, 1.0, 2.0]);
            times.push(i as f32 * 1e-5 - 0.1);
        }
        cloud.labels = Some((0..n).map(|i| (i % 2) as u8).collect());
        cloud.times = Some(times);
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("timed.pcd");
        write_file(&file, &cloud).unwrap();
        let pcd = read_pcd_file(&file).unwrap();
        let dropped = (0..n).filter(|i| i % 1000 == 7).count();
        assert_eq!(pcd.dropped_non_finite, dropped);
        let times = pcd.cloud.times.as_ref().unwrap();
        assert_eq!(times.len(), n - dropped);
        // Each kept point has its own time and label: x is the index in the file.
        for ((p, t), l) in pcd
            .cloud
            .points
            .iter()
            .zip(times)
            .zip(pcd.cloud.labels.unwrap())
        {
            let i = p[0] as usize;
            assert_eq!(*t, i as f32 * 1e-5 - 0.1, "point {i}");
            assert_eq!(l, (i % 2) as u8);
        }
        assert_eq!(pcd.cloud.points.len(), n - dropped);
    }

    #[test]
    fn times_of_any_type_in_ascii_and_binary_compressed() {
        // ascii, time F8 before x: the NaN point's time goes with it.
        let text = header("time x y z", "8 4 4 4", "F F F F", "1 1 1 1", 3, 1, "ascii")
            + "-0.05 1 2 3\n0.01 nan 0 0\n0.1 4 5 6\n";
        let pcd = read_pcd_bytes(text.as_bytes(), path()).unwrap();
        assert_eq!(pcd.cloud.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(pcd.cloud.times, Some(vec![-0.05, 0.1]));
        assert_eq!(pcd.dropped_non_finite, 1);
        // binary_compressed, time F8 (as drivers write it) between y and z, and a NaN point.
        let head = header(
            "x y time z",
            "4 4 8 4",
            "F F F F",
            "1 1 1 1",
            3,
            1,
            "binary_compressed",
        );
        let mut raw = Vec::new();
        for v in [1.0f32, f32::NAN, 7.0, 2.0, 0.0, 8.0] {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        for t in [0.125f64, f64::NAN, -0.0625] {
            raw.extend_from_slice(&t.to_le_bytes());
        }
        for v in [3.0f32, 0.0, 9.0] {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        let pcd = read_pcd_bytes(&compressed(&head, &raw), path()).unwrap();
        assert_eq!(pcd.cloud.points, vec![[1.0, 2.0, 3.0], [7.0, 8.0, 9.0]]);
        assert_eq!(pcd.cloud.times, Some(vec![0.125, -0.0625]));
        // binary, time I4 (whole seconds are still seconds).
        let mut bin = header(
            "x y z time",
            "4 4 4 4",
            "F F F I",
            "1 1 1 1",
            1,
            1,
            "binary",
        )
        .into_bytes();
        for v in [1.0f32, 2.0, 3.0] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        bin.extend_from_slice(&(-2i32).to_le_bytes());
        assert_eq!(
            read_pcd_bytes(&bin, path()).unwrap().cloud.times,
            Some(vec![-2.0])
        );
    }

    #[test]
    fn bad_time_fields_are_errors_naming_file_and_field() {
        let ok =
            header("x y z time", "4 4 4 4", "F F F F", "1 1 1 1", 1, 1, "ascii") + "1 2 3 0.5\n";
        assert_eq!(
            read_pcd_bytes(ok.as_bytes(), path()).unwrap().cloud.times,
            Some(vec![0.5])
        );
        let cases = [
            (
                ok.replace("COUNT 1 1 1 1", "COUNT 1 1 1 2")
                    .replace("0.5", "0.5 0.6"),
                "unsupported: field time with COUNT 2",
            ),
            (
                ok.replace("TYPE F F F F", "TYPE F F F X"),
                "field time: TYPE `X` with SIZE 4",
            ),
            (
                ok.replace("SIZE 4 4 4 4", "SIZE 4 4 4 2"),
                "field time: TYPE `F` with SIZE 2",
            ),
            (
                header(
                    "x y z time time",
                    "4 4 4 4 4",
                    "F F F F F",
                    "1 1 1 1 1",
                    1,
                    1,
                    "ascii",
                ) + "1 2 3 0.5 0.5\n",
                "field time given more than once",
            ),
            (ok.replace("0.5", "nan"), "line 12: field time is NaN"),
            (ok.replace("0.5", "-inf"), "field time is -inf"),
        ];
        for (text, expected) in cases {
            let e = error_text(text.as_bytes());
            assert!(e.starts_with("t.pcd: "), "{e}");
            assert!(e.contains(expected), "`{e}` lacks `{expected}`");
        }
        // Binary: a finite point with an infinite time, named by its index in the file (the NaN
        // point before it counts).
        let mut bin = header(
            "x y z time",
            "4 4 4 4",
            "F F F F",
            "1 1 1 1",
            3,
            1,
            "binary",
        )
        .into_bytes();
        for (p, t) in [(1.0f32, 0.0f32), (f32::NAN, f32::NAN), (2.0, f32::INFINITY)] {
            for v in [p, p, p, t] {
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
        let e = error_text(&bin);
        assert!(e.contains("point 2: field time is inf"), "{e}");
    }

    #[test]
    fn bad_headers_are_errors_that_say_what() {
        let ok = header("x y z", "4 4 4", "F F F", "1 1 1", 1, 1, "ascii") + "1 2 3\n";
        let cases = [
            (ok.replace("DATA ascii\n", ""), "is the DATA line missing?"),
            (ok.replace("DATA ascii\n1 2 3\n", ""), "without a DATA line"),
            (ok.replace("TYPE F F F", "TYPE F X F"), "TYPE `X`"),
            (ok.replace("SIZE 4 4 4", "SIZE 4 3 4"), "SIZE 3"),
            (ok.replace("SIZE 4 4 4", "SIZE 4 4"), "SIZE has 2 entries"),
            (ok.replace("COUNT 1 1 1", "COUNT 1 0 1"), "COUNT `0`"),
            (ok.replace("POINTS 1", "POINTS 2"), "POINTS 2 is not"),
            (
                ok.replace("FIELDS x y z", "FIELDS x y w"),
                "field z missing",
            ),
            (
                ok.replace("FIELDS x y z", "FIELDS x x z"),
                "field x given more",
            ),
            (ok.replace("DATA ascii", "DATA zip"), "unknown DATA `zip`"),
            (ok.replace("VERSION 0.7", "VERSION 0.9"), "VERSION 0.9"),
            (ok.replace("WIDTH 1", "WIDTH -1"), "WIDTH `-1`"),
            (
                ok.replace("WIDTH 1\n", "WIDTH 1\nFOO 2\n"),
                "unknown header line `FOO`",
            ),
            (ok.replace("1 2 3\n", "1 2\n"), "2 values, expected 3"),
            (ok.replace("1 2 3\n", "1 2 3 4\n"), "4 values, expected 3"),
            (ok.replace("1 2 3\n", "1 b 3\n"), "`b` is not a number"),
            (ok.replace("1 2 3\n", ""), "1 points declared, 0 found"),
            (ok.clone() + "4 5 6\n", "more data lines"),
        ];
        for (text, expected) in cases {
            let e = error_text(text.as_bytes());
            assert!(e.starts_with("t.pcd: "), "{e}");
            assert!(e.contains(expected), "`{e}` lacks `{expected}`");
        }
        let e = error_text(b"VERSION 0.7\nFIELDS x y z\n\xff\xfe\n");
        assert!(e.contains("header line 3: not text"), "{e}");
    }

    #[test]
    fn claimed_sizes_are_checked_against_the_bytes() {
        let head = |data| {
            header(
                "x y z", "4 4 4", "F F F", "1 1 1", 1_000_000, 1_000_000, data,
            )
        };
        let e = error_text(head("binary").as_bytes());
        assert!(
            e.contains("binary data truncated: 1000000000000 points"),
            "{e}"
        );
        let e = error_text(head("ascii").as_bytes());
        assert!(e.contains("1000000000000 points declared, 0 found"), "{e}");
        let e = error_text(head("binary_compressed").as_bytes());
        assert!(e.contains("size prefix is missing"), "{e}");
        let mut file = head("binary_compressed").into_bytes();
        file.extend_from_slice(&3u32.to_le_bytes());
        file.extend_from_slice(&u32::MAX.to_le_bytes());
        file.extend_from_slice(&[0, 0, 0]);
        let e = error_text(&file);
        assert!(e.contains("uncompressed size 4294967295 is not"), "{e}");
        let e = error_text(
            header("x y z", "4 4 4", "F F F", "1 1 1", 1u64 << 33, 1, "binary").as_bytes(),
        );
        assert!(e.contains("WIDTH 8589934592 is larger"), "{e}");
    }

    #[test]
    fn binary_compressed_size_fields_and_corrupt_lzf() {
        let head = header(
            "x y z",
            "4 4 4",
            "F F F",
            "1 1 1",
            100,
            1,
            "binary_compressed",
        );
        let raw = vec![0u8; 1200];
        let good = compressed(&head, &raw);
        assert_eq!(read_pcd_bytes(&good, path()).unwrap().cloud.len(), 100);
        let at = head.len();
        // Compressed size larger than the file.
        let mut f = good.clone();
        f[at..at + 4].copy_from_slice(&100_000u32.to_le_bytes());
        assert!(error_text(&f).contains("100000 compressed bytes declared"));
        // Uncompressed size not matching the header.
        let mut f = good.clone();
        f[at + 4..at + 8].copy_from_slice(&1000u32.to_le_bytes());
        assert!(error_text(&f).contains("uncompressed size 1000 is not 100 points x 12 bytes"));
        // The last literal run (16 bytes) made to claim 32: past the end of the block.
        let mut f = good.clone();
        let last_run = f.len() - 17;
        assert_eq!(f[last_run], 15);
        f[last_run] = 31;
        let e = error_text(&f);
        assert!(
            e.contains("corrupt LZF data") && e.contains("past the end"),
            "{e}"
        );
        // A back reference before the start of the output.
        let mut f = good.clone();
        f[at + 8] = 0x20;
        let e = error_text(&f);
        assert!(
            e.contains("corrupt LZF data") && e.contains("before the start"),
            "{e}"
        );
        // More than LZF can expand to.
        let head = header(
            "x y z",
            "4 4 4",
            "F F F",
            "1 1 1",
            1000,
            1,
            "binary_compressed",
        );
        let mut f = head.into_bytes();
        f.extend_from_slice(&2u32.to_le_bytes());
        f.extend_from_slice(&12000u32.to_le_bytes());
        f.extend_from_slice(&[0, 0]);
        assert!(error_text(&f).contains("cannot come from 2 LZF bytes"));
    }
}
