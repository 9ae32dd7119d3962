//! [`LiveSource`]: a sound card's input through cpal. The audio callback only copies whole frames
//! into a lock-free single-producer ring (rtrb) and, when the pipeline has fallen behind and the
//! ring is full, records where it dropped frames and how many in a second ring; it never
//! allocates, locks or logs. The pipeline side takes blocks of up to [`BLOCK_FRAMES`] frames off the
//! ring, stamped on the stream's sample clock, with the dropped frames as a jump of that clock.
//!
//! A device that disappears (cpal reports it unavailable, or it delivers nothing for
//! [`LiveOptions::stall_s`]) is reopened with a growing backoff; the time it was away is a gap on
//! the sample clock, so the pipeline sees lost audio, not a shifted stream. After
//! [`LiveOptions::reopen_s`] without it the source fails.

use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use boombox_core::{AudioBlock, SampleClock};
use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};

use crate::error::{CaptureError, Result};
use crate::{BLOCK_FRAMES, Source, SourceItem};

/// How a live source is opened.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// Channels to capture (one per wall: 4).
    pub channels: usize,
    /// Frames per second to capture at.
    pub sample_rate: u32,
    /// Seconds of audio the ring between the callback and the pipeline holds.
    pub ring_seconds: f64,
    /// Stop after this many frames (a test's recording; a live box runs until stopped).
    pub max_frames: Option<u64>,
    /// Seconds without any audio after which the device counts as lost and is reopened.
    pub stall_s: f64,
    /// Seconds a lost device is tried again (with a backoff from 0.1 s to 5 s) before the source
    /// fails.
    pub reopen_s: f64,
}

impl LiveOptions {
    /// `channels` at `sample_rate` with a 2 s ring, run until stopped, a device that is silent for
    /// 5 s counts as lost, a lost one is tried again for 5 minutes.
    pub fn new(channels: usize, sample_rate: u32) -> Self {
        Self { channels, sample_rate, ring_seconds: 2.0, max_frames: None, stall_s: 5.0, reopen_s: 300.0 }
    }
}

/// What the callback shares with the pipeline side.
struct Shared {
    /// Frames dropped because the ring was full.
    overrun_frames: AtomicU64,
    /// Overruns and underruns the device reported (cpal recovers from them).
    xruns: AtomicU64,
    /// Other stream errors cpal reported and carried on after.
    errors: AtomicU64,
    /// Set by the error callback: the device is gone or the stream must be rebuilt.
    lost: AtomicBool,
    /// Host time of the first callback with audio (ns since the UNIX epoch; 0: none yet) and the
    /// frames it brought.
    first_callback: (AtomicU64, AtomicU64),
}

/// A running cpal stream and the pipeline's ends of its rings.
struct Capture {
    consumer: rtrb::Consumer<i16>,
    gaps: rtrb::Consumer<(u64, u64)>,
    shared: Arc<Shared>,
    /// Frames taken off the ring so far (the callback's count of frames written, at the same point).
    consumed: u64,
    _stream: cpal::Stream,
}

/// A cpal input stream of `channels` interleaved i16 channels.
pub struct LiveSource {
    kind: String,
    name: String,
    options: LiveOptions,
    describe: String,
    /// The running stream; none while a lost device is being reopened (or could not be).
    capture: Option<Capture>,
    /// When audio last arrived.
    last_audio: Instant,
    next_frame: u64,
    reported_xruns: u64,
    reported_errors: u64,
    reopened: u64,
    lost_frames: u64,
    /// Host time of frame 0 (from the first callback), ns since the UNIX epoch.
    start_ns: Option<u64>,
}

/// The error of a source whose device was lost and could not be reopened.
fn no_stream(describe: &str) -> CaptureError {
    CaptureError::Device { device: describe.to_string(), message: "the device was lost and not reopened".into() }
}

/// The cpal device id of a spec's device part: `alsa:NAME` is ALSA's device NAME, `cpal:HOST:NAME`
/// any cpal host's.
fn device_id(kind: &str, name: &str) -> Result<cpal::DeviceId> {
    let text = if kind == "alsa" { format!("alsa:{name}") } else { name.to_string() };
    cpal::DeviceId::from_str(&text).map_err(|e| CaptureError::Device { device: text, message: e.to_string() })
}

