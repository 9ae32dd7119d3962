//! Time conversions shared by the writer and the reader: ns <-> Foxglove timestamps, and signed
//! time differences in frames (the sample clock itself is `boombox_core::SampleClock`).

use foxglove::messages::Timestamp;

use crate::error::{Result, invalid};

const NS_PER_S: u64 = 1_000_000_000;

/// The Foxglove timestamp of `time_ns` ns since the epoch; an error past the year 2106.
pub(crate) fn timestamp(what: &str, time_ns: u64) -> Result<Timestamp> {
    let sec = u32::try_from(time_ns / NS_PER_S)
        .map_err(|_| invalid(what, format!("at most {} ns (u32 seconds)", u64::from(u32::MAX) * NS_PER_S), time_ns))?;
    // nsec < 1e9, so the timestamp is already normal.
    Ok(Timestamp::new(sec, (time_ns % NS_PER_S) as u32))
}

/// ns since the epoch of a Foxglove timestamp.
pub(crate) fn timestamp_ns(t: &Timestamp) -> u64 {
    t.total_nanos()
}

/// A signed time difference in whole frames at `sample_rate` Hz, rounded half away from zero.
pub(crate) fn ns_to_frames(delta_ns: i128, sample_rate: u32) -> i128 {
    let num = delta_ns * i128::from(sample_rate);
    let den = i128::from(NS_PER_S);
    let half = den / 2;
    if num >= 0 { (num + half) / den } else { -((-num + half) / den) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions() {
        let clock = boombox_core::SampleClock::new(44_100, 0);
        assert_eq!(clock.frame_to_ns(44_100), NS_PER_S);
        assert_eq!(clock.frame_to_ns(1024), 23_219_955); // 23219954.6 rounds up
        assert_eq!(ns_to_frames(11_337, 44_100), 0); // 0.49996 frames
        assert_eq!(ns_to_frames(11_339, 44_100), 1);
        assert_eq!(ns_to_frames(-11_339, 44_100), -1);
        assert_eq!(ns_to_frames(-11_337, 44_100), 0);
        let t = timestamp("t", 12 * NS_PER_S + 34).expect("in range");
        assert_eq!((t.sec(), t.nsec()), (12, 34));
        assert_eq!(timestamp_ns(&t), 12 * NS_PER_S + 34);
        assert!(timestamp("t", u64::MAX).is_err());
    }
}
