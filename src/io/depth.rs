//! Depth images (the D435i's native data) deprojected to point clouds with the pinhole model.
//!
//! Takes `sensor_msgs/Image` (16UC1 / mono16 in millimetres, or in the recording's depth unit when it
//! gives one; 32FC1 in metres) with the intrinsics of a `sensor_msgs/CameraInfo`, or a directory of
//! 16-bit grayscale PNG files (millimetres) with a ROS `camera_info` YAML in the camera_calibration
//! format; gives organized clouds in the optical frame (x right, y down, z forward):
//! `x = (u - cx) z / fx`, `y = (v - cy) z / fy` (librealsense `doc/projection.md`, no distortion: the
//! D435i depth stream is rectified). Depth 0 is invalid and dropped. Stamps for a PNG directory come
//! from its `timestamps.csv` (`file,stamp_s`), else from the frame index and the rate.

use std::collections::HashMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use crate::cloud::{Frame, PointCloud};
use crate::io::ros::cdr::{DecodeError, Decoder, Encoding};
use crate::io::{FrameSource, OpenOptions, ReadError};

/// A parsed depth `sensor_msgs/Image`; `data` borrows the serialized bytes.
#[derive(Debug, Clone)]
pub struct DepthImage<'a> {
    pub stamp_ns: i64,
    pub height: u32,
    pub width: u32,
    pub encoding: &'a str,
    pub is_bigendian: bool,
    pub step: u32,
    pub data: &'a [u8],
}

impl<'a> DepthImage<'a> {
    /// Parses the message from `bytes` in `encoding`.
    pub fn parse(bytes: &'a [u8], encoding: Encoding) -> Result<Self, DecodeError> {
        let mut d = Decoder::new(bytes, encoding)?;
        let (stamp_ns, _) = d.header()?;
        let height = d.u32()?;
        let width = d.u32()?;
        let encoding = d.string()?;
        let is_bigendian = d.u8()? != 0;
        let step = d.u32()?;
        let data = d.byte_sequence()?;
        Ok(Self {
            stamp_ns,
            height,
            width,
            encoding,
            is_bigendian,
            step,
            data,
        })
    }
}

/// Pinhole intrinsics with cached per-column and per-row ray slopes.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Metres per step of a 16-bit depth image: 1 mm unless the recording says otherwise (a
    /// librealsense `Depth Units` option). 32-bit float images are in metres whatever this says.
    pub depth_unit_m: f64,
    /// (u - cx) / fx for every column.
    ray_x: Vec<f64>,
    /// (v - cy) / fy for every row.
    ray_y: Vec<f64>,
}

impl CameraModel {
    /// A camera of this size and intrinsics; `fx`, `fy` must be positive and finite.
    pub fn new(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Self, String> {
        if !(fx > 0.0
            && fy > 0.0
            && fx.is_finite()
            && fy.is_finite()
            && cx.is_finite()
            && cy.is_finite())
        {
            return Err(format!(
                "camera intrinsics fx {fx}, fy {fy}, cx {cx}, cy {cy} are not a calibrated camera"
            ));
        }
        // A camera_info can claim any size; the rays are built once the image confirms it.
        Ok(Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            depth_unit_m: 1e-3,
            ray_x: Vec::new(),
            ray_y: Vec::new(),
        })
    }

    /// The intrinsics of a `sensor_msgs/CameraInfo` message (K = [fx 0 cx; 0 fy cy; 0 0 1]).
    pub fn parse_camera_info(bytes: &[u8], encoding: Encoding) -> Result<Self, DecodeError> {
        let mut d = Decoder::new(bytes, encoding)?;
        d.header()?;
        let height = d.u32()?;
        let width = d.u32()?;
        d.string()?;
        let n = d.sequence_len(8)?;
        for _ in 0..n {
            d.f64()?;
        }
        let at = d.position();
        let mut k = [0.0; 9];
        for v in &mut k {
            *v = d.f64()?;
        }
        Self::new(width, height, k[0], k[4], k[2], k[5]).map_err(|what| DecodeError { at, what })
    }

