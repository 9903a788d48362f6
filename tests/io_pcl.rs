//! The PCD and PLY readers on PCL's own test files (vendored in `tests/data/realdata/pcl/`),
//! checked against naive decoders written here; hostile input (truncations, byte flips, lying headers)
//! is a named error, never a panic,
//! and runs in 256 MB of address space; write → read round trips;
//! `io::open` and `startrack info` on these files.

use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use startrack::PointCloud;
use startrack::internals::io::pcd::{read_pcd_bytes, read_pcd_file, write_binary, write_file};
use startrack::internals::io::ply::read_ply_bytes;
use startrack::io::OpenOptions;

/// PCL's test files, vendored (origins and licence: `tests/data/README.md`).
const PCL_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/realdata/pcl");

fn pcl(name: &str) -> PathBuf {
    Path::new(PCL_DIR).join(name)
}

fn bytes(name: &str) -> Vec<u8> {
    std::fs::read(pcl(name)).unwrap_or_else(|e| panic!("{}: {e}", pcl(name).display()))
}

const PCD_FILES: [&str; 5] = [
    "bunny.pcd",
    "sac_plane_test.pcd",
    "colored_cloud.pcd",
    "milk.pcd",
    "table_scene_mug_stereo_textured.pcd",
];

/// The byte after the line `marker` (the data start), found naively.
fn after_line(bytes: &[u8], marker: &[u8]) -> usize {
    let at = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("marker in file");
    at + marker.len()
}

