//! [`LiveSource`]: a sound card's input through cpal. The audio callback only copies whole frames
//! into a lock-free single-producer ring (rtrb) and, when the pipeline has fallen behind and the
//! ring is full, records where it dropped frames and how many in a second ring; it never
//! allocates, locks or logs. The pipeline side takes blocks of up to [`BLOCK_FRAMES`] frames off the
//! ring, stamped on the stream's sample clock, with the dropped frames as a jump of that clock.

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
}

/// What the callback shares with the pipeline side.
struct Shared {
    /// Frames dropped because the ring was full.
    overrun_frames: AtomicU64,
    /// Set by the error callback: the device is gone or failed.
    failed: AtomicBool,
}

/// A cpal input stream of `channels` interleaved i16 channels.
pub struct LiveSource {
    describe: String,
    rate: u32,
    channels: usize,
    consumer: rtrb::Consumer<i16>,
    gaps: rtrb::Consumer<(u64, u64)>,
    /// Frames taken off the ring so far (the callback's count of frames written, at the same point).
    consumed: u64,
    shared: Arc<Shared>,
    _stream: cpal::Stream,
    next_frame: u64,
    max_frames: Option<u64>,
    reported_overruns: u64,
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

impl LiveSource {
    /// Opens the device of `alsa:NAME` / `cpal:HOST:NAME` (`kind` and `name` split from the spec).
    pub fn open(kind: &str, name: &str, options: &LiveOptions) -> Result<Self> {
        let device = find_device(kind, name)?;
        let describe = format!("{kind}:{name}");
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
        let shared = Arc::new(Shared { overrun_frames: AtomicU64::new(0), failed: AtomicBool::new(false) });
        let (cb_shared, err_shared) = (Arc::clone(&shared), Arc::clone(&shared));
        let data = move |samples: &[i16], _: &cpal::InputCallbackInfo| {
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
        let error = move |_: cpal::Error| err_shared.failed.store(true, Ordering::Relaxed);
        let device_error = |what: &str, e: &dyn std::fmt::Display| CaptureError::Device {
            device: describe.clone(),
            message: format!("{what}: {e} (asked for {channels} channels of i16 at {} Hz)", options.sample_rate),
        };
        let stream = device
            .build_input_stream::<i16, _, _>(config, data, error, Some(Duration::from_secs(5)))
            .map_err(|e| device_error("opening the input stream", &e))?;
        stream.play().map_err(|e| device_error("starting the input stream", &e))?;
        tracing::info!("{describe}: capturing {channels} channels at {} Hz", options.sample_rate);
        Ok(Self {
            describe: describe.clone(),
            rate: options.sample_rate,
            channels,
            consumer,
            gaps,
            consumed: 0,
            shared,
            _stream: stream,
            next_frame: 0,
            max_frames: options.max_frames,
            reported_overruns: 0,
        })
    }

    /// Frames dropped so far because the pipeline fell behind the device.
    pub fn overrun_frames(&self) -> u64 {
        self.shared.overrun_frames.load(Ordering::Relaxed)
    }
}

impl Source for LiveSource {
    fn sample_rate(&self) -> u32 {
        self.rate
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn next_item(&mut self) -> Result<Option<SourceItem>> {
        // Frames dropped at this point of the ring: a jump of the stream's clock.
        while let Ok(&(at, lost)) = self.gaps.peek() {
            if at > self.consumed {
                break;
            }
            let _ = self.gaps.pop();
            tracing::warn!(
                "{}: {lost} frames lost at frame {} (the pipeline fell behind)",
                self.describe,
                self.next_frame
            );
            self.next_frame += lost;
            self.reported_overruns += lost;
        }
        let mut frames = BLOCK_FRAMES as u64;
        if let Ok(&(at, _)) = self.gaps.peek() {
            frames = frames.min(at - self.consumed);
        }
        if let Some(max) = self.max_frames {
            frames = frames.min(max.saturating_sub(self.next_frame));
            if frames == 0 {
                return Ok(None);
            }
        }
        let want = frames as usize * self.channels;
        let mut waited = Instant::now();
        while self.consumer.slots() < want {
            if self.shared.failed.load(Ordering::Relaxed) {
                return Err(CaptureError::Device {
                    device: self.describe.clone(),
                    message: format!("the device failed or disappeared after {} frames", self.next_frame),
                });
            }
            if waited.elapsed() > Duration::from_secs(10) {
                tracing::warn!("{}: no audio for 10 s", self.describe);
                waited = Instant::now();
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let chunk = self.consumer.read_chunk(want).map_err(|e| CaptureError::Device {
            device: self.describe.clone(),
            message: format!("reading the ring: {e}"),
        })?;
        let (a, b) = chunk.as_slices();
        let mut samples = Vec::with_capacity(want);
        samples.extend_from_slice(a);
        samples.extend_from_slice(b);
        chunk.commit_all();
        self.consumed += frames;
        let clock = SampleClock::new(self.rate, 0);
        let block = AudioBlock::new(
            self.next_frame,
            clock.frame_to_ns(self.next_frame),
            self.rate,
            self.channels as u16,
            samples,
        )?;
        self.next_frame += frames;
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
