//! Round trips and refusals of Boombox MCAP sessions.
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::BTreeMap;
use std::io::Cursor;

use boombox_mcap::foxglove::messages::{RawAudio, RawImage, Timestamp};
use boombox_mcap::{McapError, SessionInfo, SessionWriter, read_session, read_session_bytes, topics};
use common::*;
use prost::Message as _;

fn write_to_vec(seconds: f64, drops: u64) -> (Vec<u8>, Written) {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &info()).unwrap();
    let written = write_session(&mut writer, seconds, drops);
    (writer.finish().unwrap().into_inner(), written)
}

/// The raw messages of a topic: (log time, publish time, data), read with the mcap crate alone.
fn raw_messages(bytes: &[u8], topic: &str) -> Vec<(u64, u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == topic)
        .map(|m| (m.log_time, m.publish_time, m.data.into_owned()))
        .collect()
}

#[test]
fn round_trip_is_bit_exact() {
    let path = temp_path("round_trip.mcap");
    let mut writer = SessionWriter::create(&path, &info()).unwrap();
    let written = write_session(&mut writer, 5.3, 3);
    writer.finish().unwrap();
    let session = read_session(&path).unwrap();

    assert_eq!(session.sample_rate, SAMPLE_RATE);
    assert_eq!(session.channels, CHANNELS);
    assert_eq!(session.audio_start_ns, START_NS);
    assert_eq!(session.frames(), written.audio[0].len());
    assert!(session.audio == written.audio, "audio differs");
    assert!(session.gaps.is_empty());

    assert_eq!(session.rgb.len(), 3);
    for (frame, (t, w, h, rgb)) in session.rgb.iter().zip(&written.rgb) {
        assert_eq!((frame.time_ns, frame.width, frame.height), (*t, *w, *h));
        assert!(&frame.rgb == rgb);
    }
    assert_eq!(session.depth.len(), 3);
    for (frame, (t, w, h, depth)) in session.depth.iter().zip(&written.depth) {
        assert_eq!((frame.time_ns, frame.width, frame.height), (*t, *w, *h));
        let bits = |v: &[f32]| v.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&frame.depth_mm), bits(depth));
    }
    assert_eq!(session.truth, written.truth);

    assert_eq!(session.box_config(), Some(BOX_TOML));
    let record = session.session_record().unwrap();
    assert_eq!(record["sample_rate"], "44100");
    assert_eq!(record["channels"], "4");
    assert_eq!(record["audio_format"], "pcm-s16");
    assert_eq!(record["audio_block_frames"], "1024");
    assert_eq!(record["source"], "sim");
    assert_eq!(session.metadata["boombox.test"], written.extra_metadata);
    assert_eq!(session.metadata.len(), 3);
    assert!(session.other_topics.is_empty());

    // Frame <-> time helpers follow the sample clock.
    assert_eq!(session.time_of_frame(44_100), START_NS + 1_000_000_000);
    assert_eq!(session.frame_of_time(START_NS + 1_000_000_000), Some(44_100));
    assert_eq!(session.frame_of_time(START_NS - 1_000_000), None);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn audio_blocks_are_1024_frames_stamped_with_their_first_frame() {
    let (bytes, written) = write_to_vec(2.0, 0);
    let frames = written.audio[0].len();
    let blocks = raw_messages(&bytes, topics::AUDIO);
    assert_eq!(blocks.len(), frames.div_ceil(1024));
    let mut all = Vec::new();
    for (k, (log_time, publish_time, data)) in blocks.iter().enumerate() {
        let msg = RawAudio::decode(data.as_slice()).unwrap();
        let expected_time = frame_time(START_NS, k as u64 * 1024);
        assert_eq!(*log_time, expected_time, "block {k} log time");
        assert_eq!(*publish_time, expected_time);
        let ts = msg.timestamp.unwrap();
        assert_eq!(u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec()), expected_time);
        assert_eq!(msg.format, "pcm-s16");
        assert_eq!((msg.sample_rate, msg.number_of_channels), (SAMPLE_RATE, 4));
        let block_frames = if k + 1 < blocks.len() { 1024 } else { frames - 1024 * k };
        assert_eq!(msg.data.len(), block_frames * 4 * 2, "block {k} length");
        all.extend(msg.data.chunks_exact(2).map(|b| i16::from_le_bytes([b[0], b[1]])));
    }
    // Interleaved, little-endian, in order.
    assert!(all == interleave(&written.audio, 0, frames));

    // The schema records are Foxglove's own.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let audio_channel = summary.channels.values().find(|c| c.topic == topics::AUDIO).unwrap();
    let schema = audio_channel.schema.as_ref().unwrap();
    assert_eq!((schema.name.as_str(), schema.encoding.as_str()), ("foxglove.RawAudio", "protobuf"));
    assert_eq!(audio_channel.message_encoding, "protobuf");
}

