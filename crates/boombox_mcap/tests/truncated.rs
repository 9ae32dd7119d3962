//! Session files that were cut off (their writer killed: no summary, no footer, maybe a partial
//! record at the end): read up to the last complete record with what was lost reported, damage
//! before the end still an error that says where, and `recover`'s complete copy.
#![allow(clippy::unwrap_used)]

mod common;

use std::io::Cursor;
use std::path::Path;
use std::time::Duration;

use boombox_mcap::{
    McapError, SessionItem, SessionStream, SessionWriter, Truncation, check_container, read_session,
    read_session_bytes, recover, topics,
};
use common::*;

/// A live log of `blocks` 1024-frame audio blocks flushed after every message, so each block is a
/// chunk of its own (the first also holds the schema and channel), then finished.
fn live_log(blocks: u64) -> Vec<u8> {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &info()).unwrap();
    writer.set_flush_interval(Some(Duration::ZERO));
    let audio = planar_noise(blocks as usize * 1024, 7);
    for b in 0..blocks as usize {
        let first = b * 1024;
        writer.write_audio(frame_time(START_NS, first as u64), &interleave(&audio, first, first + 1024)).unwrap();
    }
    writer.finish().unwrap().into_inner()
}

/// (offset, length) of each chunk record, from the file's summary (the mcap crate's reader).
fn chunks(bytes: &[u8]) -> Vec<(u64, u64)> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    summary.chunk_indexes.iter().map(|c| (c.chunk_start_offset, c.chunk_length)).collect()
}

/// The offset of the Data End record: where the summary starts after it.
fn data_end(bytes: &[u8]) -> u64 {
    let footer = mcap::read::footer(bytes).unwrap();
    // Data End is 9 bytes of framing and a 4-byte CRC, just before the summary.
    footer.summary_start - 13
}

fn block_time(b: u64) -> u64 {
    frame_time(START_NS, b * 1024)
}

/// A truncation's fields, in the order of its declaration.
type Fields<'a> = (u64, u64, u64, Option<&'a str>, Option<u64>, bool, u64, Option<u64>);

fn fields(t: &Truncation) -> Fields<'_> {
    let partial = t.partial_record.as_deref();
    let Truncation {
        file_bytes,
        complete_bytes,
        lost_bytes,
        partial_record_bytes,
        data_complete,
        messages,
        last_log_time_ns,
        ..
    } = *t;
    (file_bytes, complete_bytes, lost_bytes, partial, partial_record_bytes, data_complete, messages, last_log_time_ns)
}

fn truncation(bytes: &[u8]) -> Truncation {
    read_session_bytes(bytes).unwrap().truncation.expect("a cut file reports its loss")
}

#[test]
fn a_complete_file_reports_nothing_lost() {
    let bytes = live_log(4);
    let session = read_session_bytes(&bytes).unwrap();
    assert_eq!(session.truncation, None);
    assert_eq!(session.frames(), 4 * 1024);
    let mut stream = SessionStream::new(bytes.as_slice());
    assert_eq!(stream.by_ref().map(Result::unwrap).filter(|i| matches!(i, SessionItem::Audio(_))).count(), 4);
    assert_eq!(stream.truncation(), None);
    assert_eq!(check_container(&bytes).unwrap(), None);
}

#[test]
fn a_file_cut_at_a_chunk_boundary_holds_every_chunk_before_the_cut() {
    let bytes = live_log(8);
    let whole = read_session_bytes(&bytes).unwrap();
    let chunks = chunks(&bytes);
    assert_eq!(chunks.len(), 8);
    for (k, &(start, len)) in chunks.iter().enumerate() {
        // Right after chunk k (its message indexes lost), and where chunk k + 1 starts.
        let next = chunks.get(k + 1).map_or(data_end(&bytes), |c| c.0);
        for cut in [start + len, next] {
            let session = read_session_bytes(&bytes[..cut as usize]).unwrap();
            let blocks = k as u64 + 1;
            assert_eq!(session.frames() as u64, blocks * 1024, "cut at {cut}");
            assert_eq!(session.audio[3][..], whole.audio[3][..session.frames()]);
            let t = session.truncation.unwrap();
            assert_eq!(
                fields(&t),
                (cut, cut, 0, None, None, false, blocks, Some(block_time(k as u64))),
                "cut at {cut}"
            );
        }
    }
}

