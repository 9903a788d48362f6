//! The hand-over between the thread that receives frames and the one that processes them: a
//! latest-only slot (a frame arriving while another waits replaces it, and the replaced one is
//! counted) or a bounded FIFO that makes the receiver wait (back-pressure). Never unbounded.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard};

/// How frames wait for the processing thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueuePolicy {
    /// One slot; a new frame replaces a waiting one (real time: always the newest frame).
    LatestOnly,
    /// Up to `capacity` frames in order; a full queue blocks the receiver.
    Lossless { capacity: usize },
}

/// Counts kept by a [`FrameQueue`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QueueCounts {
    /// Frames pushed.
    pub pushed: u64,
    /// Frames replaced before they were taken.
    pub dropped: u64,
    /// Frames waiting now.
    pub queued: u64,
}

#[derive(Debug)]
struct State<T> {
    items: VecDeque<T>,
    counts: QueueCounts,
    closed: bool,
}

/// A bounded queue of frames between two threads.
///
/// ```
/// use startrack::live::{FrameQueue, QueuePolicy};
/// let q = FrameQueue::new(QueuePolicy::LatestOnly);
/// q.push(1);
/// q.push(2);
/// assert_eq!(q.pop(), Some(2));
/// assert_eq!(q.counts().dropped, 1);
/// q.close();
/// assert_eq!(q.pop(), None);
/// ```
#[derive(Debug)]
pub struct FrameQueue<T> {
    policy: QueuePolicy,
    state: Mutex<State<T>>,
    /// Signalled when an item arrives or the queue closes.
    filled: Condvar,
    /// Signalled when an item leaves or the queue closes.
    emptied: Condvar,
}

impl<T> FrameQueue<T> {
    /// An empty queue; a lossless capacity of 0 is taken as 1.
    pub fn new(policy: QueuePolicy) -> Self {
        let policy = match policy {
            QueuePolicy::Lossless { capacity } => QueuePolicy::Lossless {
                capacity: capacity.max(1),
            },
            p => p,
        };
        Self {
            policy,
            state: Mutex::new(State {
                items: VecDeque::new(),
                counts: QueueCounts::default(),
                closed: false,
            }),
            filled: Condvar::new(),
            emptied: Condvar::new(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // A panicking holder leaves only counters and a queue behind: still usable.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Hands a frame over: latest-only replaces a waiting frame; lossless waits for room. Returns
    /// false (and drops `item`) once the queue is closed.
    pub fn push(&self, item: T) -> bool {
        let mut s = self.lock();
        if let QueuePolicy::Lossless { capacity } = self.policy {
            while !s.closed && s.items.len() >= capacity {
                s = self.emptied.wait(s).unwrap_or_else(|e| e.into_inner());
            }
        }
        if s.closed {
            return false;
        }
        s.counts.pushed += 1;
        if self.policy == QueuePolicy::LatestOnly && s.items.pop_front().is_some() {
            s.counts.dropped += 1;
        }
        s.items.push_back(item);
        s.counts.queued = s.items.len() as u64;
        drop(s);
        self.filled.notify_one();
        true
    }

    /// The next frame, waiting for one; `None` once the queue is closed and empty.
    pub fn pop(&self) -> Option<T> {
        let mut s = self.lock();
        loop {
            if let Some(item) = s.items.pop_front() {
                s.counts.queued = s.items.len() as u64;
                drop(s);
                self.emptied.notify_one();
                return Some(item);
            }
            if s.closed {
                return None;
            }
            s = self.filled.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// Stops the queue: pushes fail from now on, a waiting push returns, and `pop` returns what is
    /// left and then `None`.
    pub fn close(&self) {
        self.lock().closed = true;
        self.filled.notify_all();
        self.emptied.notify_all();
    }

    /// The counts so far.
    pub fn counts(&self) -> QueueCounts {
        self.lock().counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn empty_closed_queue_pops_none() {
        let q: FrameQueue<u8> = FrameQueue::new(QueuePolicy::LatestOnly);
        q.close();
        assert_eq!(q.pop(), None);
        assert!(!q.push(1));
        assert_eq!(q.counts(), QueueCounts::default());
    }

    #[test]
    fn latest_only_keeps_the_newest_and_counts_the_rest() {
        let q = FrameQueue::new(QueuePolicy::LatestOnly);
        for i in 0..5 {
            assert!(q.push(i));
        }
        assert_eq!(
            q.counts(),
            QueueCounts {
                pushed: 5,
                dropped: 4,
                queued: 1
            }
        );
        assert_eq!(q.pop(), Some(4));
        q.push(9);
        q.close();
        assert_eq!(q.pop(), Some(9));
        assert_eq!(q.pop(), None);
    }

    #[test]
    fn lossless_keeps_order_and_blocks_when_full() {
        let q = Arc::new(FrameQueue::new(QueuePolicy::Lossless { capacity: 2 }));
        let producer = {
            let q = Arc::clone(&q);
            std::thread::spawn(move || {
                for i in 0..50 {
                    assert!(q.push(i));
                    // Never more than the capacity waiting.
                    assert!(q.counts().queued <= 2);
                }
                q.close();
            })
        };
        let got: Vec<i32> = std::iter::from_fn(|| q.pop()).collect();
        producer.join().unwrap();
        assert_eq!(got, (0..50).collect::<Vec<_>>());
        assert_eq!(q.counts().dropped, 0);
        assert_eq!(q.counts().pushed, 50);
    }

    #[test]
    fn close_releases_a_blocked_push() {
        let q = Arc::new(FrameQueue::new(QueuePolicy::Lossless { capacity: 0 }));
        assert!(q.push(1));
        let blocked = {
            let q = Arc::clone(&q);
            std::thread::spawn(move || q.push(2))
        };
        q.close();
        assert!(!blocked.join().unwrap());
        assert_eq!(q.pop(), Some(1));
        assert_eq!(q.pop(), None);
    }
}