/// The input device named by a spec (`alsa:NAME` or `cpal:HOST:NAME`).
fn find_device(kind: &str, name: &str) -> Result<cpal::Device> {
    let id = device_id(kind, name)?;
    let host = cpal::host_from_id(id.host())
        .map_err(|e| CaptureError::Device { device: id.to_string(), message: format!("host unavailable: {e}") })?;
    host.device_by_id(&id).ok_or_else(|| CaptureError::Device {
        device: id.to_string(),
        message: "no such input device (`boomboxd devices` lists them)".into(),
    })
}

/// Builds and starts the input stream of `device` with its rings.
fn start_capture(device: &cpal::Device, describe: &str, options: &LiveOptions) -> Result<Capture> {
    let channels = options.channels;
    let config = cpal::StreamConfig {
        channels: u16::try_from(channels).unwrap_or(u16::MAX),
        sample_rate: options.sample_rate,
        buffer_size: cpal::BufferSize::Default,
    };
    let capacity =
        ((options.ring_seconds * f64::from(options.sample_rate)).ceil() as usize).max(BLOCK_FRAMES) * channels;
    let (mut producer, consumer) = rtrb::RingBuffer::<i16>::new(capacity);
    // (frames written to the ring before the drop, frames dropped); a full gap ring only counts.
    let (mut gap_producer, gaps) = rtrb::RingBuffer::<(u64, u64)>::new(1024);
    let mut written = 0u64;
    let shared = Arc::new(Shared {
        overrun_frames: AtomicU64::new(0),
        xruns: AtomicU64::new(0),
        errors: AtomicU64::new(0),
        lost: AtomicBool::new(false),
        first_callback: (AtomicU64::new(0), AtomicU64::new(0)),
    });
    let mut first = true;
    let (cb_shared, err_shared) = (Arc::clone(&shared), Arc::clone(&shared));
    let data = move |samples: &[i16], _: &cpal::InputCallbackInfo| {
        if first && !samples.is_empty() {
            first = false;
            let now =
                std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
            cb_shared.first_callback.1.store((samples.len() / channels) as u64, Ordering::Relaxed);
            cb_shared.first_callback.0.store(now.max(1), Ordering::Release);
        }
        // Whole frames only, so that the channels never slip.
        let fit = (producer.slots() / channels).min(samples.len() / channels);
        if let Ok(chunk) = producer.write_chunk_uninit(fit * channels) {
            chunk.fill_from_iter(samples.iter().copied());
        }
        written += fit as u64;
        let lost = (samples.len() / channels - fit) as u64;
        if lost > 0 {
            cb_shared.overrun_frames.fetch_add(lost, Ordering::Relaxed);
            let _ = gap_producer.push((written, lost));
        }
    };
    let error = move |e: cpal::Error| {
        use cpal::ErrorKind as K;
        match e.kind() {
            K::DeviceNotAvailable | K::StreamInvalidated | K::HostUnavailable => {
                err_shared.lost.store(true, Ordering::Relaxed);
            }
            K::Xrun => {
                err_shared.xruns.fetch_add(1, Ordering::Relaxed);
            }
            _ => {
                err_shared.errors.fetch_add(1, Ordering::Relaxed);
            }
        }
    };
    let device_error = |what: &str, e: &dyn std::fmt::Display| CaptureError::Device {
        device: describe.to_string(),
        message: format!("{what}: {e} (asked for {channels} channels of i16 at {} Hz)", options.sample_rate),
    };
    let stream = device
        .build_input_stream::<i16, _, _>(config, data, error, Some(Duration::from_secs(5)))
        .map_err(|e| device_error("opening the input stream", &e))?;
    stream.play().map_err(|e| device_error("starting the input stream", &e))?;
    Ok(Capture { consumer, gaps, shared, consumed: 0, _stream: stream })
}

