//! Blickfeld `.bfpc` recordings (blickfeld-scanner-lib `doc/file_format.rst`) as frames.
//!
//! Takes a gzip stream of varint-length-delimited protobuf messages: first a `file.PointCloud.Header`,
//! then `file.PointCloud.Data` messages holding a `data.Frame` (field 1) or a footer (field 2). Gives
//! one [`Frame`] per `data.Frame`, stamped with its `start_time_ns`, holding every return's cartesian
//! point (x right, y forward, z up, metres) from the nested scanlines → points → returns form or the
//! packed form (big-endian float32 arrays), with each return's time: its point's `start_offset_ns`,
//! which the protos define from `Frame.start_time_ns`, so the times run from 0 to the scan's length
//! after the stamp (the real recording's: 0 to 121.2 ms in a 122.2 ms frame). A frame in which some
//! return's point has no `start_offset_ns` gets no times. Field numbers are in `docs/sensors.md`; unknown fields are
//! skipped, as protobuf requires. Gaps in the frame ids are counted and listed by `describe()`, not
//! hidden: `describe()` scans the file once (on its first call, without keeping points) for the
//! frame count, ids, gaps and time span. Frames are decoded one at a time; a message may be no
//! longer than [`decompressed_limit`] of the file size.

mod protobuf;

use std::cell::OnceCell;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use flate2::bufread::MultiGzDecoder;

use crate::cloud::{Frame, PointCloud};
use crate::io::ros::bag::decompressed_limit;
use crate::io::{FrameSource, ReadError};
use protobuf::{Value, Wire, bytes, float, varint};

/// One return with its measurement, for checks against the cartesian point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BfpcReturn {
    pub xyz_m: [f32; 3],
    pub range_m: f32,
    pub azimuth_rad: f32,
    pub elevation_rad: f32,
}

/// A decoded `data.Frame`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BfpcFrame {
    pub id: u64,
    pub start_time_ns: u64,
    /// Every return's cartesian point, in file order.
    pub points: Vec<[f32; 3]>,
    /// Each point's `start_offset_ns` (ns after `start_time_ns`; its pulse's, shared by its returns),
    /// 0 where the file has none.
    pub start_offsets_ns: Vec<u64>,
    /// The number of points whose pulse has no `start_offset_ns`.
    pub missing_offsets: usize,
    /// The returns with range and direction, when asked for (nested form only).
    pub returns: Vec<BfpcReturn>,
    /// `total_number_of_points` (pulses) and `total_number_of_returns` as the frame states them.
    pub stated_points: Option<u64>,
    pub stated_returns: Option<u64>,
    /// Whether the frame used the packed form.
    pub packed: bool,
}

/// Decodes a `data.Frame` message; `detail` fills [`BfpcFrame::returns`].
pub fn decode_frame(buf: &[u8], detail: bool, out: &mut BfpcFrame) -> Result<(), String> {
    out.points.clear();
    out.returns.clear();
    out.start_offsets_ns.clear();
    out.missing_offsets = 0;
    out.packed = false;
    out.stated_points = None;
    out.stated_returns = None;
    let mut w = Wire::new(buf);
    while let Some((field, v)) = w.next_field()? {
        match field {
            1 => out.id = varint(v)?,
            2 => decode_scanline(bytes(v)?, detail, out).map_err(|e| format!("scanline: {e}"))?,
            3 => out.start_time_ns = varint(v)?,
            6 => out.stated_points = Some(varint(v)?),
            7 => out.stated_returns = Some(varint(v)?),
            8 => {
                out.packed = true;
                decode_packed(bytes(v)?, out).map_err(|e| format!("packed: {e}"))?;
            }
            _ => {}
        }
    }
    Ok(())
}

fn decode_scanline(buf: &[u8], detail: bool, out: &mut BfpcFrame) -> Result<(), String> {
    let mut w = Wire::new(buf);
    while let Some((field, v)) = w.next_field()? {
        if field == 3 {
            decode_point(bytes(v)?, detail, out).map_err(|e| format!("point: {e}"))?;
        }
    }
    Ok(())
}