#[test]
fn planar_writes_match_interleaved_writes() {
    let audio = planar_noise(5000, 9);
    let mut a = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    a.write_audio(START_NS, &interleave(&audio, 0, 5000)).unwrap();
    let mut b = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let slices: Vec<&[i16]> = audio.iter().map(|c| &c[..3000]).collect();
    b.write_audio_planar(START_NS, &slices).unwrap();
    let slices: Vec<&[i16]> = audio.iter().map(|c| &c[3000..]).collect();
    b.write_audio_planar(frame_time(START_NS, 3000), &slices).unwrap();
    let a = read_session_bytes(&a.finish().unwrap().into_inner()).unwrap();
    let b = read_session_bytes(&b.finish().unwrap().into_inner()).unwrap();
    assert!(a.audio == audio && b.audio == audio);
}

#[test]
fn a_gap_is_a_short_block_and_reads_back_zero_filled() {
    let audio = planar_noise(6000, 3);
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    writer.write_audio(START_NS, &interleave(&audio, 0, 1500)).unwrap();
    // 1500 frames missing, then the rest.
    writer.write_audio(frame_time(START_NS, 3000), &interleave(&audio, 3000, 6000)).unwrap();
    let bytes = writer.finish().unwrap().into_inner();

    let lengths: Vec<usize> = raw_messages(&bytes, topics::AUDIO)
        .iter()
        .map(|(_, _, d)| RawAudio::decode(d.as_slice()).unwrap().data.len() / 8)
        .collect();
    assert_eq!(lengths, vec![1024, 476, 1024, 1024, 952]);

    let session = read_session_bytes(&bytes).unwrap();
    assert_eq!(session.frames(), 6000);
    assert_eq!(session.gaps.len(), 1);
    assert_eq!((session.gaps[0].frame, session.gaps[0].frames), (1500, 1500));
    assert_eq!(session.gaps[0].time_ns, frame_time(START_NS, 1500));
    for c in 0..CHANNELS {
        assert_eq!(session.audio[c][..1500], audio[c][..1500]);
        assert!(session.audio[c][1500..3000].iter().all(|&s| s == 0));
        assert_eq!(session.audio[c][3000..], audio[c][3000..]);
    }
}

#[test]
fn jitter_under_half_a_frame_continues_the_stream() {
    let audio = planar_noise(3000, 4);
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    writer.write_audio(START_NS, &interleave(&audio, 0, 1000)).unwrap();
    // 10 us late (0.44 frame): still the same stream; blocks stay on the sample clock.
    writer.write_audio(frame_time(START_NS, 1000) + 10_000, &interleave(&audio, 1000, 3000)).unwrap();
    let bytes = writer.finish().unwrap().into_inner();
    let times: Vec<u64> = raw_messages(&bytes, topics::AUDIO).iter().map(|m| m.0).collect();
    assert_eq!(times, vec![START_NS, frame_time(START_NS, 1024), frame_time(START_NS, 2048)]);
    let session = read_session_bytes(&bytes).unwrap();
    assert!(session.gaps.is_empty() && session.audio == audio);
}

