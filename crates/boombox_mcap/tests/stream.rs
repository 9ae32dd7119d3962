//! The streaming session reader: the same session as `read_session`, item by item, reading the
//! file as it goes rather than all at once.
#![allow(clippy::unwrap_used)]

mod common;

use std::cell::Cell;
use std::io::{Cursor, Read};
use std::rc::Rc;

use boombox_mcap::{SessionInfo, SessionItem, SessionStream, SessionWriter, read_session, read_session_bytes, topics};
use common::*;

fn session_bytes(seconds: f64, drops: u64) -> Vec<u8> {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &info()).unwrap();
    write_session(&mut writer, seconds, drops);
    writer.finish().unwrap().into_inner()
}

/// A reader that counts the bytes handed out.
struct Counting<R> {
    inner: R,
    read: Rc<Cell<usize>>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read.set(self.read.get() + n);
        Ok(n)
    }
}

#[test]
fn the_stream_holds_what_read_session_holds() {
    let bytes = session_bytes(3.0, 2);
    let whole = read_session_bytes(&bytes).unwrap();
    let mut audio = vec![Vec::new(); whole.channels];
    let (mut rgb, mut depth, mut poses, mut impacts, mut metadata) = (vec![], vec![], vec![], vec![], vec![]);
    let mut next_frame = 0u64;
    for item in SessionStream::new(bytes.as_slice()) {
        match item.unwrap() {
            SessionItem::Audio(block) => {
                assert_eq!(block.first_frame, next_frame, "blocks follow each other without a gap");
                assert_eq!(block.capture_ns, whole.time_of_frame(block.first_frame));
                assert_eq!((block.sample_rate, usize::from(block.channels)), (whole.sample_rate, whole.channels));
                next_frame += block.frames() as u64;
                for (c, channel) in audio.iter_mut().enumerate() {
                    channel.extend(block.channel(c).unwrap());
                }
            }
            SessionItem::Rgb(frame) => rgb.push(frame),
            SessionItem::Depth(frame) => depth.push(frame),
            SessionItem::Pose(pose) => poses.push(pose),
            SessionItem::Impacts(msg) => impacts.push(msg),
            SessionItem::Metadata { name, values } => metadata.push((name, values)),
            other => panic!("unexpected item {other:?}"),
        }
    }
    assert_eq!(audio, whole.audio);
    assert_eq!(rgb, whole.rgb);
    // Depth holds NaN test pixels: compare bit patterns.
    let bits = |d: &[boombox_mcap::DepthFrame]| -> Vec<(u64, Vec<u32>)> {
        d.iter().map(|f| (f.time_ns, f.depth_mm.iter().map(|v| v.to_bits()).collect())).collect()
    };
    assert_eq!(bits(&depth), bits(&whole.depth));
    assert_eq!(poses, whole.truth.iter().map(|t| t.pose.clone()).collect::<Vec<_>>());
    assert_eq!(
        impacts.iter().map(|m| m.impacts.clone()).collect::<Vec<_>>(),
        whole.truth.iter().map(|t| t.impacts.clone()).collect::<Vec<_>>()
    );
    assert_eq!(metadata.into_iter().collect::<std::collections::BTreeMap<_, _>>(), whole.metadata);
}

#[test]
fn a_file_is_read_as_the_items_are_taken() {
    // 20 s of audio (about 3.5 MB): the first block arrives after the first chunk, not the file.
    let bytes = session_bytes(20.0, 1);
    let read = Rc::new(Cell::new(0));
    let mut stream = SessionStream::new(Counting { inner: bytes.as_slice(), read: Rc::clone(&read) });
    let first_audio = stream.by_ref().map(Result::unwrap).find(|i| matches!(i, SessionItem::Audio(_)));
    assert!(first_audio.is_some());
    assert!(read.get() < bytes.len() / 2, "read {} of {} bytes for the first block", read.get(), bytes.len());
    assert_eq!(stream.count(), stream_len_rest(&bytes));
    assert_eq!(read.get(), bytes.len());
}

