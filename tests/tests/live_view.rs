//! `uwbnav launch --live` as a user sees it: a Foxglove WebSocket client (written here, as
//! the Foxglove app speaks the protocol: subprotocol `foxglove.sdk.v1`, JSON `advertise` and
//! `subscribe`, binary message frames `0x01`, u32 subscription id, u64 timestamp, payload)
//! subscribes to every channel of a simulated run and decodes what it receives with the SDK's
//! own protobuf types; a client that connects late gets the anchors at once; the port is
//! closed once the launch has ended; the recording carries the scene for Foxglove's 3D panel.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::collections::BTreeMap;
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use foxglove::messages::{FrameTransforms, Grid, PoseInFrame, SceneUpdate};
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};
use uwbnav_system_tests::{read_json, scratch, uwbnav};

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

fn listening(port: u16) -> bool {
    TcpStream::connect_timeout(
        &format!("127.0.0.1:{port}").parse().unwrap(),
        Duration::from_millis(200),
    )
    .is_ok()
}

fn connect(port: u16) -> Ws {
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1, foxglove.websocket.v1".parse().unwrap(),
    );
    let (ws, resp) = tungstenite::connect(req).unwrap();
    let proto = resp
        .headers()
        .get("Sec-WebSocket-Protocol")
        .map(|v| v.to_str().unwrap().to_string());
    assert!(
        proto.as_deref().is_some_and(|p| p.starts_with("foxglove.")),
        "{proto:?}"
    );
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
    }
    ws
}

/// What a client saw of one topic.
#[derive(Debug, Default)]
struct Seen {
    schema: String,
    messages: u64,
    decoded: u64,
    /// The first decoded /scene's entity ids, and its anchors' sphere count.
    first_scene: Option<(Vec<String>, usize)>,
    last_json: Option<Value>,
}

/// Decode one payload by its topic with the SDK's message types.
fn decode(topic: &str, encoding: &str, payload: &[u8], seen: &mut Seen) {
    let ok = match (topic, encoding) {
        ("/scene", "protobuf") => {
            let u: SceneUpdate = prost::Message::decode(payload).unwrap();
            if seen.first_scene.is_none() {
                let ids = u.entities.iter().map(|e| e.id.clone()).collect();
                let anchors = u
                    .entities
                    .iter()
                    .find(|e| e.id == "anchors")
                    .map_or(0, |e| e.spheres.len());
                seen.first_scene = Some((ids, anchors));
            }
            assert!(u.entities.iter().all(|e| e.frame_id == "map"));
            true
        }
        ("/pose" | "/truth", "protobuf") => {
            let p: PoseInFrame = prost::Message::decode(payload).unwrap();
            let pos = p.pose.unwrap().position.unwrap();
            assert!(pos.x.is_finite() && pos.y.is_finite());
            true
        }
        ("/tf", "protobuf") => {
            let t: FrameTransforms = prost::Message::decode(payload).unwrap();
            assert_eq!(t.transforms[0].parent_frame_id, "map");
            assert_eq!(t.transforms[0].child_frame_id, "base_link");
            true
        }
        ("/uncertainty_field", "protobuf") => {
            let g: Grid = prost::Message::decode(payload).unwrap();
            assert_eq!(
                g.data.len() as u32,
                g.row_stride * (g.data.len() as u32 / g.row_stride)
            );
            true
        }
        (_, "json") => {
            seen.last_json = Some(serde_json::from_slice(payload).unwrap());
            true
        }
        _ => false,
    };
    seen.decoded += u64::from(ok);
}

/// Read for `secs`, subscribing to every advertised channel whose topic `want` accepts;
/// returns what was seen per topic, and the time from the first subscription to the first
/// /scene message.
fn watch(
    ws: &mut Ws,
    secs: f64,
    want: impl Fn(&str) -> bool,
) -> (BTreeMap<String, Seen>, Option<Duration>) {
    let mut subs: BTreeMap<u32, (String, String)> = BTreeMap::new();
    let mut seen: BTreeMap<String, Seen> = BTreeMap::new();
    let mut next = 1u32;
    let mut subscribed_at = None;
    let mut first_scene = None;
    let end = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < end {
        let m = match ws.read() {
            Ok(m) => m,
            // A read timeout, or a signal: a socket with SO_RCVTIMEO returns EINTR after the
            // process is stopped and resumed even without a handler (signal(7)), and tungstenite
            // keeps a partial frame in its buffer, so reading again is safe.
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                continue;
            }
            Err(e) => panic!("websocket: {e}"),
        };
        match m {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "advertise" {
                    let mut new = Vec::new();
                    for c in v["channels"].as_array().unwrap() {
                        let topic = c["topic"].as_str().unwrap().to_string();
                        if !want(&topic) {
                            continue;
                        }
                        let enc = c["encoding"].as_str().unwrap().to_string();
                        seen.entry(topic.clone()).or_default().schema =
                            c["schemaName"].as_str().unwrap().to_string();
                        subs.insert(next, (topic, enc));
                        new.push(json!({"id": next, "channelId": c["id"]}));
                        next += 1;
                    }
                    let msg = json!({"op": "subscribe", "subscriptions": new});
                    ws.send(Message::Text(msg.to_string().into())).unwrap();
                    subscribed_at.get_or_insert_with(Instant::now);
                }
            }
            Message::Binary(b) => {
                if b.first() != Some(&0x01) || b.len() < 13 {
                    continue;
                }
                let sid = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let Some((topic, enc)) = subs.get(&sid) else {
                    continue;
                };
                let s = seen.entry(topic.clone()).or_default();
                s.messages += 1;
                decode(topic, enc, &b[13..], s);
                if topic == "/scene" && first_scene.is_none() {
                    first_scene = subscribed_at.map(|t: Instant| t.elapsed());
                }
            }
            _ => {}
        }
    }
    (seen, first_scene)
}