    fn prepare(&mut self, width: u32, height: u32) -> Result<(), String> {
        if (width, height) != (self.width, self.height) {
            return Err(format!(
                "image is {width}x{height}, its camera info {}x{}",
                self.width, self.height
            ));
        }
        if self.ray_x.len() != width as usize || self.ray_y.len() != height as usize {
            self.ray_x = (0..width)
                .map(|u| (f64::from(u) - self.cx) / self.fx)
                .collect();
            self.ray_y = (0..height)
                .map(|v| (f64::from(v) - self.cy) / self.fy)
                .collect();
        }
        Ok(())
    }

    /// Deprojects a depth image into `cloud` (organized, invalid pixels dropped); returns how many
    /// pixels were invalid.
    pub fn deproject(
        &mut self,
        img: &DepthImage,
        cloud: &mut PointCloud,
    ) -> Result<u64, DecodeError> {
        let err = |what: String| DecodeError { at: 0, what };
        let (bytes, metres_per_unit, float) = match img.encoding {
            "16UC1" | "mono16" => (2usize, self.depth_unit_m, false),
            "32FC1" => (4usize, 1.0, true),
            other => {
                return Err(err(format!(
                    "image encoding `{other}` is not a depth encoding (16UC1, mono16, 32FC1)"
                )));
            }
        };
        let (w, h) = (img.width as usize, img.height as usize);
        let row = w.saturating_mul(bytes);
        if h > 0 && (img.step as usize) < row {
            return Err(err(format!(
                "step {} is less than width {w} × {bytes}",
                img.step
            )));
        }
        let need = if h == 0 {
            0
        } else {
            (h - 1)
                .saturating_mul(img.step as usize)
                .saturating_add(row)
        };
        if img.data.len() < need {
            return Err(err(format!(
                "image data holds {} bytes, {w}x{h} at step {} need {need}",
                img.data.len(),
                img.step
            )));
        }
        // A depth image is taken all at once: no labels and no per-point times.
        cloud.labels = None;
        cloud.times = None;
        if w == 0 || h == 0 {
            cloud.clear();
            return Ok(0);
        }
        if let Err(e) = self.prepare(img.width, img.height) {
            cloud.clear();
            return Err(err(e));
        }
        cloud.organized = Some((img.width, img.height));
        // Every pixel is written in place and the write position moves on only past a valid one:
        // no branch per pixel. Sized once to the image (the buffer keeps its allocation, so only
        // the pixels beyond the previous frame's count are filled first); a local vector, which
        // the compiler keeps in registers.
        let mut out = std::mem::take(&mut cloud.points);
        out.resize(w * h, [0.0; 3]);
        let mut kept = 0usize;
        let step = img.step as usize;
        let big = img.is_bigendian;
        for (v, &ry) in self.ray_y.iter().enumerate().take(h) {
            let line = &img.data[v * step..v * step + row];
            let mut put = |rx: f64, z: f64| {
                out[kept] = [(rx * z) as f32, (ry * z) as f32, z as f32];
                kept += usize::from(z > 0.0 && z.is_finite());
            };
            if float {
                for (px, &rx) in line.chunks_exact(4).zip(&self.ray_x) {
                    let b = [px[0], px[1], px[2], px[3]];
                    let z = if big {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    };
                    put(rx, f64::from(z));
                }
            } else {
                for (px, &rx) in line.chunks_exact(2).zip(&self.ray_x) {
                    let raw = if big {
                        u16::from_be_bytes([px[0], px[1]])
                    } else {
                        u16::from_le_bytes([px[0], px[1]])
                    };
                    put(rx, f64::from(raw) * metres_per_unit);
                }
            }
        }
        out.truncate(kept);
        cloud.points = out;
        let invalid = (w * h - kept) as u64;
        Ok(invalid)
    }
}

