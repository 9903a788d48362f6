//! Blickfeld Cube 1 CSV exports (docs/recordings.md, "Blickfeld CSV export"): directories of per-frame
//! files written by these tests in the recorder's layout (`X;Y;Z;...;TIMESTAMP`, values like
//! `-1.236718940734863281e+01`), other column sets and separators, ordering and stamps, errors, and a
//! mutation test (truncations and seeded byte flips) like `tests/io_bags.rs`.

use std::panic::AssertUnwindSafe;
use std::path::Path;
use std::process::Command;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use startrack::io::{OpenOptions, open as open_input};

/// A value as Blickfeld's recorder writes it: 18 decimals, a signed two-digit exponent.
fn blickfeld(v: f64) -> String {
    let s = format!("{v:.18e}");
    let (m, e) = s.split_once('e').unwrap();
    let e: i32 = e.parse().unwrap();
    format!("{m}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
}

const HEADER: &str = "X;Y;Z;DISTANCE;INTENSITY;POINT_ID;RETURN_ID;AMBIENT;TIMESTAMP";

/// Frame `k`: `n` points, TIMESTAMPs from `t0_ns` 1 ms apart; one row with a NaN coordinate.
fn frame_text(k: usize, n: usize, t0_ns: u64) -> String {
    let mut text = format!("{HEADER}\n");
    for i in 0..n {
        let p = [-12.367189407348633 + k as f64, 0.25 * i as f64, -0.5];
        let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let x = if i == 3 {
            "nan".to_string()
        } else {
            blickfeld(p[0])
        };
        text.push_str(&format!(
            "{x};{};{};{};{};{i};0;{};{}\n",
            blickfeld(p[1]),
            blickfeld(p[2]),
            blickfeld(d),
            blickfeld(100.0),
            blickfeld(3.0),
            t0_ns + 1_000_000 * i as u64
        ));
    }
    text
}

fn read(path: &Path) -> Vec<startrack::Frame> {
    open_input(path, &OpenOptions::default())
        .unwrap()
        .map(|f| f.unwrap())
        .collect()
}

#[test]
fn recorder_export_reads_in_timestamp_order_stamped_mid_scan() {
    assert_eq!(blickfeld(-12.367189407348633), "-1.236718940734863281e+01");
    let dir = tempfile::tempdir().unwrap();
    // Names out of time order: the TIMESTAMP column decides.
    let t0 = 1_700_000_000_000_000_000u64;
    for (name, k) in [("b.csv", 0), ("a.csv", 2), ("c.csv", 1)] {
        let t = t0 + k as u64 * 227_000_000;
        std::fs::write(dir.path().join(name), frame_text(k, 10, t)).unwrap();
    }
    std::fs::write(dir.path().join("notes.csv"), "file,comment\na,b\n").unwrap();
    let frames = read(dir.path());
    assert_eq!(frames.len(), 3);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.cloud.len(), 9, "the NaN row is dropped");
        assert_eq!(
            f.cloud.points[0][0],
            (-12.367189407348633 + k as f64) as f32
        );
        let want = (t0 + k as u64 * 227_000_000 + 4_500_000) as f64 / 1e9;
        assert!((f.stamp_s - want).abs() < 1e-6, "{} vs {want}", f.stamp_s);
        // Each point's TIMESTAMP from the stamp: rows 0..10 are 1 ms apart, 4.5 ms before the
        // middle to 4.5 ms after it; row 3 (NaN) is gone with its time.
        let times = f
            .cloud
            .times
            .as_ref()
            .expect("a TIMESTAMP column gives times");
        assert_eq!(times.len(), 9);
        for (&t, i) in times.iter().zip([0, 1, 2, 4, 5, 6, 7, 8, 9]) {
            let want = (i as f64 - 4.5) * 1e-3;
            assert!((f64::from(t) - want).abs() < 1e-9, "row {i}: {t} vs {want}");
        }
    }
    // One file is one frame.
    let one = read(&dir.path().join("a.csv"));
    assert_eq!(one.len(), 1);
    assert_eq!(
        one[0].cloud.points[0][0],
        (-12.367189407348633 + 2.0) as f32
    );
    // `startrack info` says what it is.
    let out = Command::new(env!("CARGO_BIN_EXE_startrack"))
        .args(["info", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("CSV export") && text.contains("frames: 3"),
        "{text}"
    );
}