/// x y z of every line after `DATA ascii` (x y z are the first three columns in PCL's ascii files).
fn naive_ascii_xyz(bytes: &[u8]) -> Vec<[f32; 3]> {
    let data = &bytes[after_line(bytes, b"DATA ascii\n")..];
    std::str::from_utf8(data)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f32> = l
                .split_whitespace()
                .take(3)
                .map(|t| t.parse().unwrap())
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

fn f32_le(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// A plain LZF decoder (liblzf's lzf_d.c, trusting its input): the oracle for the reader's.
fn naive_lzf(input: &[u8]) -> Vec<u8> {
    let mut out: Vec<u8> = Vec::new();
    let mut i = 0;
    while i < input.len() {
        let ctrl = input[i] as usize;
        i += 1;
        if ctrl < 32 {
            out.extend_from_slice(&input[i..i + ctrl + 1]);
            i += ctrl + 1;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += input[i] as usize;
                i += 1;
            }
            let back = ((ctrl & 0x1f) << 8) + input[i] as usize + 1;
            i += 1;
            for _ in 0..len + 2 {
                out.push(out[out.len() - back]);
            }
        }
    }
    out
}

/// The decompressed field-after-field block of a binary_compressed file, and its point count.
fn naive_compressed_block(bytes: &[u8], points: usize) -> Vec<u8> {
    let at = after_line(bytes, b"DATA binary_compressed\n");
    let compressed = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let raw = naive_lzf(&bytes[at + 8..at + 8 + compressed]);
    assert_eq!(raw.len() % points, 0);
    raw
}

#[test]
fn bunny_ascii_v05() {
    let b = bytes("bunny.pcd");
    let pcd = read_pcd_bytes(&b, &pcl("bunny.pcd")).unwrap();
    assert_eq!(pcd.header.version, ".5");
    assert_eq!(pcd.cloud.len(), 397);
    assert_eq!(pcd.cloud.points[0], [0.0054216, 0.11349, 0.040749]);
    assert_eq!(pcd.cloud.points[396], [-0.07793, 0.17516, -0.0444]);
    assert_eq!(pcd.cloud.points, naive_ascii_xyz(&b));
    assert_eq!(pcd.cloud.labels, None);
    assert_eq!(pcd.cloud.organized, None);
}

#[test]
#[allow(clippy::excessive_precision)] // the values exactly as the file writes them
fn sac_plane_ascii_with_normals() {
    let b = bytes("sac_plane_test.pcd");
    let pcd = read_pcd_bytes(&b, &pcl("sac_plane_test.pcd")).unwrap();
    assert_eq!(pcd.cloud.len(), 3283);
    assert_eq!(pcd.header.fields.len(), 7);
    assert_eq!(pcd.cloud.points[0], [1.068, 0.094720997, -0.016231]);
    assert_eq!(pcd.cloud.points[3282], [1.2798001, -0.41073, -0.18623]);
    assert_eq!(pcd.cloud.points, naive_ascii_xyz(&b));
}

#[test]
fn colored_cloud_binary_matches_raw_bytes() {
    let b = bytes("colored_cloud.pcd");
    let pcd = read_pcd_bytes(&b, &pcl("colored_cloud.pcd")).unwrap();
    assert_eq!(pcd.cloud.len(), 1000);
    assert_eq!(pcd.header.point_size, 32);
    assert_eq!(pcd.cloud.organized, Some((1, 1000)));
    let data = after_line(&b, b"DATA binary\n");
    assert_eq!(data, 241);
    assert_eq!(pcd.cloud.points[0], [-0.8550515, -0.6315086, 1.467]);
    for (i, p) in pcd.cloud.points.iter().enumerate() {
        let at = data + 32 * i;
        assert_eq!(*p, [f32_le(&b, at), f32_le(&b, at + 4), f32_le(&b, at + 8)]);
    }
}

#[test]
fn milk_binary_compressed_matches_a_naive_decoder() {
    let b = bytes("milk.pcd");
    let pcd = read_pcd_bytes(&b, &pcl("milk.pcd")).unwrap();
    let n = 13704;
    assert_eq!(pcd.cloud.len(), n);
    assert_eq!(pcd.dropped_non_finite, 0);
    let raw = naive_compressed_block(&b, n);
    assert_eq!(raw.len(), n * 12);
    for (i, p) in pcd.cloud.points.iter().enumerate() {
        let xyz = [0, 1, 2].map(|f| f32_le(&raw, 4 * (f * n + i)));
        assert_eq!(*p, xyz, "point {i}");
    }
    // A milk carton about 0.1 m across: the values are sane, not merely self-consistent.
    for axis in 0..3 {
        let lo = pcd
            .cloud
            .points
            .iter()
            .map(|p| p[axis])
            .fold(f32::MAX, f32::min);
        let hi = pcd
            .cloud
            .points
            .iter()
            .map(|p| p[axis])
            .fold(f32::MIN, f32::max);
        assert!(hi - lo > 0.01 && hi - lo < 1.0, "axis {axis}: {lo}..{hi}");
    }
}

#[test]
fn table_scene_organized_with_68_percent_valid() {
    let b = bytes("table_scene_mug_stereo_textured.pcd");
    let pcd = read_pcd_bytes(&b, &pcl("table_scene_mug_stereo_textured.pcd")).unwrap();
    assert_eq!(pcd.cloud.organized, Some((640, 480)));
    assert_eq!(pcd.cloud.len(), 209_280);
    assert_eq!(pcd.dropped_non_finite, 307_200 - 209_280);
    // Independently: decompress naively, keep the NaN-free points in order (fields x y z rgba, 4 bytes).
    let n = 307_200;
    let raw = naive_compressed_block(&b, n);
    assert_eq!(raw.len(), n * 16);
    let finite: Vec<[f32; 3]> = (0..n)
        .map(|i| [0, 1, 2].map(|f| f32_le(&raw, 4 * (f * n + i))))
        .filter(|p| p.iter().all(|v| !v.is_nan()))
        .collect();
    assert_eq!(finite.len(), 209_280);
    assert_eq!(pcd.cloud.points, finite);
    let valid = pcd.cloud.len() as f64 / n as f64;
    assert!((valid - 0.681).abs() < 0.0005, "{valid}");
}

#[test]
fn cube_ply_24_vertices() {
    let b = bytes("cube.ply");
    let ply = read_ply_bytes(&b, &pcl("cube.ply")).unwrap();
    assert_eq!(ply.cloud.len(), 24);
    assert_eq!(
        ply.elements,
        vec![("vertex".into(), 24), ("face".into(), 12)]
    );
    let data = after_line(&b, b"end_header\n");
    for (i, p) in ply.cloud.points.iter().enumerate() {
        let at = data + 12 * i;
        assert_eq!(*p, [f32_le(&b, at), f32_le(&b, at + 4), f32_le(&b, at + 8)]);
        assert!(p.iter().all(|v| v.abs() == 1.0), "{p:?}");
    }
    // The 8 corners of the unit cube, each shared by 3 faces' vertices.
    let mut corners = ply.cloud.points.clone();
    corners.sort_by(|a, b| a.partial_cmp(b).unwrap());
    corners.dedup();
    assert_eq!(corners.len(), 8);
}

/// Reads `bytes` as the format of `name`; the point count and the number declared, on success.
fn read_any(name: &str, bytes: &[u8]) -> Result<(usize, usize), String> {
    let path = pcl(name);
    if name.ends_with(".ply") {
        read_ply_bytes(bytes, &path)
            .map(|p| {
                (
                    p.cloud.len() + p.dropped_non_finite,
                    p.elements[0].1 as usize,
                )
            })
            .map_err(|e| e.to_string())
    } else {
        read_pcd_bytes(bytes, &path)
            .map(|p| (p.cloud.len() + p.dropped_non_finite, p.header.points))
            .map_err(|e| e.to_string())
    }
}

/// Reading a mutant never panics, names the file when it fails, and accounts for every point it
/// declares when it succeeds.
fn check_mutant(name: &str, mutant: &[u8], what: &str) -> bool {
    match read_any(name, mutant) {
        Ok((seen, declared)) => {
            assert_eq!(seen, declared, "{name} {what}: points lost");
            true
        }
        Err(e) => {
            assert!(
                e.starts_with(&pcl(name).display().to_string()),
                "{name} {what}: {e}"
            );
            false
        }
    }
}

#[test]
fn truncated_real_files_are_errors_not_panics() {
    for name in PCD_FILES.iter().copied().chain(["cube.ply"]) {
        let b = bytes(name);
        let (full, _) = read_any(name, &b).unwrap();
        // Every length through the header and the first data bytes, then ~300 spread over the rest.
        let mut lengths: Vec<usize> = (0..b.len().min(600)).collect();
        lengths.extend((0..300).map(|k| 600 + k * (b.len().saturating_sub(600)) / 300));
        let mut errors = 0;
        for len in lengths.into_iter().filter(|&l| l < b.len()) {
            if !check_mutant(name, &b[..len], &format!("cut at {len}")) {
                errors += 1;
                continue;
            }
            // A cut that reads fine may only lose trailing padding or the end of an ascii number.
            let (seen, _) = read_any(name, &b[..len]).unwrap();
            assert_eq!(seen, full, "{name} cut at {len} read fewer points");
        }
        assert!(errors > 500, "{name}: only {errors} cuts were errors");
    }
}

#[test]
fn byte_flips_in_real_files_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for name in PCD_FILES.iter().copied().chain(["cube.ply"]) {
        let b = bytes(name);
        let header_len = 250.min(b.len());
        let mut errors = 0;
        for k in 0..300 {
            let mut m = b.clone();
            for _ in 0..rng.random_range(1..=4) {
                // Half the flips hit the header, where they do the most damage.
                let at = if k % 2 == 0 {
                    rng.random_range(0..header_len)
                } else {
                    rng.random_range(0..m.len())
                };
                m[at] ^= rng.random_range(1..=255u8);
            }
            if !check_mutant(name, &m, &format!("mutant {k}")) {
                errors += 1;
            }
        }
        assert!(
            errors > 50,
            "{name}: only {errors} of 300 mutants were errors"
        );
    }
}