#[test]
fn overlapping_audio_is_refused() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    writer.write_audio(START_NS, &vec![0; 4 * 1024]).unwrap();
    let err = writer.write_audio(START_NS, &[0; 4 * 10]).unwrap_err();
    assert!(matches!(err, McapError::AudioOverlap { frames: 1024, .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains(&START_NS.to_string()) && msg.contains(&frame_time(START_NS, 1024).to_string()), "{msg}");
    // The reader refuses overlapping blocks too (written here as raw messages).
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    for t in [START_NS, START_NS + 1_000_000] {
        let block = RawAudio {
            timestamp: Some(Timestamp::new((t / 1_000_000_000) as u32, (t % 1_000_000_000) as u32)),
            data: vec![0u8; 1024 * 8].into(),
            format: "pcm-s16".into(),
            sample_rate: SAMPLE_RATE,
            number_of_channels: 4,
        };
        writer.write_message(topics::AUDIO, t, &block).unwrap();
    }
    let err = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap_err();
    assert!(matches!(err, McapError::AudioOverlap { .. }), "{err:?}");
}

#[test]
fn bad_audio_arguments_are_refused() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let msg = writer.write_audio(0, &[0; 4099]).unwrap_err().to_string();
    assert!(msg.contains("multiple of 4 channels") && msg.contains("4099 samples"), "{msg}");
    let a = [0i16; 10];
    let b = [0i16; 9];
    let msg = writer.write_audio_planar(0, &[&a, &a, &a]).unwrap_err().to_string();
    assert!(msg.contains("4 channels") && msg.contains("got 3"), "{msg}");
    let msg = writer.write_audio_planar(0, &[&a, &a, &b, &a]).unwrap_err().to_string();
    assert!(msg.contains("channel 2") && msg.contains("10 frames") && msg.contains("got 9"), "{msg}");
    let msg = writer.write_audio(u64::MAX, &[0; 4]).unwrap_err().to_string();
    assert!(msg.contains("u32 seconds"), "{msg}");

    let mut info = SessionInfo::new(SAMPLE_RATE);
    info.channels = 0;
    let msg = SessionWriter::new(Cursor::new(Vec::new()), &info).unwrap_err().to_string();
    assert!(msg.contains("channels") && msg.contains("got 0"), "{msg}");
    let mut info = SessionInfo::new(0);
    info.channels = 4;
    assert!(SessionWriter::new(Cursor::new(Vec::new()), &info).unwrap_err().to_string().contains("sample_rate"));
    let mut info = SessionInfo::new(SAMPLE_RATE);
    info.metadata.insert("channels".into(), "5".into());
    let msg = SessionWriter::new(Cursor::new(Vec::new()), &info).unwrap_err().to_string();
    assert!(msg.contains("\"channels\""), "{msg}");
}

#[test]
fn a_channel_count_other_than_the_session_is_refused_on_read() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let block = RawAudio {
        timestamp: Some(Timestamp::new(1, 0)),
        data: vec![0u8; 1024 * 4].into(),
        format: "pcm-s16".into(),
        sample_rate: SAMPLE_RATE,
        number_of_channels: 2,
    };
    writer.write_message(topics::AUDIO, 1_000_000_000, &block).unwrap();
    let msg = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap_err().to_string();
    assert!(
        msg.contains("/boombox/audio") && msg.contains("number_of_channels is 2") && msg.contains("expected 4"),
        "{msg}"
    );

    // Blocks that disagree with each other.
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    writer.write_audio(START_NS, &vec![0; 4 * 1024]).unwrap();
    let later = START_NS + 1_000_000_000;
    let odd = RawAudio {
        timestamp: Some(Timestamp::new((later / 1_000_000_000) as u32, (later % 1_000_000_000) as u32)),
        number_of_channels: 1,
        ..block.clone()
    };
    writer.write_message(topics::AUDIO, later, &odd).unwrap();
    let msg = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap_err().to_string();
    assert!(msg.contains("number_of_channels is 1, expected 4 like the first block"), "{msg}");

    // A data length that is not whole frames.
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let ragged = RawAudio { number_of_channels: 4, data: vec![0u8; 8 * 10 + 2].into(), ..block };
    writer.write_message(topics::AUDIO, 1_000_000_000, &ragged).unwrap();
    let msg = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap_err().to_string();
    assert!(msg.contains("multiple of 8 bytes") && msg.contains("82 bytes"), "{msg}");
}