fn decode_point(buf: &[u8], detail: bool, out: &mut BfpcFrame) -> Result<(), String> {
    let mut direction = (f32::NAN, f32::NAN);
    let mut w = Wire::new(buf);
    let first_return = out.returns.len();
    let first_point = out.points.len();
    let mut offset_ns = None;
    while let Some((field, v)) = w.next_field()? {
        match field {
            3 => offset_ns = Some(varint(v)?),
            2 => {
                let r = decode_return(bytes(v)?).map_err(|e| format!("return: {e}"))?;
                out.points.push(r.xyz_m);
                if detail {
                    out.returns.push(r);
                }
            }
            5 if detail => {
                let mut d = Wire::new(bytes(v)?);
                while let Some((f, v)) = d.next_field()? {
                    match f {
                        1 => direction.0 = float(v)?,
                        2 => direction.1 = float(v)?,
                        _ => {}
                    }
                }
            }
            _ => {}
        }
    }
    for r in &mut out.returns[first_return..] {
        r.azimuth_rad = direction.0;
        r.elevation_rad = direction.1;
    }
    // The returns come before or after the offset in the message: given to them at the end.
    let returns = out.points.len() - first_point;
    if offset_ns.is_none() {
        out.missing_offsets += returns;
    }
    let offset_ns = offset_ns.unwrap_or(0);
    out.start_offsets_ns
        .extend(std::iter::repeat_n(offset_ns, returns));
    Ok(())
}

fn decode_return(buf: &[u8]) -> Result<BfpcReturn, String> {
    let mut r = BfpcReturn {
        xyz_m: [f32::NAN; 3],
        range_m: f32::NAN,
        azimuth_rad: f32::NAN,
        elevation_rad: f32::NAN,
    };
    let mut k = 0;
    let mut w = Wire::new(buf);
    while let Some((field, v)) = w.next_field()? {
        match (field, v) {
            (2, Value::Bytes(b)) => {
                if b.len() != 12 {
                    return Err(format!(
                        "cartesian holds {} bytes, expected 3 floats",
                        b.len()
                    ));
                }
                for (c, chunk) in r.xyz_m.iter_mut().zip(b.chunks_exact(4)) {
                    *c = f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
                }
                k = 3;
            }
            (2, Value::Fixed32(bits)) => {
                if k >= 3 {
                    return Err("cartesian holds more than 3 floats".into());
                }
                r.xyz_m[k] = f32::from_bits(bits);
                k += 1;
            }
            (2, other) => return Err(format!("cartesian: unexpected {other:?}")),
            (3, v) => r.range_m = float(v)?,
            _ => {}
        }
    }
    if k != 3 {
        return Err(format!("cartesian holds {k} floats, expected 3"));
    }
    Ok(r)
}

fn decode_packed(buf: &[u8], out: &mut BfpcFrame) -> Result<(), String> {
    let mut w = Wire::new(buf);
    let mut length = None;
    let mut offsets: Option<&[u8]> = None;
    while let Some((field, v)) = w.next_field()? {
        match field {
            1 => length = Some(varint(v)?),
            7 => offsets = Some(bytes(v)?),
            2 => {
                let b = bytes(v)?;
                if b.len() % 12 != 0 {
                    return Err(format!(
                        "cartesian holds {} bytes, not a multiple of 12",
                        b.len()
                    ));
                }
                out.points.extend(b.chunks_exact(12).map(|p| {
                    let f = |i: usize| f32::from_be_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
                    [f(0), f(4), f(8)]
                }));
            }
            _ => {}
        }
    }
    if let Some(n) = length
        && n != out.points.len() as u64
    {
        return Err(format!(
            "length {n} but {} cartesian points",
            out.points.len()
        ));
    }
    match offsets {
        Some(b) if b.len() != 8 * out.points.len() => {
            return Err(format!(
                "start_offset_ns holds {} bytes, expected 8 (uint64) for each of the {} points",
                b.len(),
                out.points.len()
            ));
        }
        Some(b) => out.start_offsets_ns.extend(
            b.chunks_exact(8)
                .map(|c| u64::from_be_bytes(c.try_into().expect("chunks_exact gives 8 bytes"))),
        ),
        None => {
            out.missing_offsets = out.points.len();
            out.start_offsets_ns.resize(out.points.len(), 0);
        }
    }
    Ok(())
}

/// Reads the length-delimited messages of the gzip stream one at a time.
struct MessageStream {
    path: PathBuf,
    input: BufReader<MultiGzDecoder<BufReader<File>>>,
    limit: u64,
    /// Messages read so far and the decompressed offset after them.
    count: u64,
    offset: u64,
}