/// `name`'s bytes with the header text `from` replaced by `to`.
fn edited(name: &str, from: &str, to: &str) -> Vec<u8> {
    let b = bytes(name);
    let at = b
        .windows(from.len())
        .position(|w| w == from.as_bytes())
        .unwrap_or_else(|| panic!("`{from}` in {name}"));
    let mut out = b[..at].to_vec();
    out.extend_from_slice(to.as_bytes());
    out.extend_from_slice(&b[at + from.len()..]);
    out
}

fn pcd_error(name: &str, b: &[u8]) -> String {
    let e = read_pcd_bytes(b, &pcl(name))
        .expect_err("an error")
        .to_string();
    assert!(e.starts_with(&pcl(name).display().to_string()), "{e}");
    e
}

#[test]
fn lying_headers_in_real_files_are_named_errors() {
    let huge = "WIDTH 1000000\nHEIGHT 1000000\nVIEWPOINT 0 0 0 0 1 0 0\nPOINTS 1000000000000";
    let table = "table_scene_mug_stereo_textured.pcd";
    let cases = [
        (
            "colored_cloud.pcd",
            edited(
                "colored_cloud.pcd",
                "WIDTH 1\nHEIGHT 1000\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1000",
                huge,
            ),
            "binary data truncated: 1000000000000 points",
        ),
        (
            table,
            edited(
                table,
                "WIDTH 640\nHEIGHT 480\nVIEWPOINT 0 0 0 0 1 0 0\nPOINTS 307200",
                huge,
            ),
            "uncompressed size 4915200 is not 1000000000000 points",
        ),
        (
            "bunny.pcd",
            edited(
                "bunny.pcd",
                "WIDTH 397\nHEIGHT 1\nPOINTS 397",
                "WIDTH 1000000000000\nHEIGHT 1\nPOINTS 1000000000000",
            ),
            "WIDTH 1000000000000 is larger",
        ),
        (
            "bunny.pcd",
            edited("bunny.pcd", "POINTS 397", "POINTS 398"),
            "POINTS 398 is not WIDTH 397",
        ),
        (
            "bunny.pcd",
            edited(
                "bunny.pcd",
                "WIDTH 397\nHEIGHT 1\nPOINTS 397",
                "WIDTH 400\nHEIGHT 1\nPOINTS 400",
            ),
            "400 points declared, 397 found",
        ),
        (
            "milk.pcd",
            edited("milk.pcd", "SIZE 4 4 4", "SIZE 4 4 3"),
            "field z: TYPE `F` with SIZE 3",
        ),
        (
            "milk.pcd",
            edited("milk.pcd", "TYPE F F F", "TYPE F F Q"),
            "TYPE `Q`",
        ),
        (
            "milk.pcd",
            edited("milk.pcd", "DATA binary_compressed\n", ""),
            "DATA line missing?",
        ),
        (
            "milk.pcd",
            edited("milk.pcd", "WIDTH 13704", "WIDTH 13705"),
            "POINTS 13704 is not WIDTH 13705",
        ),
        (
            "milk.pcd",
            edited(
                "milk.pcd",
                "WIDTH 13704\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 13704",
                "WIDTH 13703\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 13703",
            ),
            "uncompressed size 164448 is not 13703 points",
        ),
    ];
    for (name, b, expected) in cases {
        let e = pcd_error(name, &b);
        assert!(e.contains(expected), "`{e}` lacks `{expected}`");
    }
}

