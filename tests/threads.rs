//! `startrack track --threads 2` (frames read ahead on a second thread) writes what `--threads 1`
//! writes, frame for frame, on a camera run and on a run whose input breaks part-way.

use super::cli::{ok, startrack};

const FILES: [&str; 3] = ["detections.csv", "candidates.csv", "tracks.csv"];

/// `track` on `input` with `threads`, into `out`; the binary's output.
fn track(input: &str, out: &std::path::Path, threads: &str) -> std::process::Output {
    startrack(&[
        "track",
        input,
        "--sensor",
        "d435i",
        "--out",
        out.to_str().unwrap(),
        "--threads",
        threads,
    ])
}

fn read(dir: &std::path::Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn reading_ahead_gives_the_single_threaded_results() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let s = sim.to_str().unwrap();
    ok(&[
        "simulate",
        "--sensor",
        "d435i",
        "--trajectory",
        "turn",
        "--duration-s",
        "1",
        "--resolution",
        "640x480",
        "--out",
        s,
    ]);
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    for (out, threads) in [(&one, "1"), (&two, "2")] {
        let o = track(s, out, threads);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for file in FILES {
        assert_eq!(read(&one, file), read(&two, file), "{file}");
    }
    // Not trivially equal: a row per frame, the robot detected in most.
    let detections = read(&one, "detections.csv");
    let frames = std::fs::read_dir(sim.join("frames")).unwrap().count();
    assert_eq!(detections.lines().count(), frames + 1);
    assert!(
        detections.matches(",true,").count() * 2 > frames,
        "{detections}"
    );

    // A frame that cannot be read ends both runs with the same error after the same rows.
    let mut names: Vec<_> = std::fs::read_dir(sim.join("frames"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    std::fs::write(&names[frames / 2], b"not a pcd").unwrap();
    let (one, two) = (dir.path().join("one_bad"), dir.path().join("two_bad"));
    let (a, b) = (track(s, &one, "1"), track(s, &two, "2"));
    assert!(!a.status.success() && !b.status.success());
    assert_eq!(a.stderr, b.stderr);
    assert!(
        String::from_utf8_lossy(&a.stderr).contains(&format!("reading frame {}", frames / 2)),
        "{}",
        String::from_utf8_lossy(&a.stderr)
    );
    for file in FILES {
        assert_eq!(read(&one, file), read(&two, file), "{file}");
    }
    assert_eq!(read(&one, "detections.csv").lines().count(), frames / 2 + 1);
}