impl MessageStream {
    fn open(path: &Path) -> Result<Self, ReadError> {
        let file = File::open(path).map_err(|e| ReadError::io(path, e))?;
        let len = file.metadata().map_err(|e| ReadError::io(path, e))?.len();
        Ok(Self {
            path: path.to_path_buf(),
            input: BufReader::new(MultiGzDecoder::new(BufReader::new(file))),
            limit: decompressed_limit(len),
            count: 0,
            offset: 0,
        })
    }

    fn at(&self) -> String {
        format!("message {} (decompressed byte {})", self.count, self.offset)
    }

    fn io_error(&self, e: std::io::Error) -> ReadError {
        match e.kind() {
            std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied => {
                ReadError::io(&self.path, e)
            }
            _ => ReadError::malformed(&self.path, self.at(), format!("gzip stream: {e}")),
        }
    }

    /// The next message into `buf`; `false` at a clean end of the stream.
    fn next(&mut self, buf: &mut Vec<u8>) -> Result<bool, ReadError> {
        let mut len = 0u64;
        for i in 0..10 {
            let b = match self.input.fill_buf() {
                Ok([]) if i == 0 => return Ok(false),
                Ok([]) => {
                    return Err(ReadError::malformed(
                        &self.path,
                        self.at(),
                        "stream ends inside a length",
                    ));
                }
                Ok(b) => b[0],
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.io_error(e)),
            };
            self.input.consume(1);
            self.offset += 1;
            len |= u64::from(b & 0x7f) << (7 * i);
            if b & 0x80 == 0 {
                break;
            }
            if i == 9 {
                return Err(ReadError::malformed(
                    &self.path,
                    self.at(),
                    "length varint too long",
                ));
            }
        }
        if len > self.limit {
            return Err(ReadError::malformed(
                &self.path,
                self.at(),
                format!(
                    "message length {len} exceeds the limit {} for this file",
                    self.limit
                ),
            ));
        }
        buf.clear();
        let n = (&mut self.input)
            .take(len)
            .read_to_end(buf)
            .map_err(|e| self.io_error(e))?;
        if n as u64 != len {
            return Err(ReadError::malformed(
                &self.path,
                self.at(),
                format!("stream ends after {n} of the message's {len} bytes"),
            ));
        }
        self.count += 1;
        self.offset += len;
        Ok(true)
    }
}

/// What a scan of a whole recording found.
#[derive(Debug, Clone, PartialEq)]
pub struct BfpcSummary {
    pub frames: u64,
    pub first_id: Option<u64>,
    pub last_id: Option<u64>,
    /// Missing frame ids as inclusive ranges, sorted.
    pub missing: Vec<(u64, u64)>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    /// The sum of the frames' stated return counts.
    pub returns: u64,
}

/// Frame-id bookkeeping shared by the reader and the scan.
#[derive(Debug, Clone, Default)]
struct Gaps {
    last: Option<u64>,
    missing: Vec<(u64, u64)>,
    out_of_order: u64,
}

impl Gaps {
    fn see(&mut self, id: u64) {
        match self.last {
            Some(last) if id > last.saturating_add(1) => self.missing.push((last + 1, id - 1)),
            Some(last) if id <= last => self.out_of_order += 1,
            _ => {}
        }
        self.last = Some(self.last.map_or(id, |l| l.max(id)));
    }

    fn missing_count(&self) -> u64 {
        self.missing
            .iter()
            .fold(0u64, |n, (a, b)| n.saturating_add(b - a).saturating_add(1))
    }
}

fn describe_missing(missing: &[(u64, u64)]) -> String {
    let n = missing
        .iter()
        .fold(0u64, |n, (a, b)| n.saturating_add(b - a).saturating_add(1));
    if n == 0 {
        return "0".into();
    }
    let list: Vec<String> = missing
        .iter()
        .take(20)
        .map(|&(a, b)| {
            if a == b {
                format!("{a}")
            } else {
                format!("{a}-{b}")
            }
        })
        .collect();
    let more = if missing.len() > 20 { ", ..." } else { "" };
    format!("{n} (ids {}{more})", list.join(", "))
}

/// Reads the header message of a stream, checking it is a `file.PointCloud.Header`.
fn read_header(stream: &mut MessageStream, buf: &mut Vec<u8>) -> Result<(), ReadError> {
    if !stream.next(buf)? {
        return Err(ReadError::malformed(
            &stream.path,
            "message 0",
            "empty recording (no header)",
        ));
    }
    let mut w = Wire::new(buf);
    // The header's content (device, client) is not needed; its structure is checked.
    while w
        .next_field()
        .map_err(|e| ReadError::malformed(&stream.path, "message 0 (header)", e))?
        .is_some()
    {}
    Ok(())
}