#[test]
fn corrupt_lzf_in_milk_is_a_named_error() {
    let b = bytes("milk.pcd");
    let data = after_line(&b, b"DATA binary_compressed\n");
    // The first LZF token made a back reference: nothing precedes it.
    let mut m = b.clone();
    m[data + 8] = 0xE0;
    let e = pcd_error("milk.pcd", &m);
    assert!(e.contains("corrupt LZF data") && e.contains("byte"), "{e}");
    // The compressed size shortened by a third: the stream ends early.
    let mut m = b.clone();
    m[data..data + 4].copy_from_slice(&(88836u32 * 2 / 3).to_le_bytes());
    let e = pcd_error("milk.pcd", &m);
    assert!(
        e.contains("corrupt LZF data") || e.contains("decompressed to"),
        "{e}"
    );
    // A compressed size beyond the file.
    let mut m = b.clone();
    m[data..data + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = pcd_error("milk.pcd", &m);
    assert!(e.contains("compressed bytes declared"), "{e}");
}

#[test]
fn write_then_read_round_trips() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for n in [0usize, 1, 2, 1000] {
        let points: Vec<[f32; 3]> = (0..n)
            .map(|_| [0, 1, 2].map(|_| rng.random_range(-50.0f32..50.0)))
            .collect();
        let labels: Vec<u8> = (0..n).map(|_| rng.random_range(0..=1u8)).collect();
        for labels in [None, Some(labels)] {
            let cloud = PointCloud {
                points: points.clone(),
                labels,
                organized: None,
                times: None,
            };
            let mut b = Vec::new();
            write_binary(&mut b, &cloud).unwrap();
            let pcd = read_pcd_bytes(&b, Path::new("mem.pcd")).unwrap();
            assert_eq!(pcd.cloud, cloud);
            assert_eq!(pcd.dropped_non_finite, 0);
        }
    }
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("frame.pcd");
    let cloud = PointCloud {
        points: vec![[1.0, 2.0, 3.0], [-4.5, 0.0, 1e-3]],
        labels: Some(vec![0, 1]),
        organized: None,
        times: None,
    };
    write_file(&path, &cloud).unwrap();
    assert_eq!(read_pcd_file(&path).unwrap().cloud, cloud);
}