#[test]
fn other_columns_and_commas_read_by_name_order_and_rate() {
    let dir = tempfile::tempdir().unwrap();
    for k in [10, 9, 1] {
        std::fs::write(
            dir.path().join(format!("frame_{k}.csv")),
            format!("intensity,z,y,x\n5,0.5,1.5,{k}\n6,0.5,2.5,{k}\n"),
        )
        .unwrap();
    }
    let options = OpenOptions {
        rate_hz: 4.0,
        ..OpenOptions::default()
    };
    let frames: Vec<_> = open_input(dir.path(), &options)
        .unwrap()
        .map(|f| f.unwrap())
        .collect();
    let xs: Vec<f32> = frames.iter().map(|f| f.cloud.points[0][0]).collect();
    assert_eq!(xs, [1.0, 9.0, 10.0]);
    assert_eq!(frames[2].stamp_s, 0.5);
    assert_eq!(frames[0].cloud.times, None, "no TIMESTAMP column, no times");
    assert_eq!(frames[0].cloud.points[1], [1.0, 2.5, 0.5]);
}

#[test]
fn bad_rows_name_the_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.csv");
    std::fs::write(
        &p,
        format!("{HEADER}\n1;2;3;4;5;6;7;8;9\n1;oops;3;4;5;6;7;8;9\n"),
    )
    .unwrap();
    let e = read_err(dir.path());
    assert!(
        e.contains("f.csv: line 3, column y: `oops` is not a number"),
        "{e}"
    );
    std::fs::write(&p, format!("{HEADER}\n1;2;3;4;5;6;7;8;later\n")).unwrap();
    assert!(read_err(dir.path()).contains("column TIMESTAMP"));
    std::fs::write(&p, "a;b;c\n1;2;3\n").unwrap();
    let e = open_input(&p, &OpenOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("f.csv: line 1") && e.contains("x, y and z"),
        "{e}"
    );
}

fn read_err(path: &Path) -> String {
    let mut source = open_input(path, &OpenOptions::default()).unwrap();
    source
        .find_map(|f| f.err())
        .map(|e| e.to_string())
        .expect("an error")
}

#[test]
fn damaged_exports_give_one_line_errors_never_panics() {
    let original = frame_text(0, 40, 1_000_000_000);
    let bytes = original.as_bytes();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame.csv");
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut cases: Vec<Vec<u8>> = (0..40)
        .map(|_| bytes[..rng.random_range(0..bytes.len())].to_vec())
        .collect();
    for m in 0..60 {
        let mut b = bytes.to_vec();
        for _ in 0..1 + m % 4 {
            let i = rng.random_range(0..b.len());
            b[i] ^= 1 << rng.random_range(0..8);
        }
        cases.push(b);
    }
    for (m, b) in cases.into_iter().enumerate() {
        std::fs::write(&path, &b).unwrap();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            let mut errors = Vec::new();
            for p in [dir.path(), path.as_path()] {
                match open_input(p, &OpenOptions::default()) {
                    Ok(mut s) => {
                        let _ = s.describe();
                        errors.extend(s.by_ref().filter_map(|f| f.err()).map(|e| e.to_string()));
                        let _ = s.describe();
                    }
                    Err(e) => errors.push(e.to_string()),
                }
            }
            errors
        }))
        .unwrap_or_else(|_| panic!("case {m}: panicked"));
        for e in r {
            assert!(
                e.contains("frame.csv") || e.contains(dir.path().to_str().unwrap()),
                "case {m}: {e}"
            );
            assert_eq!(e.lines().count(), 1, "case {m}: {e}");
        }
    }
}