/// The 16-bit depth image (millimetres, 0 for an invalid pixel) of an organized cloud in the
/// optical frame, pixel for pixel: each point's z rounded to the millimetre, 0 where the point is
/// not finite or not in front of the camera. Gives (width, pixels); an error when the cloud is not
/// a full width × height grid or a depth does not fit 16 bits.
pub fn depth_image_mm(cloud: &PointCloud) -> Result<(u32, Vec<u16>), String> {
    let Some((w, h)) = cloud.organized else {
        return Err("the cloud is not organized (no width × height grid)".to_string());
    };
    if cloud.points.len() != w as usize * h as usize {
        return Err(format!(
            "the cloud holds {} points, not its {w}x{h} grid's {}: keep invalid pixels (as NaN) \
             to make an image of it",
            cloud.points.len(),
            w as usize * h as usize
        ));
    }
    cloud
        .points
        .iter()
        .map(|p| {
            let z_mm = (f64::from(p[2]) * 1e3).round();
            if !(p.iter().all(|c| c.is_finite()) && z_mm > 0.0) {
                Ok(0)
            } else if z_mm <= f64::from(u16::MAX) {
                Ok(z_mm as u16)
            } else {
                Err(format!(
                    "a depth of {} m does not fit a 16-bit image in millimetres",
                    p[2]
                ))
            }
        })
        .collect::<Result<Vec<u16>, String>>()
        .map(|px| (w, px))
}

/// Parses the camera_calibration YAML subset startrack needs: `image_width`, `image_height` and
/// `camera_matrix: {rows: 3, cols: 3, data: [...]}` (block or flow style).
pub fn parse_camera_yaml(text: &str) -> Result<CameraModel, String> {
    let scalar = |key: &str| -> Result<u32, String> {
        text.lines()
            .find_map(|l| {
                let l = l.trim();
                l.strip_prefix(key)
                    .and_then(|r| r.trim_start().strip_prefix(':'))
                    .map(|v| v.trim().to_string())
            })
            .ok_or_else(|| format!("key {key} missing"))?
            .parse::<u32>()
            .map_err(|_| format!("key {key} is not a whole number"))
    };
    let width = scalar("image_width")?;
    let height = scalar("image_height")?;
    let at = text
        .find("camera_matrix")
        .ok_or("key camera_matrix missing")?;
    let rest = &text[at..];
    let data_at = rest.find("data").ok_or("key camera_matrix.data missing")?;
    let rest = &rest[data_at..];
    let open = rest
        .find('[')
        .ok_or("key camera_matrix.data: expected a [list]")?;
    let close = rest[open..]
        .find(']')
        .ok_or("key camera_matrix.data: unterminated [list]")?;
    let values: Vec<f64> = rest[open + 1..open + close]
        .split(',')
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| format!("key camera_matrix.data: `{s}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if values.len() != 9 {
        return Err(format!(
            "key camera_matrix.data: {} values, expected 9",
            values.len()
        ));
    }
    CameraModel::new(width, height, values[0], values[4], values[2], values[5])
}

/// A directory of 16-bit PNG depth images with a camera_info YAML.
pub struct DepthDirSource {
    dir: PathBuf,
    yaml: PathBuf,
    files: Vec<PathBuf>,
    stamps: Option<HashMap<String, f64>>,
    camera: CameraModel,
    rate_hz: f64,
    next: usize,
    buf: Vec<u8>,
    invalid: u64,
}

/// The camera_info YAML of a directory: `camera_info.yaml`/`.yml`, else the only YAML file holding a
/// `camera_matrix`.
fn find_camera_yaml(dir: &Path, entries: &[PathBuf]) -> Option<PathBuf> {
    for name in ["camera_info.yaml", "camera_info.yml"] {
        let p = dir.join(name);
        if p.is_file() {
            return Some(p);
        }
    }
    let yamls: Vec<&PathBuf> = entries
        .iter()
        .filter(|p| {
            matches!(p.extension().and_then(|e| e.to_str()), Some("yaml" | "yml"))
                && std::fs::read_to_string(p).is_ok_and(|t| t.contains("camera_matrix"))
        })
        .collect();
    (yamls.len() == 1).then(|| yamls[0].clone())
}