fn wait_exit(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("the launch did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_foxglove_client_sees_the_run_live_and_the_port_closes_with_the_launch() {
    let dir = scratch("live");
    let port = free_port();
    let rec = dir.join("r.mcap");
    let summary = dir.join("s.json");
    let mut child = uwbnav()
        .args([
            "launch",
            "--time-scale",
            "2",
            "--domain",
            &format!("live{}", std::process::id()),
            "--live",
            &format!("127.0.0.1:{port}"),
            "--record",
            rec.to_str().unwrap(),
            "--summary-json",
            summary.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !listening(port) {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "nothing listens on {port}"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the launch ended early"
        );
        std::thread::sleep(Duration::from_millis(100));
    }

    // a client from the start: every channel, decoded
    let mut ws = connect(port);
    let (seen, _) = watch(&mut ws, 4.0, |_| true);
    drop(ws);
    for (topic, min) in [
        ("/scene", 20),
        ("/pose", 20),
        ("/truth", 20),
        ("/tf", 20),
        ("/estimate", 10),
        ("/planner/command", 10),
        ("/latency", 10),
        ("/uncertainty_field", 2),
        ("/health", 2),
    ] {
        let s = seen
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {seen:?}"));
        assert!(
            s.decoded >= min && s.decoded == s.messages,
            "{topic}: {s:?}"
        );
    }
    assert_eq!(seen["/scene"].schema, "foxglove.SceneUpdate");
    assert_eq!(seen["/pose"].schema, "foxglove.PoseInFrame");
    assert_eq!(seen["/tf"].schema, "foxglove.FrameTransforms");
    assert_eq!(seen["/uncertainty_field"].schema, "foxglove.Grid");
    let health = seen["/health"].last_json.as_ref().unwrap();
    for k in [
        "deadline_misses",
        "holds",
        "latency_us",
        "processes",
        "live_view",
    ] {
        assert!(health.get(k).is_some(), "{k}: {health}");
    }
    assert!(health["live_view"]["dropped"].is_u64(), "{health}");
    assert!(health["processes"]["obf-estimator"].is_object(), "{health}");

    // a client that connects late: the anchors in the first scene message, at once
    let mut late = connect(port);
    let (seen, first) = watch(&mut late, 1.0, |t| t == "/scene");
    drop(late);
    let (ids, anchors) = seen["/scene"].first_scene.clone().unwrap();
    assert!(ids.contains(&"anchors".to_string()), "{ids:?}");
    assert!(anchors >= 3, "{anchors} anchors");
    let first = first.unwrap();
    assert!(first < Duration::from_millis(500), "{first:?}");

    let status = wait_exit(&mut child, Duration::from_secs(120));
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{status}: {err}");
    assert!(
        !listening(port),
        "the live view still listens after the launch ended"
    );
    assert!(
        err.contains("serving the Foxglove WebSocket protocol"),
        "{err}"
    );
    assert!(err.contains("stopped serving"), "{err}");
    let s = read_json(&summary);
    assert_eq!(s["live"], format!("127.0.0.1:{port}"), "{s}");
    assert!(
        s["processes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p["name"] == "live-view" && p["exit_code"] == 0)
    );

    // the recording: the scene and the pose for Foxglove's 3D panel, decodable
    let r = uwbnav_recording::read_file(&rec).unwrap();
    let schema_of = |topic: &str| {
        r.channels
            .iter()
            .find(|c| c.topic == topic)
            .map(|c| c.schema_name.clone())
    };
    assert_eq!(
        schema_of("/scene").as_deref(),
        Some("foxglove_msgs/msg/SceneUpdate")
    );
    assert_eq!(
        schema_of("/pose").as_deref(),
        Some("foxglove_msgs/msg/PoseInFrame")
    );
    let scene_id = r.channels.iter().position(|c| c.topic == "/scene").unwrap();
    let scenes: Vec<_> = r
        .messages
        .iter()
        .filter(|m| m.channel == scene_id)
        .collect();
    assert!(scenes.len() > 20, "{} scene messages", scenes.len());
    let last: uwbnav_recording::scene::SceneUpdate =
        uwbnav_recording::ros2::decode(&scenes[scenes.len() - 1].data).unwrap();
    let ids: Vec<_> = last.entities.iter().map(|e| e.id.as_str()).collect();
    for id in [
        "anchors",
        "goal",
        "ranges",
        "estimate",
        "truth",
        "path/estimate",
        "path/truth",
    ] {
        assert!(ids.contains(&id), "{id} missing from {ids:?}");
    }
    // log times on the wall clock (within a minute of now), headers on CLOCK_MONOTONIC
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let mut checked = 0;
    for m in &r.messages {
        assert!(
            m.log_time <= now && now - m.log_time < 60_000_000_000,
            "log time {} is not within a minute of now {now}",
            m.log_time
        );
        let c = &r.channels[m.channel];
        if let Some(sample) = uwbnav_recording::channels::decode(c, &m.data).unwrap() {
            let h = sample.header();
            assert_eq!(m.publish_time, h.publish_mono_ns, "{}", c.topic);
            // CLOCK_MONOTONIC counts from boot: far from the epoch's 1.7e18 ns
            assert!(h.publish_mono_ns < m.log_time / 2, "{}", c.topic);
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked}");
    // what reads a recording orders by the headers: the samples come out monotonic
    let all = uwbnav_recording::channels::samples(&r).unwrap();
    assert!(
        all.windows(2)
            .all(|w| w[0].header().publish_mono_ns <= w[1].header().publish_mono_ns)
    );
}

#[test]
fn the_shipped_foxglove_layout_is_valid_json_with_the_panels_it_promises() {
    let path = uwbnav_system_tests::project_root().join("launch/foxglove-layout.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    let panels = v["configById"].as_object().unwrap();
    let find = |prefix: &str| {
        panels
            .iter()
            .filter(|(k, _)| k.starts_with(prefix))
            .map(|(_, c)| c.clone())
            .collect::<Vec<_>>()
    };
    let three_d = &find("3D!")[0];
    assert_eq!(three_d["followTf"], "map");
    assert_eq!(three_d["topics"]["/scene"]["visible"], true);
    let plots = find("Plot!");
    let paths: Vec<String> = plots
        .iter()
        .flat_map(|p| p["paths"].as_array().unwrap().iter())
        .map(|p| p["value"].as_str().unwrap().to_string())
        .collect();
    assert!(
        paths.iter().any(|p| p.contains("std_position")),
        "{paths:?}"
    );
    assert!(paths.iter().any(|p| p.contains("e2e")), "{paths:?}");
    let raw = find("RawMessages!");
    assert!(raw.iter().any(|r| r["topicPath"] == "/planner/command"));
    // every panel the layout tree names is configured
    fn leaves(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) => out.push(s.clone()),
            Value::Object(o) => {
                for k in ["first", "second"] {
                    if let Some(c) = o.get(k) {
                        leaves(c, out);
                    }
                }
            }
            _ => {}
        }
    }
    let mut names = Vec::new();
    leaves(&v["layout"], &mut names);
    assert!(names.len() >= 4);
    for n in names {
        assert!(
            panels.contains_key(&n),
            "{n} is in the layout but not configured"
        );
    }
}

#[test]
fn a_bad_live_address_is_refused_before_anything_starts() {
    for bad in ["nowhere:80", "127.0.0.1:0", "127.0.0.1:99999"] {
        let o = uwbnav()
            .args(["launch", "--live", bad, "--no-record", "--duration", "1"])
            .output()
            .unwrap();
        assert!(!o.status.success(), "{bad}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("bad live address"), "{bad}: {err}");
    }
}

/// A live view that listens beyond the loopback says so (the protocol has no authentication),
/// and one on the loopback says nothing. The exposed launch runs in a private network
/// namespace that holds only the loopback (root, as CI runs), so 0.0.0.0 reaches no network.
#[test]
fn a_live_view_listening_beyond_the_loopback_is_warned_about() {
    let bin = uwbnav_system_tests::binary("uwbnav");
    let run_on = |addr: &str, namespaced: bool| {
        let args = [
            "launch",
            "--live",
            addr,
            "--no-record",
            "--duration",
            "1",
            "--time-scale",
            "10",
            "--domain",
            &format!("lw{}{}", std::process::id(), u8::from(namespaced)),
        ];
        let o = if namespaced {
            std::process::Command::new("unshare")
                .args([
                    "--net",
                    "--fork",
                    "sh",
                    "-c",
                    "ip link set lo up && exec \"$@\"",
                    "sh",
                ])
                .arg(&bin)
                .args(args)
                .current_dir(uwbnav_system_tests::project_root())
                .output()
                .unwrap()
        } else {
            uwbnav().args(args).output().unwrap()
        };
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{addr}: {err}"); // the --duration end
        err
    };
    let err = run_on(&format!("0.0.0.0:{}", free_port()), true);
    assert!(
        err.contains("uwbnav launch: warning: the live view listens on 0.0.0.0:")
            && err.contains("every network this computer is on")
            && err.contains("ssh -L"),
        "{err}"
    );
    let err = run_on(&format!("127.0.0.1:{}", free_port()), false);
    assert!(!err.contains("warning: the live view"), "{err}");
}