/// Items after the first audio block, counted on a fresh stream.
fn stream_len_rest(bytes: &[u8]) -> usize {
    SessionStream::new(bytes).map(Result::unwrap).skip_while(|i| !matches!(i, SessionItem::Audio(_))).count() - 1
}

#[test]
fn a_gap_comes_before_the_block_after_it_and_files_open() {
    let audio = planar_noise(6000, 3);
    let path = temp_path("stream_gap.mcap");
    let mut writer = SessionWriter::create(&path, &SessionInfo::new(SAMPLE_RATE)).unwrap();
    writer.write_audio(START_NS, &interleave(&audio, 0, 1500)).unwrap();
    writer.write_audio(frame_time(START_NS, 3000), &interleave(&audio, 3000, 6000)).unwrap();
    writer.finish().unwrap();

    let items: Vec<SessionItem> = SessionStream::open(&path).unwrap().map(Result::unwrap).collect();
    let whole = read_session(&path).unwrap();
    let gaps: Vec<usize> =
        items.iter().enumerate().filter(|(_, i)| matches!(i, SessionItem::Gap(_))).map(|(k, _)| k).collect();
    assert_eq!(gaps.len(), 1);
    let (SessionItem::Gap(gap), SessionItem::Audio(next)) = (&items[gaps[0]], &items[gaps[0] + 1]) else {
        panic!("a gap then a block: {:?}", &items[gaps[0]..]);
    };
    assert_eq!(*gap, whole.gaps[0]);
    assert_eq!((gap.frame, gap.frames, next.first_frame), (1500, 1500, 3000));
    assert_eq!(next.capture_ns, frame_time(START_NS, 3000));

    std::fs::remove_file(&path).unwrap();
    let err = SessionStream::open(&temp_path("does_not_exist.mcap")).err().unwrap().to_string();
    assert!(err.contains("opening") && err.contains("does_not_exist"), "{err}");
}

#[test]
fn a_schema_mismatch_ends_the_stream_with_the_error() {
    // The session writer refuses a RawImage on the audio topic: write one with the mcap crate.
    let mut raw = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = raw.add_schema("foxglove.RawImage", "protobuf", b"").unwrap();
    let channel = raw.add_channel(schema, topics::AUDIO, "protobuf", &Default::default()).unwrap();
    let header = mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 1, publish_time: 1 };
    raw.write_to_known_channel(&header, b"").unwrap();
    raw.finish().unwrap();
    let bytes = raw.into_inner().into_inner();
    let items: Vec<_> = SessionStream::new(bytes.as_slice()).collect();
    assert_eq!(items.len(), 1);
    let err = items[0].as_ref().unwrap_err().to_string();
    assert!(err.contains("foxglove.RawAudio") && err.contains("foxglove.RawImage"), "{err}");
}

#[test]
fn a_damaged_stream_is_an_error_never_a_panic() {
    let bytes = session_bytes(0.05, 1);
    let mut failures = 0;
    for at in (0..bytes.len()).step_by(7) {
        for flip in [0x01u8, 0x80] {
            let mut damaged = bytes.clone();
            damaged[at] ^= flip;
            let outcome = std::panic::catch_unwind(|| SessionStream::new(damaged.as_slice()).any(|i| i.is_err()));
            failures += usize::from(outcome.expect("no panic"));
        }
        if at % 70 == 0 {
            // A cut stream ends without an error after its last complete record and says so; one
            // cut inside its header is an error.
            let mut stream = SessionStream::new(&bytes[..at]);
            match stream.find_map(Result::err) {
                Some(boombox_mcap::McapError::CutOffHeader { bytes, .. }) => assert_eq!(bytes, at as u64),
                Some(e) => panic!("cut at {at}: {e}"),
                None => assert_eq!(stream.truncation().unwrap().file_bytes, at as u64, "cut at {at}"),
            }
        }
    }
    assert!(failures > 0);
}

