#![allow(dead_code)]
//! Shared by the targets: the fuzz input written to a file of this process (for the readers that
//! take a path), and every frame of an input read through `startrack::io::open`.

use std::path::PathBuf;

use startrack::io::OpenOptions;

/// Writes `data` to `startrack-fuzz-<pid>/<name>` in the temp directory and returns the path.
pub fn temp_file(name: &str, data: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("startrack-fuzz-{}", std::process::id()));
    let path = dir.join(name);
    std::fs::create_dir_all(path.parent().expect("in a folder")).expect("the temp dir is writable");
    std::fs::write(&path, data).expect("the temp file is writable");
    path
}

/// Opens `path` as an input and reads up to 1000 frames; errors are expected, panics are not.
pub fn read_frames(path: &std::path::Path) {
    if let Ok(mut source) = startrack::io::open(path, &OpenOptions::default()) {
        let _ = source.describe();
        for frame in source.by_ref().take(1000) {
            if frame.is_err() {
                break;
            }
        }
    }
}

/// Opens `path` as a bag and reads all its messages.
pub fn read_messages(path: &std::path::Path) {
    use startrack::internals::io::bag::RawMessage;
    if let Ok(Some(mut store)) = startrack::internals::io::open_bag(path) {
        let wanted = vec![true; store.topics().len()];
        let mut msg = RawMessage::default();
        while let Ok(true) = store.next_message(&wanted, &mut msg) {}
    }
}