/// A `data.Frame` inside a `file.PointCloud.Data` message, `None` for a footer.
fn frame_of(data: &[u8]) -> Result<Option<&[u8]>, String> {
    let mut w = Wire::new(data);
    let mut frame = None;
    while let Some((field, v)) = w.next_field()? {
        if field == 1 {
            frame = Some(bytes(v)?);
        }
    }
    Ok(frame)
}

/// Scans a whole recording: frame count, ids, gaps and time span, without keeping points.
pub fn scan(path: &Path) -> Result<BfpcSummary, ReadError> {
    let mut stream = MessageStream::open(path)?;
    let mut buf = Vec::new();
    read_header(&mut stream, &mut buf)?;
    let mut gaps = Gaps::default();
    let mut s = BfpcSummary {
        frames: 0,
        first_id: None,
        last_id: None,
        missing: Vec::new(),
        start_ns: None,
        end_ns: None,
        returns: 0,
    };
    while stream.next(&mut buf)? {
        let at = stream.at();
        let bad = |e: String| ReadError::malformed(path, at.clone(), e);
        let Some(frame) = frame_of(&buf).map_err(bad)? else {
            continue;
        };
        let mut w = Wire::new(frame);
        let (mut id, mut t, mut returns) = (0, 0, 0);
        while let Some((field, v)) = w.next_field().map_err(bad)? {
            match field {
                1 => id = varint(v).map_err(bad)?,
                3 => t = varint(v).map_err(bad)?,
                7 => returns = varint(v).map_err(bad)?,
                _ => {}
            }
        }
        gaps.see(id);
        s.frames += 1;
        s.first_id.get_or_insert(id);
        s.last_id = Some(id);
        s.start_ns = Some(s.start_ns.map_or(t, |a| a.min(t)));
        s.end_ns = Some(s.end_ns.map_or(t, |b| b.max(t)));
        s.returns = s.returns.saturating_add(returns);
    }
    s.missing = gaps.missing;
    Ok(s)
}

/// Whether `path` names a `.bfpc` recording (by its extension; the format has no magic bytes).
pub fn is_bfpc(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("bfpc"))
}

/// Frames of a `.bfpc` recording.
pub struct BfpcSource {
    path: PathBuf,
    stream: MessageStream,
    buf: Vec<u8>,
    frame: BfpcFrame,
    gaps: Gaps,
    frames: u64,
    non_finite: u64,
    done: bool,
    summary: OnceCell<Result<BfpcSummary, String>>,
}

impl BfpcSource {
    /// Opens a recording and reads its header.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let mut stream = MessageStream::open(path)?;
        let mut buf = Vec::new();
        read_header(&mut stream, &mut buf)?;
        Ok(Self {
            path: path.to_path_buf(),
            stream,
            buf,
            frame: BfpcFrame::default(),
            gaps: Gaps::default(),
            frames: 0,
            non_finite: 0,
            done: false,
            summary: OnceCell::new(),
        })
    }

    /// Missing frame ids seen so far, as inclusive ranges.
    pub fn missing_frames(&self) -> &[(u64, u64)] {
        &self.gaps.missing
    }

    /// The number of missing frame ids seen so far.
    pub fn missing_frame_count(&self) -> u64 {
        self.gaps.missing_count()
    }

    /// The next frame with full detail (returns with range and direction), for checks and tools.
    pub fn next_detailed(&mut self) -> Option<Result<BfpcFrame, ReadError>> {
        self.next_frame(true)
            .map(|r| r.map(|()| self.frame.clone()))
    }

    fn next_frame(&mut self, detail: bool) -> Option<Result<(), ReadError>> {
        if self.done {
            return None;
        }
        let r = loop {
            match self.stream.next(&mut self.buf) {
                Ok(false) => {
                    self.done = true;
                    return None;
                }
                Err(e) => break Err(e),
                Ok(true) => {}
            }
            let at = self.stream.at();
            let decoded = frame_of(&self.buf).and_then(|f| {
                f.map(|f| decode_frame(f, detail, &mut self.frame))
                    .transpose()
            });
            match decoded {
                Ok(Some(())) => break Ok(()),
                Ok(None) => {}
                Err(e) => break Err(ReadError::malformed(&self.path, at, e)),
            }
        };
        if r.is_err() {
            self.done = true;
        } else {
            self.gaps.see(self.frame.id);
            self.frames += 1;
        }
        Some(r)
    }
}