#[test]
fn a_topic_with_an_unexpected_schema_is_refused() {
    // Written with the mcap crate directly: /boombox/audio carrying foxglove.RawImage.
    let mut writer = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = <RawImage as boombox_mcap::foxglove::Encode>::get_schema().unwrap();
    let schema_id = writer.add_schema(&schema.name, &schema.encoding, &schema.data).unwrap();
    let channel = writer.add_channel(schema_id, topics::AUDIO, "protobuf", &BTreeMap::new()).unwrap();
    let image = RawImage {
        width: 1,
        height: 1,
        encoding: "rgb8".into(),
        step: 3,
        data: vec![1, 2, 3].into(),
        ..Default::default()
    };
    let header = mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 5, publish_time: 5 };
    writer.write_to_known_channel(&header, &image.encode_to_vec()).unwrap();
    writer.finish().unwrap();
    let bytes = writer.into_inner().into_inner();
    let err = read_session_bytes(&bytes).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, McapError::SchemaMismatch { .. }), "{err:?}");
    assert!(
        msg.contains("topic /boombox/audio")
            && msg.contains("expected schema foxglove.RawAudio")
            && msg.contains("found schema foxglove.RawImage"),
        "{msg}"
    );

    // A JSON topic without a schema.
    let mut writer = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let channel = writer.add_channel(0, topics::TRUTH_POSE, "json", &BTreeMap::new()).unwrap();
    let header = mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 5, publish_time: 5 };
    writer.write_to_known_channel(&header, b"{}").unwrap();
    writer.finish().unwrap();
    let msg = read_session_bytes(&writer.into_inner().into_inner()).unwrap_err().to_string();
    assert!(
        msg.contains("/boombox/truth/pose") && msg.contains("boombox.PoseTruth") && msg.contains("no schema"),
        "{msg}"
    );

    // The writer refuses a known topic with another schema.
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let msg = writer.write_message(topics::CAMERA_DEPTH, 0, &RawAudio::default()).unwrap_err().to_string();
    assert!(msg.contains("/camera/depth") && msg.contains("expected schema foxglove.RawImage"), "{msg}");
    // ... and a second schema on a new topic.
    writer.write_message("/boombox/features", 0, &image).unwrap();
    let msg = writer.write_message("/boombox/features", 1, &RawAudio::default()).unwrap_err().to_string();
    assert!(msg.contains("/boombox/features") && msg.contains("found schema foxglove.RawAudio"), "{msg}");
}

#[test]
fn wrong_image_encodings_and_sizes_are_refused() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let msg = writer.write_rgb(0, 4, 3, &[0; 35]).unwrap_err().to_string();
    assert!(msg.contains("36 values for 4 x 3 x 3") && msg.contains("35 values"), "{msg}");
    let msg = writer.write_depth(0, 4, 3, &[0.0; 13]).unwrap_err().to_string();
    assert!(msg.contains("12 values") && msg.contains("13 values"), "{msg}");
    assert!(writer.write_rgb(0, 0, 3, &[]).unwrap_err().to_string().contains("0 x 3"));

    let bgr = RawImage {
        width: 1,
        height: 1,
        encoding: "bgr8".into(),
        step: 3,
        data: vec![1, 2, 3].into(),
        ..Default::default()
    };
    writer.write_message(topics::CAMERA_RGB, 7, &bgr).unwrap();
    let msg = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap_err().to_string();
    assert!(msg.contains("/camera/rgb") && msg.contains("encoding is \"bgr8\", expected \"rgb8\""), "{msg}");
}

#[test]
fn padded_image_rows_are_unpadded() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let padded = RawImage {
        width: 2,
        height: 2,
        encoding: "rgb8".into(),
        step: 8,
        data: vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0].into(),
        ..Default::default()
    };
    writer.write_message(topics::CAMERA_RGB, 7, &padded).unwrap();
    let session = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap();
    assert_eq!(session.rgb[0].rgb, (1..=12).collect::<Vec<u8>>());
    assert_eq!(session.rgb[0].time_ns, 7); // no timestamp: the log time
}

#[test]
fn truth_must_pair_up_and_drop_ids_are_unique() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    writer.write_truth(5, &truth(1, 2_000_000_000)).unwrap();
    let msg = writer.write_truth(6, &truth(1, 3_000_000_000)).unwrap_err().to_string();
    assert!(msg.contains("drop 1") && msg.contains("twice"), "{msg}");
    // A pose without impacts.
    writer.write_message(topics::TRUTH_POSE, 7, &truth(2, 2_000_000_000).pose).unwrap();
    let msg = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap_err().to_string();
    assert!(msg.contains("drop 2") && msg.contains("none on /boombox/truth/impacts"), "{msg}");

    let mut bad = truth(3, 2_000_000_000);
    bad.pose.yaw = f64::INFINITY;
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &SessionInfo::new(SAMPLE_RATE)).unwrap();
    let msg = writer.write_truth(0, &bad).unwrap_err().to_string();
    assert!(msg.contains("drop 3 yaw") && msg.contains("inf"), "{msg}");
}