#[test]
fn a_file_cut_inside_a_chunk_holds_the_chunks_before_it_and_names_the_partial_one() {
    let bytes = live_log(8);
    let chunks = chunks(&bytes);
    for (k, &(start, len)) in chunks.iter().enumerate().skip(1) {
        for cut in [start + 1, start + 9, start + len / 2, start + len - 1] {
            let t = truncation(&bytes[..cut as usize]);
            let session = read_session_bytes(&bytes[..cut as usize]).unwrap();
            assert_eq!(session.frames() as u64, k as u64 * 1024, "cut at {cut}");
            // The opcode is there from the first byte on, the stated length from the ninth.
            let stated = (cut >= start + 9).then_some(len);
            let last = Some(block_time(k as u64 - 1));
            let expected = (cut, start, cut - start, Some("Chunk"), stated, false, k as u64, last);
            assert_eq!(fields(&t), expected, "cut at {cut}");
        }
    }
    // What it says, in words.
    let (start, len) = chunks[5];
    let cut = start + len / 2;
    let t = truncation(&bytes[..cut as usize]);
    assert_eq!(
        t.to_string(),
        format!(
            "cut off after byte {start} of {cut}: {} bytes lost in a partial Chunk record of {len} bytes, no summary \
             or footer; read 5 messages up to log time {} ns",
            cut - start,
            block_time(4)
        )
    );
}

#[test]
fn a_file_cut_after_its_data_has_every_message_and_says_the_summary_is_missing() {
    let bytes = live_log(3);
    let end = data_end(&bytes);
    let (last_start, last_len) = *chunks(&bytes).last().unwrap();
    // Inside the message index after the last chunk.
    let t = truncation(&bytes[..(last_start + last_len + 3) as usize]);
    assert_eq!((t.partial_record.as_deref(), t.lost_bytes, t.messages), (Some("Message Index"), 3, 3));
    // Inside the summary, inside the footer, inside the end magic.
    for (cut, kind) in
        [(end + 13 + 5, "Schema"), (bytes.len() as u64 - 8 - 20, "Footer"), (bytes.len() as u64 - 3, "end magic")]
    {
        let t = truncation(&bytes[..cut as usize]);
        assert!(t.data_complete, "cut at {cut}: {t:?}");
        assert_eq!((t.partial_record.as_deref(), t.messages), (Some(kind), 3), "cut at {cut}: {t:?}");
        assert_eq!(t.file_bytes, cut);
        assert!(t.to_string().contains("every message is there but the summary or footer is not"), "{t}");
    }
}