impl Iterator for BfpcSource {
    type Item = Result<Frame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        Some(self.next_frame(false)?.map(|()| {
            let f = &self.frame;
            let mut cloud = PointCloud::default();
            cloud.points.reserve(f.points.len());
            // Times only when every point has one (offsets from the stamp, start_time_ns).
            let timed = f.missing_offsets == 0 && f.start_offsets_ns.len() == f.points.len();
            let mut times = timed.then(|| Vec::with_capacity(f.points.len()));
            for (i, p) in f.points.iter().enumerate() {
                if p.iter().all(|c| c.is_finite()) {
                    cloud.points.push(*p);
                    if let Some(t) = &mut times {
                        t.push((f.start_offsets_ns[i] as f64 * 1e-9) as f32);
                    }
                } else {
                    self.non_finite += 1;
                }
            }
            cloud.times = times;
            Frame {
                stamp_s: self.frame.start_time_ns as f64 / 1e9,
                cloud,
            }
        }))
    }
}

impl FrameSource for BfpcSource {
    fn describe(&self) -> Vec<(String, String)> {
        let mut out = vec![
            (
                "format".to_string(),
                "Blickfeld .bfpc (gzip + protobuf)".to_string(),
            ),
            ("file".to_string(), self.path.display().to_string()),
            (
                "point fields".to_string(),
                "x y z (return cartesian, m); time from the point's start_offset_ns when every point has one"
                    .to_string(),
            ),
            ("stamps".to_string(), "frame start_time_ns".to_string()),
        ];
        let summary = self
            .summary
            .get_or_init(|| scan(&self.path).map_err(|e| e.to_string()));
        match summary {
            Ok(s) => {
                out.push(("frames".into(), s.frames.to_string()));
                if let (Some(a), Some(b)) = (s.first_id, s.last_id) {
                    out.push(("frame ids".into(), format!("{a} .. {b}")));
                }
                out.push(("missing frames".into(), describe_missing(&s.missing)));
                if let (Some(a), Some(b)) = (s.start_ns, s.end_ns) {
                    out.push((
                        "time span".into(),
                        format!(
                            "{:.9} .. {:.9} s ({:.3} s)",
                            a as f64 * 1e-9,
                            b as f64 * 1e-9,
                            b.saturating_sub(a) as f64 * 1e-9
                        ),
                    ));
                }
                if s.frames > 0 {
                    out.push((
                        "returns per frame".into(),
                        format!("{:.0} (mean)", s.returns as f64 / s.frames as f64),
                    ));
                }
            }
            Err(e) => out.push(("scan".into(), format!("incomplete: {e}"))),
        }
        if self.frames > 0 {
            out.push((
                "missing frames so far".into(),
                format!(
                    "{} in {} frames read",
                    describe_missing(&self.gaps.missing),
                    self.frames
                ),
            ));
        }
        if self.gaps.out_of_order > 0 {
            out.push((
                "frames out of order".into(),
                self.gaps.out_of_order.to_string(),
            ));
        }
        if self.non_finite > 0 {
            out.push((
                "dropped points".into(),
                format!("{} non-finite", self.non_finite),
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(field: u64, wire: u64, out: &mut Vec<u8>) {
        varint_to(field << 3 | wire, out);
    }

    fn varint_to(mut v: u64, out: &mut Vec<u8>) {
        loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                out.push(b);
                return;
            }
            out.push(b | 0x80);
        }
    }

    fn ld(field: u64, body: &[u8], out: &mut Vec<u8>) {
        key(field, 2, out);
        varint_to(body.len() as u64, out);
        out.extend_from_slice(body);
    }

    #[test]
    fn nested_frame_with_unknown_fields() {
        let mut ret = Vec::new();
        let mut cart = Vec::new();
        for c in [1.0f32, 2.0, 3.0] {
            cart.extend_from_slice(&c.to_le_bytes());
        }
        ld(2, &cart, &mut ret);
        key(3, 5, &mut ret);
        ret.extend_from_slice(&3.5f32.to_le_bytes());
        key(99, 0, &mut ret); // unknown varint field
        varint_to(7, &mut ret);
        let mut dir = Vec::new();
        key(1, 5, &mut dir);
        dir.extend_from_slice(&0.25f32.to_le_bytes());
        key(2, 5, &mut dir);
        dir.extend_from_slice(&(-0.5f32).to_le_bytes());
        let mut point = Vec::new();
        ld(2, &ret, &mut point);
        ld(5, &dir, &mut point);
        // Two returns, the offset between them; a second point without an offset.
        ld(2, &ret, &mut point);
        key(3, 0, &mut point);
        varint_to(13_888, &mut point);
        ld(2, &ret, &mut point);
        let mut bare = Vec::new();
        ld(2, &ret, &mut bare);
        let mut line = Vec::new();
        ld(3, &point, &mut line);
        let mut frame = Vec::new();
        key(1, 0, &mut frame);
        varint_to(42, &mut frame);
        ld(2, &line, &mut frame);
        key(3, 0, &mut frame);
        varint_to(1_000_000_123, &mut frame);
        let mut f = BfpcFrame::default();
        decode_frame(&frame, true, &mut f).unwrap();
        assert_eq!(f.id, 42);
        assert_eq!(f.start_time_ns, 1_000_000_123);
        assert_eq!(f.points, vec![[1.0, 2.0, 3.0]; 3]);
        assert_eq!(f.start_offsets_ns, vec![13_888; 3]);
        assert_eq!(f.missing_offsets, 0);
        assert_eq!(f.returns[0].range_m, 3.5);
        assert_eq!(
            (f.returns[0].azimuth_rad, f.returns[0].elevation_rad),
            (0.25, -0.5)
        );
        // Truncating the frame anywhere inside is an error or fewer points, never a panic.
        for n in 0..frame.len() {
            let _ = decode_frame(&frame[..n], true, &mut f);
            assert_eq!(f.start_offsets_ns.len(), f.points.len());
        }
        // A point without start_offset_ns is counted (the frame then gets no times).
        let mut line = Vec::new();
        ld(3, &point, &mut line);
        ld(3, &bare, &mut line);
        let mut frame = Vec::new();
        ld(2, &line, &mut frame);
        decode_frame(&frame, false, &mut f).unwrap();
        assert_eq!(f.points.len(), 4);
        assert_eq!(f.missing_offsets, 1);
        assert_eq!(f.start_offsets_ns, vec![13_888, 13_888, 13_888, 0]);
    }

    #[test]
    fn packed_frame_big_endian() {
        let mut cart = Vec::new();
        for c in [1.5f32, -2.0, 0.25, 4.0, 5.0, 6.0] {
            cart.extend_from_slice(&c.to_be_bytes());
        }
        let mut packed = Vec::new();
        key(1, 0, &mut packed);
        varint_to(2, &mut packed);
        ld(2, &cart, &mut packed);
        let mut frame = Vec::new();
        ld(8, &packed, &mut frame);
        let mut f = BfpcFrame::default();
        decode_frame(&frame, false, &mut f).unwrap();
        assert!(f.packed);
        assert_eq!(f.points, vec![[1.5, -2.0, 0.25], [4.0, 5.0, 6.0]]);
        assert_eq!(f.missing_offsets, 2);
        // With start_offset_ns (uint64 big-endian), and with one value too few.
        let offsets: Vec<u8> = [7u64, 1 << 40]
            .iter()
            .flat_map(|o| o.to_be_bytes())
            .collect();
        for (bytes, ok) in [(&offsets[..], true), (&offsets[..8], false)] {
            let mut timed = packed.clone();
            ld(7, bytes, &mut timed);
            let mut frame = Vec::new();
            ld(8, &timed, &mut frame);
            let r = decode_frame(&frame, false, &mut f);
            if ok {
                r.unwrap();
                assert_eq!(
                    (f.start_offsets_ns.as_slice(), f.missing_offsets),
                    (&[7, 1 << 40][..], 0)
                );
            } else {
                let e = r.unwrap_err();
                assert!(e.contains("start_offset_ns holds 8 bytes"), "{e}");
            }
        }
        // A length that disagrees with the data is an error.
        let mut bad = Vec::new();
        key(1, 0, &mut bad);
        varint_to(3, &mut bad);
        ld(2, &cart, &mut bad);
        let mut frame = Vec::new();
        ld(8, &bad, &mut frame);
        assert!(decode_frame(&frame, false, &mut f).is_err());
    }

    #[test]
    fn gaps_are_ranges() {
        let mut g = Gaps::default();
        for id in [3, 4, 6, 9, 10] {
            g.see(id);
        }
        assert_eq!(g.missing, vec![(5, 5), (7, 8)]);
        assert_eq!(g.missing_count(), 3);
        assert_eq!(describe_missing(&g.missing), "3 (ids 5, 7-8)");
    }
}