#[test]
fn metadata_names_are_unique_and_sessions_without_audio_read() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &info()).unwrap();
    let err = writer.write_metadata(topics::SESSION_RECORD, BTreeMap::new()).unwrap_err();
    assert!(matches!(err, McapError::DuplicateMetadata(ref n) if n == "boombox.session"), "{err:?}");
    let session = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap();
    assert_eq!((session.sample_rate, session.channels, session.frames()), (SAMPLE_RATE, 4, 0));

    // No audio and no session record: nothing says the rate.
    let mut writer = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    writer.finish().unwrap();
    let msg = read_session_bytes(&writer.into_inner().into_inner()).unwrap_err().to_string();
    assert!(msg.contains("no audio on /boombox/audio"), "{msg}");
}

#[test]
fn unknown_topics_are_counted_and_every_compression_reads() {
    for compression in
        [boombox_mcap::Compression::None, boombox_mcap::Compression::Lz4, boombox_mcap::Compression::Zstd]
    {
        let mut writer = SessionWriter::new_with(Cursor::new(Vec::new()), &info(), compression).unwrap();
        let written = write_session(&mut writer, 0.5, 1);
        let image = RawImage {
            width: 1,
            height: 1,
            encoding: "mono8".into(),
            step: 1,
            data: vec![9].into(),
            ..Default::default()
        };
        for t in 0..3 {
            writer.write_message("/boombox/features", t, &image).unwrap();
        }
        let session = read_session_bytes(&writer.finish().unwrap().into_inner()).unwrap();
        assert!(session.audio == written.audio, "{compression:?}");
        assert_eq!(session.other_topics, BTreeMap::from([("/boombox/features".to_string(), 3)]));
    }
}

#[test]
fn a_dropped_writer_still_leaves_a_readable_file() {
    let path = temp_path("dropped.mcap");
    {
        let mut writer = SessionWriter::create(&path, &info()).unwrap();
        writer.write_audio(START_NS, &vec![7; 4 * 1500]).unwrap();
    }
    let session = read_session(&path).unwrap();
    assert_eq!(session.frames(), 1500);
    std::fs::remove_file(&path).unwrap();
    let msg = read_session(&path).unwrap_err().to_string();
    assert!(msg.contains("reading") && msg.contains("dropped.mcap"), "{msg}");
}

#[test]
fn a_damaged_file_is_an_error_never_a_panic() {
    // A flipped byte in a chunk's header or its compressed records used to reach the decompressor,
    // which panicked ("capacity overflow") or aborted on allocating a corrupt size (4e18 bytes for
    // byte 361 of this file flipped by 0x80). Every byte of the file's start (the first chunk's
    // header) is flipped, then every 61st of the rest.
    let (bytes, _) = write_to_vec(0.05, 1);
    let mut failures = 0;
    let positions = (0..bytes.len().min(1024)).chain((1024..bytes.len()).step_by(61));
    for (k, at) in positions.enumerate() {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut damaged = bytes.clone();
            damaged[at] ^= flip;
            failures += usize::from(read_session_bytes(&damaged).is_err());
        }
        if k % 16 == 0 {
            // A cut file reads up to its last complete record and says so; one cut before its
            // audio has no sample rate, one cut inside its header nothing at all.
            match read_session_bytes(&bytes[..at]) {
                Ok(session) => assert_eq!(session.truncation.unwrap().file_bytes, at as u64, "cut at {at}"),
                Err(McapError::NoAudio { .. } | McapError::CutOffHeader { .. }) => {}
                Err(e) => panic!("cut at {at}: {e}"),
            }
        }
    }
    assert!(failures > 0);
    let err = read_session_bytes(&[]).unwrap_err().to_string();
    assert!(err.contains("MCAP container <bytes> ends inside its header, after 0 bytes"), "{err}");
}