impl DepthDirSource {
    /// Opens `dir` when it holds `.png` files and a camera_info YAML; `Ok(None)` otherwise.
    pub fn open(dir: &Path, options: &OpenOptions) -> Result<Option<Self>, ReadError> {
        let entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| ReadError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        let mut files: Vec<PathBuf> = entries
            .iter()
            .filter(|p| {
                p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| e.eq_ignore_ascii_case("png"))
            })
            .cloned()
            .collect();
        if files.is_empty() {
            return Ok(None);
        }
        let Some(yaml) = find_camera_yaml(dir, &entries) else {
            return Ok(None);
        };
        files.sort();
        let text = std::fs::read_to_string(&yaml).map_err(|e| ReadError::io(&yaml, e))?;
        let camera = parse_camera_yaml(&text)
            .map_err(|what| ReadError::malformed(&yaml, "camera_info", what))?;
        let stamps = read_timestamps(&dir.join("timestamps.csv"))?;
        Ok(Some(Self {
            dir: dir.to_path_buf(),
            yaml,
            files,
            stamps,
            camera,
            rate_hz: options.rate_hz,
            next: 0,
            buf: Vec::new(),
            invalid: 0,
        }))
    }

    fn read(&mut self, index: usize) -> Result<Frame, ReadError> {
        let path = self.files[index].clone();
        let file = std::fs::File::open(&path).map_err(|e| ReadError::io(&path, e))?;
        let mut decoder = png::Decoder::new(BufReader::new(file));
        decoder.set_transformations(png::Transformations::IDENTITY);
        let png_err = |e: png::DecodingError| ReadError::malformed(&path, "PNG", e.to_string());
        let mut reader = decoder.read_info().map_err(png_err)?;
        let info = reader.info();
        let (width, height) = (info.width, info.height);
        if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen
        {
            return Err(ReadError::Unsupported {
                path: path.clone(),
                what: format!(
                    "PNG is {:?} {:?}-bit; depth images are 16-bit grayscale",
                    info.color_type, info.bit_depth as u8
                ),
            });
        }
        // The header's size must be the camera's, and what the file can hold, before allocating.
        if (width, height) != (self.camera.width, self.camera.height) {
            return Err(ReadError::malformed(
                &path,
                "PNG header",
                format!(
                    "image is {width}x{height}, the camera info {}x{}",
                    self.camera.width, self.camera.height
                ),
            ));
        }
        let file_len = std::fs::metadata(&path)
            .map_err(|e| ReadError::io(&path, e))?
            .len();
        let limit = crate::io::ros::bag::decompressed_limit(file_len);
        let size = reader
            .output_buffer_size()
            .filter(|&n| n as u64 <= limit)
            .ok_or_else(|| {
                ReadError::malformed(
                    &path,
                    "PNG header",
                    format!(
                        "{width}x{height} pixels of 16 bits exceed what {file_len} bytes can \
                         decompress to ({limit})"
                    ),
                )
            })?;
        self.buf.resize(size, 0);
        reader.next_frame(&mut self.buf).map_err(png_err)?;
        let img = DepthImage {
            stamp_ns: 0,
            height,
            width,
            encoding: "16UC1",
            is_bigendian: true,
            step: width * 2,
            data: &self.buf,
        };
        let mut cloud = PointCloud::default();
        self.invalid += self
            .camera
            .deproject(&img, &mut cloud)
            .map_err(|e| ReadError::malformed(&path, "image", e.what))?;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stamp_s = match &self.stamps {
            Some(s) => *s.get(&name).ok_or_else(|| {
                ReadError::malformed(
                    &self.dir.join("timestamps.csv"),
                    format!("file {name}"),
                    "no stamp for this image",
                )
            })?,
            None => index as f64 / self.rate_hz,
        };
        Ok(Frame { stamp_s, cloud })
    }
}