impl LiveSource {
    /// Opens the device of `alsa:NAME` / `cpal:HOST:NAME` (`kind` and `name` split from the spec).
    pub fn open(kind: &str, name: &str, options: &LiveOptions) -> Result<Self> {
        for (what, v) in [("stall_s", options.stall_s), ("reopen_s", options.reopen_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CaptureError::Config { what, message: format!("{v} s, expected a positive time") });
            }
        }
        let describe = format!("{kind}:{name}");
        let capture = start_capture(&find_device(kind, name)?, &describe, options)?;
        tracing::info!("{describe}: capturing {} channels at {} Hz", options.channels, options.sample_rate);
        Ok(Self {
            kind: kind.to_string(),
            name: name.to_string(),
            options: options.clone(),
            describe,
            capture: Some(capture),
            last_audio: Instant::now(),
            next_frame: 0,
            reported_xruns: 0,
            reported_errors: 0,
            reopened: 0,
            lost_frames: 0,
            start_ns: None,
        })
    }

    /// Frames dropped so far because the pipeline fell behind the device (this stream's).
    pub fn overrun_frames(&self) -> u64 {
        self.capture.as_ref().map_or(0, |c| c.shared.overrun_frames.load(Ordering::Relaxed))
    }

    /// Times the device was lost and reopened.
    pub fn reopened(&self) -> u64 {
        self.reopened
    }

    /// Frames of the sample clock spent without the device (lost, then reopened).
    pub fn lost_frames(&self) -> u64 {
        self.lost_frames
    }

    /// Drops the lost stream and opens the device again, waiting 0.1 s, 0.2 s, ... up to 5 s between
    /// tries, for at most `reopen_s`; the time without audio since the last block becomes a jump of
    /// the sample clock.
    fn reopen(&mut self, why: &str) -> Result<()> {
        tracing::warn!("{}: {why} after frame {}; reopening", self.describe, self.next_frame);
        // Let go of the old stream first: a device is often opened exclusively.
        self.capture = None;
        let mut backoff = Duration::from_millis(100);
        let deadline = Instant::now() + Duration::from_secs_f64(self.options.reopen_s);
        let mut tries = 0u32;
        let capture = loop {
            tries += 1;
            match find_device(&self.kind, &self.name).and_then(|d| start_capture(&d, &self.describe, &self.options)) {
                Ok(capture) => break capture,
                Err(e) if Instant::now() + backoff > deadline => {
                    return Err(CaptureError::Device {
                        device: self.describe.clone(),
                        message: format!(
                            "lost after frame {} ({why}) and not back after {tries} tries in {:.0} s: {e}",
                            self.next_frame, self.options.reopen_s
                        ),
                    });
                }
                Err(e) => {
                    tracing::debug!("{}: reopening failed ({e}); next try in {backoff:?}", self.describe);
                    std::thread::sleep(backoff);
                    backoff = (backoff * 2).min(Duration::from_secs(5));
                }
            }
        };
        self.capture = Some(capture);
        let lost = (self.last_audio.elapsed().as_secs_f64() * f64::from(self.options.sample_rate)).round() as u64;
        self.next_frame += lost;
        self.lost_frames += lost;
        self.reopened += 1;
        self.last_audio = Instant::now();
        (self.reported_xruns, self.reported_errors) = (0, 0);
        tracing::warn!(
            "{}: reopened after {tries} tries; {lost} frames ({:.2} s) lost, the clock goes on at frame {}",
            self.describe,
            lost as f64 / f64::from(self.options.sample_rate),
            self.next_frame
        );
        Ok(())
    }

    /// Reports (on the pipeline side) what the callback has counted since the last report.
    fn report_counts(&mut self) {
        let Some(capture) = &self.capture else { return };
        let xruns = capture.shared.xruns.load(Ordering::Relaxed);
        if xruns > self.reported_xruns {
            tracing::warn!("{}: {} xruns reported by the device", self.describe, xruns - self.reported_xruns);
            self.reported_xruns = xruns;
        }
        let errors = capture.shared.errors.load(Ordering::Relaxed);
        if errors > self.reported_errors {
            tracing::warn!(
                "{}: {} stream errors the stream carried on after",
                self.describe,
                errors - self.reported_errors
            );
            self.reported_errors = errors;
        }
    }
}

impl Source for LiveSource {
    fn sample_rate(&self) -> u32 {
        self.options.sample_rate
    }