#[test]
fn service_events_and_poses_read_back_with_schemas_derived_from_their_types() {
    use boombox_core::Event;
    use boombox_core::Shape;
    use boombox_mcap::{EventMessage, PoseMessage, json_schema};

    let event = Event {
        onset: 44_100,
        start: 43_218,
        len: 65_024,
        channel_onsets: vec![Some(44_100), None, Some(44_130), Some(44_101)],
        peak_dbfs: vec![-3.5, -80.0, -12.25, -6.0],
        clipped: false,
        overlapping: true,
        truncated: false,
    };
    let message = EventMessage { onset_ns: START_NS + 1_000_000_000, sample_rate: SAMPLE_RATE, event };
    let pose = PoseMessage {
        onset_ns: message.onset_ns,
        shape: Shape::SmallCuboid,
        x: 0.03,
        y: -0.02,
        yaw: 1.25,
        confidence: 0.8,
        sigma_m: Some(0.01),
    };
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &info()).unwrap();
    writer.write_audio(START_NS, &interleave(&planar_noise(2048, 5), 0, 2048)).unwrap();
    writer.write_message(topics::EVENTS, message.onset_ns, &message).unwrap();
    writer.write_message(topics::PREDICTED_POSE, pose.onset_ns, &pose).unwrap();
    // The service's Foxglove messages carry the schemas their specs name.
    use boombox_mcap::foxglove::messages::{RawImage, SceneUpdate};
    writer.write_message(topics::SCENE, pose.onset_ns, &SceneUpdate::default()).unwrap();
    for topic in [topics::FEATURES, topics::PREDICTED_RGB, topics::PREDICTED_DEPTH] {
        writer.write_message(topic, pose.onset_ns, &RawImage::default()).unwrap();
    }
    assert!(writer.write_message(topics::SCENE, pose.onset_ns, &RawImage::default()).is_err());
    let bytes = writer.finish().unwrap().into_inner();

    let items: Vec<SessionItem> = SessionStream::new(bytes.as_slice()).map(Result::unwrap).collect();
    assert!(items.contains(&SessionItem::Event(message.clone())), "{items:?}");
    assert!(items.contains(&SessionItem::PredictedPose(pose.clone())));
    let whole = read_session_bytes(&bytes).unwrap();
    assert_eq!(whole.other_topics.get(topics::EVENTS), Some(&1));
    assert_eq!(whole.other_topics.get(topics::PREDICTED_POSE), Some(&1));
    for topic in [topics::SCENE, topics::FEATURES, topics::PREDICTED_RGB, topics::PREDICTED_DEPTH] {
        assert_eq!(whole.other_topics.get(topic), Some(&1), "{topic}");
    }

    // The schema names every field of the JSON the writer wrote, and its types.
    for (schema, json) in [
        (json_schema::<EventMessage>(), serde_json::to_value(&message).unwrap()),
        (json_schema::<PoseMessage>(), serde_json::to_value(&pose).unwrap()),
    ] {
        let schema: serde_json::Value = serde_json::from_str(&schema).unwrap();
        assert_eq!(schema["type"], "object", "{schema}");
        let mut fields: Vec<&String> = json.as_object().unwrap().keys().collect();
        if let Some(inner) = json.get("event") {
            fields.extend(inner.as_object().unwrap().keys());
        }
        let text = schema.to_string();
        for field in fields {
            assert!(text.contains(&format!("\"{field}\"")), "{field} missing from {text}");
        }
    }
    let raw = raw_schema(&bytes, topics::EVENTS);
    assert_eq!(raw, json_schema::<EventMessage>());
}

/// The schema data of a topic's channel, read with the mcap crate alone.
fn raw_schema(bytes: &[u8], topic: &str) -> String {
    let message =
        mcap::MessageStream::new(bytes).unwrap().map(Result::unwrap).find(|m| m.channel.topic == topic).unwrap();
    let schema = message.channel.schema.as_ref().unwrap();
    assert_eq!((schema.name.as_str(), schema.encoding.as_str()), (topics::EVENT_SCHEMA, "jsonschema"));
    String::from_utf8(schema.data.to_vec()).unwrap()
}