#[test]
fn reading_a_file_equals_reading_its_bytes() {
    for name in PCD_FILES {
        let from_file = read_pcd_file(&pcl(name)).unwrap();
        assert_eq!(
            from_file,
            read_pcd_bytes(&bytes(name), &pcl(name)).unwrap(),
            "{name}"
        );
    }
    // A labelled binary file of several stream blocks (13-byte points do not divide 64 KiB), with
    // NaN points spread through it, and cut short.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = 20_000;
    let points: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            let nan = if i % 7 == 3 { f32::NAN } else { 0.0 };
            [rng.random_range(-5.0f32..5.0), nan, i as f32]
        })
        .collect();
    let labels: Vec<u8> = (0..n).map(|i| (i % 3) as u8).collect();
    let cloud = PointCloud {
        points,
        labels: Some(labels),
        organized: None,
        times: None,
    };
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("nan.pcd");
    write_file(&path, &cloud).unwrap();
    let b = std::fs::read(&path).unwrap();
    let from_file = read_pcd_file(&path).unwrap();
    assert_eq!(from_file, read_pcd_bytes(&b, &path).unwrap());
    assert_eq!(
        from_file.dropped_non_finite,
        (0..n).filter(|i| i % 7 == 3).count()
    );
    assert_eq!(from_file.cloud.len() + from_file.dropped_non_finite, n);
    for (p, l) in from_file
        .cloud
        .points
        .iter()
        .zip(from_file.cloud.labels.as_ref().unwrap())
    {
        assert_eq!(*l, (p[2] as usize % 3) as u8, "label follows its point");
    }
    // A header longer than the 64 KiB first read: 20 000 one-byte padding fields.
    let pads = 20_000;
    let mut long = format!(
        "VERSION 0.7\nFIELDS x y z{}\nSIZE 4 4 4{}\nTYPE F F F{}\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA binary\n",
        " _".repeat(pads),
        " 1".repeat(pads),
        " U".repeat(pads)
    )
    .into_bytes();
    assert!(long.len() > 64 * 1024);
    for i in 0..3 {
        for v in [i as f32, 1.0, 2.0] {
            long.extend_from_slice(&v.to_le_bytes());
        }
        long.extend(std::iter::repeat_n(0xEE, pads));
    }
    let long_path = tmp.path().join("long.pcd");
    std::fs::write(&long_path, &long).unwrap();
    let from_file = read_pcd_file(&long_path).unwrap();
    assert_eq!(
        from_file.cloud.points,
        vec![[0.0, 1.0, 2.0], [1.0, 1.0, 2.0], [2.0, 1.0, 2.0]]
    );
    for cut in [b.len() - 1, b.len() - 13, 100_000, 300, 10] {
        std::fs::write(&path, &b[..cut]).unwrap();
        let from_file = read_pcd_file(&path).unwrap_err().to_string();
        assert_eq!(
            from_file,
            read_pcd_bytes(&b[..cut], &path).unwrap_err().to_string()
        );
    }
}

#[test]
fn open_input_reads_the_pcl_folder_as_frames() {
    let source = startrack::io::open(&pcl(""), &OpenOptions::default()).unwrap();
    let describe = source.describe();
    assert!(
        describe.contains(&("frames".into(), "6".into())),
        "{describe:?}"
    );
    let frames: Vec<_> = source.map(|f| f.unwrap()).collect();
    // Name order: bunny, colored_cloud, cube.ply, milk, sac_plane_test, table_scene; 10 Hz stamps.
    let sizes: Vec<usize> = frames.iter().map(|f| f.cloud.len()).collect();
    assert_eq!(sizes, vec![397, 1000, 24, 13704, 3283, 209_280]);
    assert_eq!(frames[5].stamp_s, 0.5);
}