/// `timestamps.csv` (`file,stamp_s`) when it exists.
fn read_timestamps(path: &Path) -> Result<Option<HashMap<String, f64>>, ReadError> {
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::io(path, e))?;
    let mut out = HashMap::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let (file, stamp) = line.split_once(',').ok_or_else(|| {
            ReadError::malformed(path, format!("line {}", i + 1), "expected file,stamp_s")
        })?;
        let stamp: f64 = stamp.trim().parse().map_err(|_| {
            ReadError::malformed(path, format!("line {}", i + 1), "stamp_s is not a number")
        })?;
        let name = Path::new(file.trim())
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.insert(name, stamp);
    }
    Ok(Some(out))
}

impl Iterator for DepthDirSource {
    type Item = Result<Frame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        let i = self.next;
        if i >= self.files.len() {
            return None;
        }
        self.next += 1;
        Some(self.read(i))
    }
}

impl FrameSource for DepthDirSource {
    fn describe(&self) -> Vec<(String, String)> {
        let c = &self.camera;
        let mut out = vec![
            ("format".into(), "depth PNG directory (16-bit, mm)".into()),
            ("directory".into(), self.dir.display().to_string()),
            ("frames".into(), self.files.len().to_string()),
            ("camera info".into(), self.yaml.display().to_string()),
            (
                "intrinsics".into(),
                format!(
                    "{}x{} fx {} fy {} cx {} cy {}",
                    c.width, c.height, c.fx, c.fy, c.cx, c.cy
                ),
            ),
            ("point fields".into(), "x y z (deprojected depth)".into()),
            (
                "stamps".into(),
                if self.stamps.is_some() {
                    "timestamps.csv".into()
                } else {
                    format!("frame index / {} Hz", self.rate_hz)
                },
            ),
        ];
        if let Some(s) = &self.stamps
            && let (Some(a), Some(b)) = (
                s.values().copied().reduce(f64::min),
                s.values().copied().reduce(f64::max),
            )
        {
            out.push((
                "time span".into(),
                format!("{a:.9} .. {b:.9} s ({:.3} s)", b - a),
            ));
        }
        if self.next > 0 {
            out.push((
                "invalid pixels".into(),
                format!("{} in {} frames read", self.invalid, self.next),
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(depth_mm: &[u16]) -> Vec<u8> {
        depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect()
    }

    #[test]
    fn deprojects_exactly_and_drops_zero() {
        let mut cam = CameraModel::new(3, 2, 2.0, 4.0, 1.0, 0.5).unwrap();
        let data = image(&[1000, 0, 2000, 500, 500, 0]);
        let img = DepthImage {
            stamp_ns: 0,
            height: 2,
            width: 3,
            encoding: "16UC1",
            is_bigendian: false,
            step: 6,
            data: &data,
        };
        // A reused cloud: the previous frame's labels and times do not survive.
        let mut c = PointCloud {
            points: vec![[9.0; 3]; 7],
            labels: Some(vec![1; 7]),
            organized: None,
            times: Some(vec![0.1; 7]),
        };
        let invalid = cam.deproject(&img, &mut c).unwrap();
        assert_eq!(invalid, 2);
        assert_eq!((c.labels.as_ref(), c.times.as_ref()), (None, None));
        assert_eq!(c.len(), 4);
        // (u=0,v=0,z=1): x = (0-1)/2 = -0.5, y = (0-0.5)/4 = -0.125.
        assert_eq!(c.points[0], [-0.5, -0.125, 1.0]);
        assert_eq!(c.points[1], [1.0, -0.25, 2.0]);
        assert_eq!(c.points[2], [-0.25, 0.0625, 0.5]);
        assert_eq!(c.points[3], [0.0, 0.0625, 0.5]);
        assert_eq!(c.organized, Some((3, 2)));
    }

    #[test]
    fn size_mismatch_and_short_data_are_errors() {
        let mut cam = CameraModel::new(3, 2, 2.0, 4.0, 1.0, 0.5).unwrap();
        let data = [0u8; 10];
        let mut img = DepthImage {
            stamp_ns: 0,
            height: 2,
            width: 3,
            encoding: "16UC1",
            is_bigendian: false,
            step: 6,
            data: &data,
        };
        assert!(cam.deproject(&img, &mut PointCloud::default()).is_err());
        img.width = 2;
        img.step = 4;
        let e = cam.deproject(&img, &mut PointCloud::default()).unwrap_err();
        assert!(e.what.contains("camera info 3x2"), "{e}");
        img.encoding = "rgb8";
        assert!(cam.deproject(&img, &mut PointCloud::default()).is_err());
    }

    #[test]
    fn camera_yaml_block_and_flow() {
        let y = "image_width: 640\nimage_height: 480\ncamera_name: d435i\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [384.2, 0, 319.5,\n    0, 384.2, 236.4, 0, 0, 1]\ndistortion_model: plumb_bob\n";
        let c = parse_camera_yaml(y).unwrap();
        assert_eq!(
            (c.width, c.height, c.fx, c.fy, c.cx, c.cy),
            (640, 480, 384.2, 384.2, 319.5, 236.4)
        );
        let f = "image_width: 4\nimage_height: 2\ncamera_matrix: {rows: 3, cols: 3, data: [1, 0, 2, 0, 1, 1, 0, 0, 1]}\n";
        assert_eq!(parse_camera_yaml(f).unwrap().cx, 2.0);
        assert!(parse_camera_yaml("image_width: 4\n").is_err());
        assert!(parse_camera_yaml("image_width: 4\nimage_height: 2\ncamera_matrix:\n  data: [0, 0, 0, 0, 0, 0, 0, 0, 1]\n").is_err());
    }

    #[test]
    fn encoded_image_and_camera_info_read_back() {
        use crate::io::ros::cdr::Encoder;
        use crate::io::ros::msgs::{encode_camera_info, encode_depth_image};
        let mut e = Encoder::new();
        encode_camera_info(&mut e, 1.5, "cam", (3, 2), [2.0, 4.0, 1.0, 0.5]);
        let mut cam = CameraModel::parse_camera_info(e.as_bytes(), Encoding::Cdr).unwrap();
        assert_eq!(cam, CameraModel::new(3, 2, 2.0, 4.0, 1.0, 0.5).unwrap());
        encode_depth_image(&mut e, 1.5, "cam", 3, &[1000, 0, 2000, 500, 500, 0]);
        let img = DepthImage::parse(e.as_bytes(), Encoding::Cdr).unwrap();
        assert_eq!(
            (img.width, img.height, img.step, img.encoding),
            (3, 2, 6, "16UC1")
        );
        assert_eq!(img.stamp_ns, 1_500_000_000);
        let mut c = PointCloud::default();
        assert_eq!(cam.deproject(&img, &mut c).unwrap(), 2);
        assert_eq!(c.points[1], [1.0, -0.25, 2.0]);
        // And back to the image: invalid pixels are 0.
        let mut grid = c.clone();
        grid.points = vec![
            c.points[0],
            [f32::NAN; 3],
            c.points[1],
            c.points[2],
            c.points[3],
            [0.0, 0.0, -1.0],
        ];
        assert_eq!(
            depth_image_mm(&grid).unwrap(),
            (3, vec![1000, 0, 2000, 500, 500, 0])
        );
        assert!(depth_image_mm(&c).unwrap_err().contains("4 points"));
        grid.points[0][2] = 70.0;
        assert!(depth_image_mm(&grid).unwrap_err().contains("16-bit"));
        grid.organized = None;
        assert!(depth_image_mm(&grid).is_err());
    }
}
