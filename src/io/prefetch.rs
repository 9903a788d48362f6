//! Reading ahead on a second thread: [`Prefetch`] decodes the next frames of a [`FrameSource`] while
//! the caller works on the current one.
//!
//! A frame is decoded on the reader thread and handed over through a bounded channel, so at most
//! `depth` decoded frames wait at any time (memory stays bounded however slow the consumer is). Frames
//! and errors arrive in the source's order, exactly as the source yields them: the consumer's results
//! are those of reading the source on its own thread.

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use super::{FrameSource, ReadError};
use crate::cloud::Frame;

/// A [`FrameSource`] read ahead on its own thread (see the module documentation).
pub struct Prefetch {
    describe: Vec<(String, String)>,
    frames: Option<Receiver<Result<Frame, ReadError>>>,
    reader: Option<JoinHandle<()>>,
}

impl Prefetch {
    /// Starts reading `source` on a new thread, at most `depth` (at least 1) frames ahead of the
    /// consumer; the error is the operating system's when it cannot start a thread.
    pub fn new(source: Box<dyn FrameSource>, depth: usize) -> std::io::Result<Self> {
        let describe = source.describe();
        let (tx, rx) = sync_channel(depth.max(1));
        let reader = std::thread::Builder::new()
            .name("startrack-read".into())
            .spawn(move || forward(source, &tx))?;
        Ok(Self {
            describe,
            frames: Some(rx),
            reader: Some(reader),
        })
    }
}

/// Sends every item of `source` down `tx`, in order, until the source ends or the receiver is gone.
fn forward(source: Box<dyn FrameSource>, tx: &SyncSender<Result<Frame, ReadError>>) {
    for item in source {
        if tx.send(item).is_err() {
            return;
        }
    }
}

impl Iterator for Prefetch {
    type Item = Result<Frame, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        let item = self.frames.as_ref()?.recv().ok();
        if item.is_none() {
            self.frames = None;
            if let Some(reader) = self.reader.take()
                && let Err(panic) = reader.join()
            {
                // A reader that panicked would otherwise look like a short input.
                std::panic::resume_unwind(panic);
            }
        }
        item
    }
}

impl FrameSource for Prefetch {
    fn describe(&self) -> Vec<(String, String)> {
        self.describe.clone()
    }
}

impl Drop for Prefetch {
    fn drop(&mut self) {
        // Closing the channel first ends the reader at its next send.
        self.frames = None;
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use std::path::PathBuf;

    /// Frames 0..n with `i + 1` points each, and an error in place of frame `bad`.
    struct Numbered {
        next: usize,
        n: usize,
        bad: usize,
    }

    impl Iterator for Numbered {
        type Item = Result<Frame, ReadError>;
        fn next(&mut self) -> Option<Self::Item> {
            let i = self.next;
            if i == self.n {
                return None;
            }
            self.next += 1;
            if i == self.bad {
                return Some(Err(ReadError::malformed(
                    &PathBuf::from("f"),
                    format!("frame {i}"),
                    "bad",
                )));
            }
            let points = (0..=i).map(|k| [i as f32, k as f32, 0.0]).collect();
            Some(Ok(Frame {
                stamp_s: i as f64 * 0.1,
                cloud: PointCloud::from_points(points),
            }))
        }
    }

    impl FrameSource for Numbered {
        fn describe(&self) -> Vec<(String, String)> {
            vec![("frames".into(), self.n.to_string())]
        }
    }

    fn source(n: usize, bad: usize) -> Box<dyn FrameSource> {
        Box::new(Numbered { next: 0, n, bad })
    }

    /// Frames and errors as text, to compare streams item by item.
    fn items(s: impl Iterator<Item = Result<Frame, ReadError>>) -> Vec<String> {
        s.map(|r| match r {
            Ok(f) => format!("{} {:?}", f.stamp_s, f.cloud.points),
            Err(e) => e.to_string(),
        })
        .collect()
    }

    #[test]
    fn yields_the_sources_items_in_order() {
        for depth in [1, 2, 8] {
            let direct = items(source(50, 17));
            let ahead = Prefetch::new(source(50, 17), depth).unwrap();
            assert_eq!(ahead.describe(), source(50, 17).describe());
            assert_eq!(items(ahead), direct);
            assert_eq!(direct.len(), 50);
            assert!(direct[17].contains("bad"));
        }
    }

    #[test]
    fn dropping_it_early_stops_the_reader() {
        let mut ahead = Prefetch::new(source(1000, usize::MAX), 2).unwrap();
        assert!(ahead.next().is_some_and(|r| r.is_ok()));
        // Drop joins the reader: this returns only once it has stopped.
        drop(ahead);
    }
}
