//! The event detector on what contact microphones really pick up: mains hum at 50 and 60 Hz
//! with harmonics to 1 kHz (louder than the noise by 30 dB), digital silence from a muted device
//! or dropped buffers, a noise floor that drifts. Each drop must be found exactly once, at its
//! onset, and the background alone must give no event.

#![allow(clippy::unwrap_used)]

mod common;

use boombox_dsp::{DetectorConfig, EventDetector, FeatureConfig, detect_events};
use common::*;

/// The event onset must lie within 0.5 ms after the true first arrival, each channel's within
/// 2 ms after its own: the band filters and the onset level (well above the noise, so that no
/// noise sample is taken for the arrival) put a weak arrival some samples late — up to a cycle
/// for a knock ringing at 600 Hz that reaches a channel 10 dB above the noise.
const ONSET_TOL: u64 = 22;
const CHANNEL_TOL: u64 = 88;

/// Drops every 2.5 s from 1 s on, peaks from -30 to -8 dBFS, alternating noise and sine rings.
fn drops_every_2_5_s(count: usize) -> Vec<Drop> {
    (0..count)
        .map(|i| {
            let ring = if i % 2 == 0 { Ring::Noise } else { Ring::Sine(1100.0 + 400.0 * i as f64, 0.4) };
            let mut d = drop_at(SR + i * (5 * SR / 2) + 37 * i, ring, short_bounces(), 8.0);
            d.peak_dbfs = -30.0 + 22.0 * (i % 3) as f64 / 2.0;
            d.delays.rotate_left(i % 4);
            d
        })
        .collect()
}

#[test]
fn mains_hum_alone_gives_no_events() {
    let f = FeatureConfig::default();
    let d = DetectorConfig::default();
    for (k, mains) in [50.0, 60.0].into_iter().enumerate() {
        for decay in [0.4, 0.8] {
            let mut audio = render(8 * SR, SR, CH, Some(-72.0), &[], 40 + k as u64);
            add_hum(&mut audio, SR, mains, -40.0, decay, 0, 50 + k as u64);
            assert_eq!(detect_events(&planar(&audio), &f, &d).unwrap(), vec![], "{mains} Hz, decay {decay}");
            let pcm = to_i16(&audio);
            assert_eq!(detect_events(&planar(&pcm), &f, &d).unwrap(), vec![], "{mains} Hz, decay {decay}, i16");
        }
        // Hum alone (only the int16 rounding as noise).
        let mut hum = vec![vec![0.0f32; 4 * SR]; CH];
        add_hum(&mut hum, SR, mains, -40.0, 0.7, 0, 60 + k as u64);
        assert_eq!(detect_events(&planar(&to_i16(&hum)), &f, &d).unwrap(), vec![], "{mains} Hz hum alone");
    }
}

#[test]
fn drops_in_loud_hum_are_found_once_at_their_onset() {
    let f = FeatureConfig::default();
    let d = DetectorConfig::default();
    // Broadband drops, and two soft knocks (a graze on a free wall rings low) inside the hum's
    // band, 5 dB under the hum there.
    let mut drops = drops_every_2_5_s(6);
    for (i, (hz, peak)) in [(450.0, -45.0), (600.0, -48.0)].into_iter().enumerate() {
        let mut knock = drop_at(16 * SR + i * (5 * SR / 2), Ring::Sine(hz, 0.0), short_bounces(), 8.0);
        knock.peak_dbfs = peak;
        drops.push(knock);
    }
    for (k, mains) in [50.0, 60.0].into_iter().enumerate() {
        let mut audio = render(21 * SR, SR, CH, Some(-72.0), &drops, 70 + k as u64);
        add_hum(&mut audio, SR, mains, -40.0, 0.7, 0, 80 + k as u64);
        let events = detect_events(&planar(&audio), &f, &d).unwrap();
        assert_eq!(events.len(), drops.len(), "{mains} Hz: {events:#?}");
        for (e, drop) in events.iter().zip(&drops) {
            assert_onsets_within(e, drop, ONSET_TOL, CHANNEL_TOL);
        }
        // Without the hum comb the knocks drown in the hum: that is what the comb is for.
        let no_comb = DetectorConfig { mains_hz: vec![], ..DetectorConfig::default() };
        let without = detect_events(&planar(&audio), &f, &no_comb).unwrap();
        assert_eq!(
            score(&without, &drops[6..], ONSET_TOL).0,
            0,
            "{mains} Hz: knocks found without the comb: {without:#?}"
        );
    }
}

