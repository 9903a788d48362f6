//! Pairs each depth `sensor_msgs/msg/Image` with the `sensor_msgs/msg/CameraInfo` of the same
//! header stamp, whichever arrives first (the exact-time policy of ROS's message_filters): a camera
//! driver stamps the two alike, and they come on separate topics in no guaranteed order.
//!
//! Takes the messages with their stamps as they arrive; gives the completed pairs. At most
//! `capacity` of each wait for their partner; an image pushed out unpaired is counted.

use std::collections::VecDeque;

use crate::io::ros::cdr::{DecodeError, Decoder, Encoding};

/// The header stamp (ns since the epoch) of a CDR message that starts with a `std_msgs/Header`.
pub fn header_stamp_ns(cdr: &[u8]) -> Result<i64, DecodeError> {
    let mut d = Decoder::new(cdr, Encoding::Cdr)?;
    Ok(d.header()?.0)
}

/// Images and camera infos waiting for their partner of the same stamp.
#[derive(Debug)]
pub struct StampPairer<I, C> {
    images: VecDeque<(i64, I)>,
    infos: VecDeque<(i64, C)>,
    capacity: usize,
    unpaired_images: u64,
}

impl<I, C> StampPairer<I, C> {
    /// A pairer holding at most `capacity` (at least 1) images and as many camera infos.
    pub fn new(capacity: usize) -> Self {
        Self {
            images: VecDeque::new(),
            infos: VecDeque::new(),
            capacity: capacity.max(1),
            unpaired_images: 0,
        }
    }

    /// Takes an image stamped `stamp_ns`: its pair when the camera info of that stamp is here.
    pub fn image(&mut self, stamp_ns: i64, image: I) -> Option<(I, C)> {
        if let Some(i) = self.infos.iter().position(|(s, _)| *s == stamp_ns) {
            let (_, info) = self.infos.remove(i).expect("the index was just found");
            return Some((image, info));
        }
        if self.images.len() == self.capacity {
            self.images.pop_front();
            self.unpaired_images += 1;
        }
        self.images.push_back((stamp_ns, image));
        None
    }

    /// Takes a camera info stamped `stamp_ns`: its pair when the image of that stamp is here.
    pub fn camera_info(&mut self, stamp_ns: i64, info: C) -> Option<(I, C)> {
        if let Some(i) = self.images.iter().position(|(s, _)| *s == stamp_ns) {
            let (_, image) = self.images.remove(i).expect("the index was just found");
            return Some((image, info));
        }
        if self.infos.len() == self.capacity {
            self.infos.pop_front();
        }
        self.infos.push_back((stamp_ns, info));
        None
    }

    /// Images pushed out before their camera info came.
    pub fn unpaired_images(&self) -> u64 {
        self.unpaired_images
    }

    /// Images waiting now.
    pub fn waiting_images(&self) -> usize {
        self.images.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_by_stamp_in_either_order() {
        let mut p = StampPairer::new(4);
        assert_eq!(p.image(10, "i10"), None);
        assert_eq!(p.camera_info(10, "c10"), Some(("i10", "c10")));
        assert_eq!(p.camera_info(20, "c20"), None);
        assert_eq!(p.image(20, "i20"), Some(("i20", "c20")));
        // Out of order: the infos of 40 and 30 before their images.
        assert_eq!(p.camera_info(40, "c40"), None);
        assert_eq!(p.camera_info(30, "c30"), None);
        assert_eq!(p.image(30, "i30"), Some(("i30", "c30")));
        assert_eq!(p.image(40, "i40"), Some(("i40", "c40")));
        assert_eq!(p.unpaired_images(), 0);
        assert_eq!(p.waiting_images(), 0);
    }

    #[test]
    fn never_pairs_different_stamps_and_stays_bounded() {
        let mut p = StampPairer::new(2);
        assert_eq!(p.camera_info(1, 'a'), None);
        for s in 2..6 {
            assert_eq!(p.image(s, s), None);
        }
        assert_eq!(p.waiting_images(), 2);
        assert_eq!(p.unpaired_images(), 2);
        // Image 2 was pushed out; 5 still pairs.
        assert_eq!(p.camera_info(2, 'b'), None);
        assert_eq!(p.camera_info(5, 'c'), Some((5, 'c')));
        // A capacity of 0 holds one.
        let mut p = StampPairer::new(0);
        assert_eq!(p.image(1, ()), None);
        assert_eq!(p.image(2, ()), None);
        assert_eq!(p.unpaired_images(), 1);
        assert_eq!(p.camera_info(2, ()), Some(((), ())));
    }

    #[test]
    fn header_stamps_and_bad_bytes() {
        let mut e = crate::io::ros::cdr::Encoder::new();
        e.header(2.5, "cam");
        assert_eq!(header_stamp_ns(e.as_bytes()).unwrap(), 2_500_000_000);
        assert!(header_stamp_ns(&[]).is_err());
        assert!(header_stamp_ns(&[0, 1, 0, 0, 7]).is_err());
    }
}
