//! The event detector on whole simulated sessions, as the training data and the service will use
//! it: each session is written to MCAP, read back, and its continuous audio (noise and hum never
//! stop) goes through `detect_events`. At least 99 % of the drops must be found exactly once with
//! the onset within 5 ms of the first impact, with fewer than one false event per 100 drops — with
//! the default box (hum on), with 50 and 60 Hz hum at -40 dBFS with odd harmonics to about 1 kHz,
//! and with the device muted (digital silence) between drops. (The drops missed are those whose
//! first contact is a faint graze of a wall, under the noise; they are found at the next impact.)

use std::io::Cursor;

use boombox_core::Event;
use boombox_dsp::{DetectorConfig, FeatureConfig, detect_events};
use boombox_sim::{BoxConfig, session_shapes, simulate_session_to};

const DROPS: usize = 10;
/// Sessions per background: 100 drops each.
const SESSIONS: u64 = 10;

/// The continuous audio of one session and the sample of each drop's first impact.
struct Recording {
    audio: Vec<Vec<i16>>,
    first_impacts: Vec<u64>,
    last_impacts: Vec<u64>,
}

fn record(config: &BoxConfig, seed: u64, session_id: u64) -> Recording {
    let shapes = session_shapes(seed, session_id, DROPS);
    let (cursor, _) =
        simulate_session_to(config, seed, session_id, &shapes, Cursor::new(Vec::new()), &mut |_, _| {}).expect("sim");
    let session = boombox_mcap::read_session_bytes(cursor.get_ref()).expect("reads back");
    assert!(session.gaps.is_empty(), "one continuous stream");
    let frame = |ns: u64| session.frame_of_time(ns).expect("impact inside the audio") as u64;
    Recording {
        first_impacts: session.truth.iter().map(|t| frame(t.impacts[0].time_ns)).collect(),
        last_impacts: session.truth.iter().map(|t| frame(t.impacts[t.impacts.len() - 1].time_ns)).collect(),
        audio: session.audio,
    }
}

/// What the detector made of some sessions.
#[derive(Debug, Default)]
struct Tally {
    drops: usize,
    /// Drops whose first event lies within 5 ms of their first impact, with no other event then.
    found: usize,
    /// Events that belong to no drop (outside every drop's sound, from 5 ms before its first
    /// impact to 0.5 s after its last), or a drop's second or later event.
    false_events: usize,
    /// (session, drop, onset - first impact in ms of its first event) for the drops not found.
    misses: Vec<(u64, usize, f64)>,
}

impl Tally {
    fn add(&mut self, session: u64, rec: &Recording, events: &[Event]) {
        let ms = |n: f64| (n * 44.1) as u64;
        let mut claimed = vec![false; events.len()];
        for (i, (&first, &last)) in rec.first_impacts.iter().zip(&rec.last_impacts).enumerate() {
            self.drops += 1;
            let span = first.saturating_sub(ms(5.0))..=last + ms(500.0);
            let mine: Vec<usize> = (0..events.len()).filter(|&k| span.contains(&events[k].onset)).collect();
            for &k in &mine {
                claimed[k] = true;
            }
            self.false_events += mine.len().saturating_sub(1);
            match mine.first() {
                Some(&k) if events[k].onset.abs_diff(first) <= ms(5.0) => self.found += 1,
                Some(&k) => self.misses.push((session, i, (events[k].onset as f64 - first as f64) / 44.1)),
                None => self.misses.push((session, i, f64::NAN)),
            }
        }
        self.false_events += claimed.iter().filter(|&&c| !c).count();
    }

    /// At least 99 % found, fewer than 1 false event per 100 drops.
    fn check(&self, what: &str) {
        eprintln!(
            "{what}: {}/{} drops found within 5 ms, {} false events; misses (session, drop, ms late): {:?}",
            self.found, self.drops, self.false_events, self.misses
        );
        assert!(100 * self.found >= 99 * self.drops, "{what}: {self:?}");
        assert!(100 * self.false_events < self.drops, "{what}: {self:?}");
    }
}

fn run(what: &str, config: &BoxConfig, seed: u64, mute_between_drops: bool) {
    let features = FeatureConfig::default();
    let detector = DetectorConfig::default();
    let mut tally = Tally::default();
    for session in 0..SESSIONS {
        let mut rec = record(config, seed, session);
        if mute_between_drops {
            // Digital silence from 0.5 s after each drop's last impact to 0.4 s before the next
            // one's first (about 0.2 s before its release): every drop follows a step from silence.
            let mut from = 0u64;
            for (&first, &last) in rec.first_impacts.iter().zip(&rec.last_impacts) {
                let to = first.saturating_sub(17_640);
                for ch in &mut rec.audio {
                    if to > from {
                        ch[from as usize..to as usize].fill(0);
                    }
                }
                from = last + 22_050;
            }
        }
        let channels: Vec<&[i16]> = rec.audio.iter().map(Vec::as_slice).collect();
        let events = detect_events(&channels, &features, &detector).expect("detect");
        tally.add(session, &rec, &events);
    }
    tally.check(what);
}

#[test]
fn default_sessions() {
    run("default box (hum on)", &BoxConfig::default(), 91_000, false);
}

#[test]
fn sessions_with_loud_mains_hum() {
    for (mains, harmonics) in [(50.0, 10), (60.0, 9)] {
        let mut config = BoxConfig::default();
        config.sensor.hum_dbfs = [-40.0, -40.0];
        config.sensor.mains_hz = vec![mains];
        config.sensor.hum_harmonics = harmonics;
        config.sensor.hum_harmonic_decay = [0.6, 0.6];
        run(&format!("{mains} Hz hum at -40 dBFS, odd harmonics to ~1 kHz"), &config, 92_000 + mains as u64, false);
    }
}

#[test]
fn sessions_muted_between_drops() {
    run("default box, digital silence between drops", &BoxConfig::default(), 93_000, true);
}