#[test]
fn a_file_cut_inside_its_header_is_an_error_naming_the_file() {
    let bytes = live_log(1);
    let path = temp_path("cut_header.mcap");
    for (cut, expected) in [
        (0, "the 8-byte MCAP magic and a Header record"),
        (5, "the 8-byte MCAP magic and a Header record"),
        (12, "a complete Header record after the magic"),
    ] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let err = read_session(&path).unwrap_err();
        assert!(matches!(err, McapError::CutOffHeader { bytes, .. } if bytes == cut as u64), "{err:?}");
        assert_eq!(
            err.to_string(),
            format!("MCAP container {} ends inside its header, after {cut} bytes: expected {expected}", path.display())
        );
        let err = SessionStream::open(&path).unwrap().find_map(Result::err).unwrap().to_string();
        assert!(err.contains(&format!("after {cut} bytes")), "{err}");
    }
    std::fs::write(&path, b"this is not an MCAP file").unwrap();
    let err = read_session(&path).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "MCAP container {}: expected the MCAP magic 89 4D 43 41 50 30 0D 0A at byte 0, found 74 68 69 73 20 69 \
             73 20 (\"this is \")",
            path.display()
        )
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn damage_before_the_end_is_an_error_that_says_where() {
    let bytes = live_log(6);
    let chunks = chunks(&bytes);
    let path = temp_path("damaged_middle.mcap");
    for k in [2, 5] {
        // A byte of chunk k's compressed records flipped: the chunk CRC, checked before any of its
        // records is used, fails (the last chunk too: it is complete).
        let (start, len) = chunks[k];
        let mut damaged = bytes.clone();
        damaged[(start + len - 10) as usize] ^= 0x10;
        std::fs::write(&path, &damaged).unwrap();
        let err = read_session(&path).unwrap_err();
        let McapError::Damaged { offset, record, .. } = &err else { panic!("{err:?}") };
        assert_eq!((*offset, record.as_str()), (start, "Chunk record"));
        let msg = err.to_string();
        let prefix = format!("MCAP container {}: the Chunk record at byte {start} is damaged: ", path.display());
        assert!(msg.starts_with(&prefix), "{msg}");
        assert!(msg.contains("expected") && msg.contains("got"), "{msg}");
        // The stream yields the chunks before it, then the error.
        let items: Vec<_> = SessionStream::open(&path).unwrap().collect();
        let audio = items.iter().filter(|i| matches!(i, Ok(SessionItem::Audio(_)))).count();
        assert_eq!(audio, k);
        assert!(items.last().unwrap().as_ref().unwrap_err().to_string().starts_with(&prefix));
    }
    // A chunk whose header names an unknown compression.
    let (start, _) = chunks[1];
    let mut damaged = bytes.clone();
    // Framing (9), start and end time (16), uncompressed size (8) and CRC (4), then the
    // compression's length (4) and name ("zstd").
    let name = (start + 9 + 16 + 8 + 4 + 4) as usize;
    assert_eq!(&damaged[name..name + 4], b"zstd");
    damaged[name..name + 4].copy_from_slice(b"zsxd");
    let msg = read_session_bytes(&damaged).unwrap_err().to_string();
    assert_eq!(
        msg,
        format!(
            "MCAP container <bytes>: the Chunk record at byte {start} is damaged: its compression is \"zsxd\", \
             expected \"\", \"zstd\" or \"lz4\""
        )
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn the_stream_of_a_cut_file_ends_without_an_error_and_then_reports_the_loss() {
    let bytes = live_log(5);
    let (start, len) = chunks(&bytes)[3];
    let cut = &bytes[..(start + len / 3) as usize];
    let mut stream = SessionStream::new(cut);
    let mut audio = 0;
    while let Some(item) = stream.next() {
        assert_eq!(stream.truncation(), None, "known at the end only");
        audio += usize::from(matches!(item.unwrap(), SessionItem::Audio(_)));
    }
    assert_eq!(audio, 3);
    assert_eq!(stream.truncation(), Some(&truncation(cut)));
    assert!(stream.next().is_none());
}

#[test]
fn recover_writes_an_indexed_copy_of_what_a_cut_file_holds() {
    let bytes = live_log(7);
    let (start, len) = chunks(&bytes)[5];
    let dir = temp_path("recover");
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("killed.mcap");
    let output = dir.join("recovered.mcap");
    std::fs::write(&input, &bytes[..(start + len / 2) as usize]).unwrap();

    let summary = recover(&input, &output).unwrap();
    let cut = read_session(&input).unwrap();
    assert_eq!(summary.messages, 5);
    assert_eq!(summary.topics, [(topics::AUDIO.to_string(), 5)].into());
    assert_eq!(summary.metadata_records, 2);
    assert_eq!((summary.first_log_time_ns, summary.last_log_time_ns), (Some(block_time(0)), Some(block_time(4))));
    assert_eq!(summary.truncation, cut.truncation);
    assert_eq!(summary.lost_bytes(), len / 2);
    assert_eq!((summary.input.as_path(), summary.output.as_path()), (input.as_path(), output.as_path()));
    let copy = std::fs::read(&output).unwrap();
    assert_eq!(summary.output_bytes, copy.len() as u64);
    assert!(!dir.join("recovered.partial.mcap").exists());

    // Complete and indexed: a summary with statistics and chunk indexes, read back whole.
    let index = mcap::Summary::read(&copy).unwrap().expect("the copy has a summary");
    assert_eq!(index.stats.unwrap().message_count, 5);
    assert!(!index.chunk_indexes.is_empty());
    let recovered = read_session(&output).unwrap();
    assert_eq!(recovered.truncation, None);
    assert_eq!(recovered, boombox_mcap::Session { truncation: None, ..cut.clone() });

    // A complete file copies whole, and a second recovery replaces the first copy.
    std::fs::write(&input, &bytes).unwrap();
    let summary = recover(&input, &output).unwrap();
    assert_eq!((summary.messages, summary.lost_bytes(), summary.truncation), (7, 0, None));
    assert_eq!(read_session(&output).unwrap(), read_session(&input).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn recover_refuses_to_write_over_its_input() {
    let bytes = live_log(2);
    let dir = temp_path("recover_same");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let input = dir.join("log.mcap");
    std::fs::write(&input, &bytes[..bytes.len() - 100]).unwrap();
    let link = dir.join("link.mcap");
    std::os::unix::fs::symlink(&input, &link).unwrap();
    let resolved = std::fs::canonicalize(&input).unwrap();
    let dotted = dir.join("sub").join("..").join("log.mcap");
    for output in [input.clone(), link.clone(), dotted] {
        let err = recover(&input, &output).unwrap_err();
        assert!(matches!(err, McapError::SameFile { .. }), "{err:?}");
        assert_eq!(
            err.to_string(),
            format!(
                "recovering {}: the output {} is the input (both are {}): expected another file",
                input.display(),
                output.display(),
                resolved.display()
            )
        );
    }
    // Through the link as the input, too.
    let err = recover(&link, &input).unwrap_err().to_string();
    assert!(err.starts_with(&format!("recovering {}: the output {} is the input", link.display(), input.display())));
    // The inputs are as they were, and nothing was written.
    assert_eq!(std::fs::read(&input).unwrap(), &bytes[..bytes.len() - 100]);
    assert!(!dir.join("log.partial.mcap").exists());
    // A killed log recovered to its own final name (its staging name is the input): the copy is
    // staged under another name, and the input stays.
    let staged_input = dir.join("out.partial.mcap");
    std::fs::copy(&input, &staged_input).unwrap();
    let summary = recover(&staged_input, &dir.join("out.mcap")).unwrap();
    assert!(summary.truncation.is_some() && dir.join("out.mcap").exists());
    assert_eq!(std::fs::read(&staged_input).unwrap(), &bytes[..bytes.len() - 100]);
    assert!(!dir.join("out.recovering.partial.mcap").exists());
    // A missing input and an output in a missing folder name the path.
    let err = recover(&dir.join("nope.mcap"), &dir.join("x.mcap")).unwrap_err().to_string();
    assert!(err.starts_with(&format!("opening {}", dir.join("nope.mcap").display())), "{err}");
    let err = recover(&input, &dir.join("no_folder").join("x.mcap")).unwrap_err().to_string();
    let staged = dir.join("no_folder").join("x.partial.mcap");
    assert!(err.starts_with(&format!("creating {}", staged.display())) && err.contains("No such file"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn recover_fails_on_damage_before_the_end_and_leaves_no_copy() {
    let bytes = live_log(4);
    let (start, len) = chunks(&bytes)[1];
    let mut damaged = bytes.clone();
    damaged[(start + len - 10) as usize] ^= 0x10;
    let dir = temp_path("recover_damaged");
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("in.mcap");
    std::fs::write(&input, &damaged).unwrap();
    let err = recover(&input, &dir.join("out.mcap")).unwrap_err().to_string();
    assert!(
        err.starts_with(&format!("MCAP container {}: the Chunk record at byte {start} is damaged", input.display()))
    );
    assert!(!dir.join("out.mcap").exists() && !dir.join("out.partial.mcap").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cut_simulated_session_reads_and_recovers() {
    // 8 s of audio in 1 MiB chunks, then images and truth: cut inside the audio.
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &info()).unwrap();
    write_session(&mut writer, 8.0, 2);
    let bytes = writer.finish().unwrap().into_inner();
    let whole = read_session_bytes(&bytes).unwrap();
    let cut = &bytes[..bytes.len() * 3 / 4];
    let session = read_session_bytes(cut).unwrap();
    let t = session.truncation.clone().unwrap();
    assert!(t.lost_bytes > 0 && !t.data_complete, "{t:?}");
    assert!(session.frames() > 0 && session.frames() < whole.frames());
    assert!(session.truth.is_empty() && whole.truth.len() == 2);
    assert_eq!(session.audio[0][..], whole.audio[0][..session.frames()]);
    let dir = temp_path("recover_sim");
    std::fs::create_dir_all(&dir).unwrap();
    let (input, output) = (dir.join("in.mcap"), dir.join("out"));
    std::fs::write(&input, cut).unwrap();
    let summary = recover(&input, &output).unwrap();
    assert_eq!(summary.truncation, Some(t));
    assert_eq!(read_session(&output).unwrap(), boombox_mcap::Session { truncation: None, ..session });
    assert!(!Path::new(&dir.join("out.partial")).exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_drop_whose_truth_is_cut_between_its_two_messages_is_left_out() {
    let mut writer = SessionWriter::new(Cursor::new(Vec::new()), &info()).unwrap();
    writer.set_flush_interval(Some(Duration::ZERO));
    writer.write_audio(START_NS, &interleave(&planar_noise(2048, 1), 0, 2048)).unwrap();
    writer.write_truth(START_NS + 1_000, &truth(0, START_NS + 500_000_000)).unwrap();
    writer.write_truth(START_NS + 2_000, &truth(1, START_NS + 600_000_000)).unwrap();
    let bytes = writer.finish().unwrap().into_inner();
    assert_eq!(read_session_bytes(&bytes).unwrap().truth.len(), 2);
    // Chunks: two audio blocks, then pose 0, impacts 0, pose 1, impacts 1; cut after pose 1.
    let chunks = chunks(&bytes);
    assert_eq!(chunks.len(), 6);
    let (start, len) = chunks[4];
    let session = read_session_bytes(&bytes[..(start + len) as usize]).unwrap();
    assert_eq!(session.truth.iter().map(|t| t.pose.drop_id).collect::<Vec<_>>(), [0]);
    assert_eq!(session.truncation.unwrap().messages, 5);
}
