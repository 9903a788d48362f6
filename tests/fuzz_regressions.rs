//! Inputs the fuzz targets (`fuzz/`) found to crash a reader, kept in `tests/data/fuzz/` as found,
//! each read the way its target reads it: now an error or an empty result, never a panic or an
//! allocation of what the header claims.

use std::path::{Path, PathBuf};

use startrack::PointCloud;
use startrack::internals::io::cdr::Encoding;
use startrack::internals::io::pointcloud2::PointCloud2;
use startrack::io::OpenOptions;

fn fuzz_data(name: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/fuzz")).join(name)
}

/// `cdr_pointcloud2`: a CDR PointCloud2 of width 0 and 116 rows whose row_step (25 << 24) points
/// far past its empty data. Decoding sliced rows past the end (a panic); no points now.
#[test]
fn a_pointcloud2_without_points_but_long_rows_decodes_to_nothing() {
    let bytes = std::fs::read(fuzz_data("pointcloud2_no_points_long_rows.bin")).unwrap();
    // The target's first byte chooses the encoding (even: CDR).
    assert_eq!(bytes[0] & 1, 0);
    let msg = PointCloud2::parse(&bytes[1..], Encoding::Cdr).unwrap();
    assert_eq!(msg.width, 0);
    assert!(msg.height > 1 && msg.data.is_empty(), "{} rows", msg.height);
    let mut cloud = PointCloud::default();
    cloud.points.push([1.0, 2.0, 3.0]);
    let dropped = msg.decode_into(&mut cloud).unwrap();
    assert!(cloud.points.is_empty() && cloud.organized.is_none());
    assert_eq!(dropped, Default::default());
}

/// A depth PNG folder holding `png` as its one frame, with a camera of `width`×`height`.
fn depth_folder(dir: &Path, png: &[u8], width: u32, height: u32) -> PathBuf {
    let folder = dir.join(format!("depth_{width}x{height}"));
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::write(folder.join("000000.png"), png).unwrap();
    std::fs::write(
        folder.join("camera_info.yaml"),
        format!(
            "image_width: {width}\nimage_height: {height}\ncamera_name: fuzz\ncamera_matrix:\n  \
             rows: 3\n  cols: 3\n  data: [2.0, 0.0, 2.0, 0.0, 2.0, 1.5, 0.0, 0.0, 1.0]\n"
        ),
    )
    .unwrap();
    folder
}

fn first_frame_error(folder: &Path) -> String {
    let mut source = startrack::io::open(folder, &OpenOptions::default()).unwrap();
    let err = source.next().expect("one frame").unwrap_err().to_string();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("000000.png: PNG header"), "{err}");
    err
}

/// `depth_png`: an 82-byte PNG whose header claims 196 612 × 2 752 515 16-bit pixels: the reader
/// allocated the 1 TB output buffer before decoding. Now the header is checked against the camera
/// and against what the file can decompress to (1032× its size, at least 1 MiB) first.
#[test]
fn a_depth_png_claiming_a_terabyte_is_refused_before_allocating() {
    let png = std::fs::read(fuzz_data("depth_png_huge_header.png")).unwrap();
    assert_eq!(png.len(), 82);
    let dir = tempfile::tempdir().unwrap();
    let e = first_frame_error(&depth_folder(dir.path(), &png, 4, 3));
    assert!(
        e.contains("image is 196612x2752515, the camera info 4x3"),
        "{e}"
    );
    // A camera claiming the same size: the file's size is what refuses it.
    let e = first_frame_error(&depth_folder(dir.path(), &png, 196_612, 2_752_515));
    assert!(
        e.contains("exceed what 82 bytes can decompress to (1048576)"),
        "{e}"
    );
}
