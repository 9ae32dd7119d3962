//! The Foxglove live view on loopback: `boomboxd run --foxglove 127.0.0.1:0` on simulated drops, a
//! WebSocket client (tungstenite, the Foxglove server's own) that subscribes to the scene as the
//! Foxglove app does, and the SceneUpdate of a drop decoded with the schema's protobuf type.
#![cfg(feature = "foxglove-live")]

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use boombox_mcap::foxglove::messages::SceneUpdate;
use prost::Message as _;
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// The next text or binary message, or `None` past `deadline`.
fn next(socket: &mut WebSocket<MaybeTlsStream<TcpStream>>, deadline: Instant) -> Option<Message> {
    while Instant::now() < deadline {
        match socket.read() {
            Ok(m @ (Message::Text(_) | Message::Binary(_))) => return Some(m),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(e) => panic!("reading the live view: {e}"),
        }
    }
    None
}

#[test]
fn a_websocket_client_receives_the_scene_update_of_a_simulated_drop() {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let mut args = vec!["run", "--source", "sim:0:1", "--drops", "6", "--realtime", "--foxglove", "127.0.0.1:0"];
    let shipped = models.join("boombox_pose.onnx").exists();
    let models = models.display().to_string();
    if shipped {
        args.extend(["--model", &models]);
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_boomboxd"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("boomboxd starts");
    // The address is said on stderr; the rest of stderr is read on so that boomboxd never blocks.
    let stderr = BufReader::new(child.stderr.take().expect("stderr"));
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut said = Vec::new();
        for line in stderr.lines().map_while(Result::ok) {
            if let Some(at) = line.find("ws://") {
                let address: String = line[at..].split_whitespace().next().unwrap_or_default().into();
                let _ = tx.send(address);
            }
            said.push(line);
        }
        said
    });
    let address = rx.recv_timeout(Duration::from_secs(120)).expect("boomboxd says the live view's address");

    let mut request = address.as_str().into_client_request().expect("a request");
    request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().expect("a header"));
    let (mut socket, _) = tungstenite::connect(request).expect("the live view accepts a Foxglove client");
    if let MaybeTlsStream::Plain(tcp) = socket.get_mut() {
        tcp.set_read_timeout(Some(Duration::from_millis(200))).expect("a read timeout");
    }
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut topics = Vec::new();
    let mut scene_channel = None;
    while scene_channel.is_none() {
        let Some(Message::Text(text)) = next(&mut socket, deadline) else { panic!("no advertise of the scene") };
        let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        if json["op"] != "advertise" {
            continue;
        }
        for channel in json["channels"].as_array().into_iter().flatten() {
            topics.push(channel["topic"].as_str().unwrap_or_default().to_string());
            if channel["topic"] == "/boombox/scene" {
                assert_eq!(channel["schemaName"], "foxglove.SceneUpdate");
                scene_channel = channel["id"].as_u64();
            }
        }
    }
    for topic in ["/boombox/audio", "/boombox/events", "/boombox/features", "/boombox/predicted/pose"] {
        assert!(topics.iter().any(|t| t == topic), "{topic} advertised: {topics:?}");
    }
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": scene_channel}]});
    socket.send(Message::Text(subscribe.to_string().into())).expect("subscribe");
    let scene = loop {
        match next(&mut socket, deadline) {
            // A message: opcode 1, the subscription id (u32), the log time (u64), the payload.
            Some(Message::Binary(data)) if data.first() == Some(&1) => {
                assert_eq!(u32::from_le_bytes(data[1..5].try_into().expect("4 bytes")), 7);
                break SceneUpdate::decode(&data[13..]).expect("a SceneUpdate");
            }
            Some(_) => {}
            None => panic!("no SceneUpdate within a minute"),
        }
    };
    let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
    assert!(ids.contains(&"bin") && ids.contains(&"truth"), "the bin and the true block: {ids:?}");
    if shipped {
        assert!(ids.contains(&"predicted"), "the predicted block: {ids:?}");
    }
    assert!(scene.entities.iter().all(|e| e.frame_id == "boombox" && e.cubes.len() == 1));
    drop(socket);
    let _ = child.kill();
    let _ = child.wait();
    let said = reader.join().expect("stderr read");
    assert!(said.iter().any(|l| l.contains("Foxglove live view on ws://127.0.0.1:")), "{said:?}");
}