    fn channels(&self) -> usize {
        self.options.channels
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn start_time_ns(&self) -> Option<u64> {
        self.start_ns
    }

    fn next_item(&mut self) -> Result<Option<SourceItem>> {
        self.report_counts();
        let describe = &self.describe;
        let Some(capture) = self.capture.as_mut() else { return Err(no_stream(describe)) };
        // Frames dropped at this point of the ring: a jump of the stream's clock.
        while let Ok(&(at, lost)) = capture.gaps.peek() {
            if at > capture.consumed {
                break;
            }
            let _ = capture.gaps.pop();
            tracing::warn!("{describe}: {lost} frames lost at frame {} (the pipeline fell behind)", self.next_frame);
            self.next_frame += lost;
        }
        let mut frames = BLOCK_FRAMES as u64;
        if let Ok(&(at, _)) = capture.gaps.peek() {
            frames = frames.min(at - capture.consumed);
        }
        if let Some(max) = self.options.max_frames {
            frames = frames.min(max.saturating_sub(self.next_frame));
            if frames == 0 {
                return Ok(None);
            }
        }
        let channels = self.options.channels;
        let want = frames as usize * channels;
        let stall = Duration::from_secs_f64(self.options.stall_s);
        // Audio seen in the ring (on entry: whatever arrived since the last block) is the device
        // delivering; `last_audio` is when that was last seen.
        let mut seen = 0;
        loop {
            let Some(capture) = self.capture.as_ref() else { return Err(no_stream(&self.describe)) };
            let slots = capture.consumer.slots();
            if slots >= want {
                break;
            }
            if slots > seen {
                seen = slots;
                self.last_audio = Instant::now();
            }
            let lost = capture.shared.lost.load(Ordering::Relaxed);
            if lost || self.last_audio.elapsed() > stall {
                // What the old stream delivered of this block comes out first; the rest is the gap.
                if slots >= channels {
                    return self.take(slots / channels);
                }
                let why = if lost {
                    "the device disappeared".to_string()
                } else {
                    format!("no audio for {:.1} s", self.options.stall_s)
                };
                self.reopen(&why)?;
                return self.next_item();
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        self.take(frames as usize)
    }
}

impl LiveSource {
    /// Takes `frames` frames off the ring as the next block.
    fn take(&mut self, frames: usize) -> Result<Option<SourceItem>> {
        let want = frames * self.options.channels;
        let Some(capture) = self.capture.as_mut() else { return Err(no_stream(&self.describe)) };
        let chunk = capture.consumer.read_chunk(want).map_err(|e| CaptureError::Device {
            device: self.describe.clone(),
            message: format!("reading the ring: {e}"),
        })?;
        let (a, b) = chunk.as_slices();
        let mut samples = Vec::with_capacity(want);
        samples.extend_from_slice(a);
        samples.extend_from_slice(b);
        chunk.commit_all();
        capture.consumed += frames as u64;
        let rate = self.options.sample_rate;
        if self.start_ns.is_none() {
            let at = capture.shared.first_callback.0.load(Ordering::Acquire);
            let first_frames = capture.shared.first_callback.1.load(Ordering::Relaxed);
            if at > 0 {
                // The first callback came once its frames had been captured.
                self.start_ns = Some(at.saturating_sub(SampleClock::new(rate, 0).frame_to_ns(first_frames)));
            }
        }
        let block = AudioBlock::new(
            self.next_frame,
            SampleClock::new(rate, 0).frame_to_ns(self.next_frame),
            rate,
            self.options.channels as u16,
            samples,
        )?;
        self.next_frame += frames as u64;
        Ok(Some(SourceItem::Audio(block)))
    }
}

/// One input device as `boomboxd devices` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceInfo {
    /// The spec that opens it (`cpal:HOST:ID`, or `alsa:ID` for ALSA).
    pub spec: String,
    /// The device's description.
    pub description: String,
    /// Its input configurations: (channels, min rate, max rate, sample format).
    pub configs: Vec<(u16, u32, u32, String)>,
}

/// The input devices of every available cpal host.
pub fn list_devices() -> Vec<DeviceInfo> {
    let mut out = Vec::new();
    for host_id in cpal::available_hosts() {
        let Ok(host) = cpal::host_from_id(host_id) else { continue };
        let Ok(devices) = host.input_devices() else { continue };
        for device in devices {
            let Ok(id) = device.id() else { continue };
            let spec = if id.host().name().eq_ignore_ascii_case("alsa") {
                format!("alsa:{}", id.id())
            } else {
                format!("cpal:{id}")
            };
            let description = device.description().map(|d| d.to_string()).unwrap_or_default();
            let configs = device
                .supported_input_configs()
                .map(|c| {
                    c.map(|r| {
                        (r.channels(), r.min_sample_rate(), r.max_sample_rate(), format!("{:?}", r.sample_format()))
                    })
                    .collect()
                })
                .unwrap_or_default();
            out.push(DeviceInfo { spec, description, configs });
        }
    }
    out
}