#[test]
fn digital_silence_then_noise_does_not_blind_the_detector() {
    // The reported case: 2 s of zeros, then noise at 3e-4 RMS with a burst at 5 s; here with
    // bursts 0.5 s after the step too, with and without hum starting at the step.
    let f = FeatureConfig::default();
    let d = DetectorConfig::default();
    let mut drops = vec![drop_at(5 * SR, Ring::Noise, short_bounces(), 8.0)];
    drops[0].peak_dbfs = -30.0;
    let mut early = drop_at(2 * SR + SR / 2, Ring::Sine(2000.0, 0.0), short_bounces(), 8.0);
    early.peak_dbfs = -35.0;
    drops.push(early);
    drops.sort_by_key(|d| d.at);
    for hum in [None, Some(50.0), Some(60.0)] {
        let mut audio = render(7 * SR, SR, CH, Some(20.0 * 3e-4f64.log10()), &drops, 90);
        if let Some(mains) = hum {
            add_hum(&mut audio, SR, mains, -40.0, 0.7, 0, 91);
        }
        zero(&mut audio, 0, 2 * SR);
        for events in
            [detect_events(&planar(&audio), &f, &d).unwrap(), detect_events(&planar(&to_i16(&audio)), &f, &d).unwrap()]
        {
            assert_eq!(events.len(), 2, "hum {hum:?}: {events:#?}");
            for (e, drop) in events.iter().zip(&drops) {
                assert_onsets_within(e, drop, ONSET_TOL, CHANNEL_TOL);
            }
        }
    }
}

#[test]
fn the_floor_is_known_again_a_few_tens_of_ms_after_silence() {
    let f = FeatureConfig::default();
    let d = DetectorConfig::default();
    let mut audio = render(3 * SR, SR, CH, Some(-70.0), &[], 95);
    zero(&mut audio, 0, SR);
    let mut det = EventDetector::new(&f, &d).unwrap();
    let mut events = Vec::new();
    let floor_at = |det: &mut EventDetector, events: &mut Vec<_>, upto: usize, from: usize| {
        let block: Vec<&[f32]> = audio.iter().map(|c| &c[from..upto]).collect();
        det.push(&block, events).unwrap();
        det.noise_floor_dbfs(0).unwrap()
    };
    let silent = floor_at(&mut det, &mut events, SR, 0);
    assert!(silent.iter().all(|&v| v == d.floor_min_dbfs), "{silent:?}");
    // 100 ms after the noise began (50 ms of it are the decision look-ahead), every band knows
    // its floor: white noise at -70 dBFS spreads as the band widths do.
    let known = floor_at(&mut det, &mut events, SR + SR / 10, SR);
    let widths = [500.0, 750.0, 2500.0, 18_050.0];
    for (b, (&got, w)) in known.iter().zip(widths).enumerate() {
        let want = -70.0 + 10.0 * (w / 22_050.0f64).log10();
        assert!((got - want).abs() < 2.5, "band {b}: floor {got:.1} dBFS, expected about {want:.1}");
    }
    assert!(events.is_empty());
}

#[test]
fn dropped_buffers_and_muted_stretches_give_no_events() {
    let f = FeatureConfig::default();
    let d = DetectorConfig::default();
    let drops = drops_every_2_5_s(4);
    for mains in [50.0, 60.0] {
        let mut audio = render(11 * SR, SR, CH, Some(-70.0), &drops, 100);
        add_hum(&mut audio, SR, mains, -45.0, 0.6, 0, 101);
        // 1024-frame buffers lost (zeros), a 40 ms mute, away from the drops.
        for (from, len) in [(2 * SR, 1024), (4 * SR + 1234, 1024), (5 * SR, SR / 25), (9 * SR, 3 * 1024)] {
            zero(&mut audio, from, from + len);
        }
        let events = detect_events(&planar(&to_i16(&audio)), &f, &d).unwrap();
        assert_eq!(score(&events, &drops, ONSET_TOL), (drops.len(), 0), "{mains} Hz: {events:#?}");
    }
}

#[test]
fn a_slowly_rising_noise_floor_is_followed() {
    // Noise rising from -78 to -58 dBFS over 12 s (a preamp warming up, a fan spinning up).
    let f = FeatureConfig::default();
    let d = DetectorConfig::default();
    let drops = drops_every_2_5_s(4);
    let mut audio = render(12 * SR, SR, CH, None, &drops, 110);
    let noise = render(12 * SR, SR, CH, Some(0.0), &[], 111);
    for (ch, n) in audio.iter_mut().zip(&noise) {
        for (i, (x, v)) in ch.iter_mut().zip(n).enumerate() {
            let db = -78.0 + 20.0 * i as f64 / (12 * SR) as f64;
            *x += v * 10f64.powf(db / 20.0) as f32;
        }
    }
    let events = detect_events(&planar(&audio), &f, &d).unwrap();
    assert_eq!(score(&events, &drops, ONSET_TOL), (drops.len(), 0), "{events:#?}");
}
