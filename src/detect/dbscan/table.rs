//! The open-addressing hash table of the grid DBSCAN: packed cell (or column) index -> `u32`, with
//! linear probing, grown by doubling and cleared per frame without freeing.

/// The empty-slot key (packed indices use 63 bits, so it never occurs).
pub(super) const EMPTY: u64 = u64::MAX;

/// An open-addressing hash map from packed cell (or column) index to a `u32`, cleared per frame.
#[derive(Debug, Default)]
pub(super) struct CellTable {
    pub(super) slots: Vec<(u64, u32)>,
    used: usize,
}

impl CellTable {
    pub(super) fn reset(&mut self, expected: usize) {
        let want = (expected.max(512) * 2).next_power_of_two();
        self.slots.clear();
        self.slots.resize(want, (EMPTY, 0));
        self.used = 0;
    }

    #[inline]
    fn slot(&self, key: u64) -> usize {
        let bits = self.slots.len().trailing_zeros();
        (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - bits)) as usize
    }

    #[inline]
    pub(super) fn get(&self, key: u64) -> Option<u32> {
        let mask = self.slots.len() - 1;
        let mut i = self.slot(key);
        loop {
            let (k, v) = self.slots[i];
            if k == key {
                return Some(v);
            }
            if k == EMPTY {
                return None;
            }
            i = (i + 1) & mask;
        }
    }

    /// The value of `key`, inserting `new` first when absent; the flag tells whether it was inserted.
    #[inline(always)]
    pub(super) fn get_or_insert(&mut self, key: u64, new: u32) -> (u32, bool) {
        if 2 * (self.used + 1) > self.slots.len() {
            self.grow();
        }
        let mask = self.slots.len() - 1;
        let mut i = self.slot(key);
        loop {
            let (k, v) = self.slots[i];
            if k == key {
                return (v, false);
            }
            if k == EMPTY {
                self.slots[i] = (key, new);
                self.used += 1;
                return (new, true);
            }
            i = (i + 1) & mask;
        }
    }

    fn grow(&mut self) {
        let old = std::mem::take(&mut self.slots);
        self.slots.resize(old.len().max(512) * 2, (EMPTY, 0));
        self.used = 0;
        for (k, v) in old {
            if k != EMPTY {
                self.get_or_insert(k, v);
            }
        }
    }
}