#[test]
fn open_input_on_one_file_and_on_other_things() {
    let table = pcl("table_scene_mug_stereo_textured.pcd");
    let source = startrack::io::open(&table, &OpenOptions::default()).unwrap();
    let describe = source.describe();
    assert!(
        describe.contains(&("points".into(), "209280".into())),
        "{describe:?}"
    );
    assert!(describe.contains(&("organized".into(), "640 x 480 (width x height)".into())));
    let readme = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data")).join("README.md");
    let e = startrack::io::open(&readme, &OpenOptions::default())
        .err()
        .expect("an error");
    assert!(
        e.to_string().contains("README.md") && e.to_string().contains(".pcd or .ply"),
        "{e}"
    );
    let with_topic = OpenOptions {
        topic: Some("/points".into()),
        ..Default::default()
    };
    let e = startrack::io::open(&table, &with_topic)
        .err()
        .expect("an error");
    assert!(
        e.to_string()
            .contains("topic `/points` given, but this is not a bag"),
        "{e}"
    );
    let missing = pcl("missing.pcd");
    let e = startrack::io::open(&missing, &OpenOptions::default())
        .err()
        .expect("an error");
    assert!(e.to_string().contains("missing.pcd"), "{e}");
}

#[test]
fn info_prints_points_and_organized_size() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_startrack"))
        .arg("info")
        .arg(pcl("table_scene_mug_stereo_textured.pcd"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("\npoints: 209280\n"), "{text}");
    assert!(text.contains("organized: 640 x 480"), "{text}");
    assert!(text.contains("fields: x F4, y F4, z F4, rgba U4"), "{text}");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_startrack"))
        .arg("info")
        .arg(pcl("nothing-here"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing-here"));
}

/// Runs `startrack info FILE` with its address space limited to 256 MB: a reader that reserved what a
/// lying header claims would abort instead of printing the named error.
fn info_in_256_mb(file: &Path) -> (bool, String) {
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 262144 && exec \"$0\" info \"$1\"")
        .arg(env!("CARGO_BIN_EXE_startrack"))
        .arg(file)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn lying_sizes_allocate_nothing_they_claim() {
    let tmp = tempfile::tempdir().unwrap();
    let table = "table_scene_mug_stereo_textured.pcd";
    // The real 307k-point cloud reads within the limit.
    let (ok, stderr) = info_in_256_mb(&pcl(table));
    assert!(ok, "{stderr}");
    // 268 M points x 16 bytes = 4294967280, stored in the uncompressed size field too: LZF cannot
    // make that from 1.7 MB, so it must be refused before reserving 4.3 GB.
    let mut b = edited(
        table,
        "WIDTH 640\nHEIGHT 480\nVIEWPOINT 0 0 0 0 1 0 0\nPOINTS 307200",
        "WIDTH 268435455\nHEIGHT 1\nVIEWPOINT 0 0 0 0 1 0 0\nPOINTS 268435455",
    );
    let data = after_line(&b, b"DATA binary_compressed\n");
    b[data + 4..data + 8].copy_from_slice(&4_294_967_280u32.to_le_bytes());
    let cases = [
        ("lzf.pcd", b, "cannot come from 1722056 LZF bytes"),
        (
            "binary.pcd",
            edited(
                "colored_cloud.pcd",
                "WIDTH 1\nHEIGHT 1000",
                "WIDTH 1000000\nHEIGHT 1000000",
            ),
            "POINTS 1000 is not WIDTH 1000000",
        ),
        (
            "ascii.pcd",
            edited(
                "sac_plane_test.pcd",
                "WIDTH 3283\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3283",
                "WIDTH 4000000000\nHEIGHT 4000\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 16000000000000",
            ),
            "16000000000000 points declared, 3283 found",
        ),
        (
            "binary2.pcd",
            edited(
                "colored_cloud.pcd",
                "WIDTH 1\nHEIGHT 1000\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1000",
                "WIDTH 4000000000\nHEIGHT 250\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1000000000000",
            ),
            "binary data truncated: 1000000000000 points",
        ),
        (
            "mesh.ply",
            {
                let b = bytes("cube.ply");
                let mut out = b.clone();
                let at = b.windows(9).position(|w| w == b"vertex 24").unwrap();
                out.splice(at..at + 9, b"vertex 4000000000".iter().copied());
                out
            },
            "claims 4000000000 items",
        ),
    ];
    for (name, b, expected) in cases {
        let file = tmp.path().join(name);
        std::fs::write(&file, b).unwrap();
        let (ok, stderr) = info_in_256_mb(&file);
        assert!(!ok);
        assert!(
            stderr.contains(name) && stderr.contains(expected),
            "{name}: {stderr}"
        );
    }
}
