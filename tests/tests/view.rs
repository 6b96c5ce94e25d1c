//! The live view: `sim-feeder hil --view` and `sim-feeder view` serve the node's frames, poses
//! and health over the Foxglove WebSocket protocol; a client here (tungstenite, the
//! `foxglove.sdk.v1` subprotocol) subscribes to every advertised channel and checks what comes.
//! Bad input (a port in use, a prefix without a node) is a clear error and exit code 1.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use foxglove::Decode;
use foxglove::messages::{PoseInFrame, RawImage};
use nav_e2e::{ChildGuard, Prefix, workspace_bin};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

/// Spawns `sim-feeder args` with stderr read line by line into the returned channel.
fn spawn(args: &[&str]) -> (ChildGuard, Receiver<String>) {
    let mut child: Child = Command::new(workspace_bin("sim-feeder"))
        .current_dir(repo())
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (ChildGuard(child), rx)
}

/// Waits for the line that names the server's address; its port.
fn served_port(lines: &Receiver<String>, seen: &mut Vec<String>) -> u16 {
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        let Ok(line) = lines.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        seen.push(line.clone());
        if let Some(rest) = line.split("serving ws://127.0.0.1:").nth(1) {
            let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            return digits.parse().unwrap();
        }
    }
    panic!("no address printed: {seen:?}");
}

/// A Foxglove WebSocket client that subscribes to every channel it is told of.
struct Client {
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    /// Channel id → (topic, encoding, schema name, schema encoding).
    channels: BTreeMap<u64, (String, String, String, String)>,
    /// Topic → message payloads received.
    received: BTreeMap<String, Vec<Vec<u8>>>,
    /// The server closed the connection.
    closed: bool,
}

impl Client {
    fn connect(port: u16) -> Self {
        let mut req = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .unwrap();
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (ws, _) = tungstenite::connect(req).expect("connect to the view");
        if let MaybeTlsStream::Plain(s) = ws.get_ref() {
            s.set_read_timeout(Some(Duration::from_millis(100)))
                .unwrap();
        }
        Self {
            ws,
            channels: BTreeMap::new(),
            received: BTreeMap::new(),
            closed: false,
        }
    }

    /// Reads what has come (up to `for_at_most`), subscribing to new channels; the server
    /// going away (its process ended) ends it too.
    fn pump(&mut self, for_at_most: Duration) {
        let deadline = Instant::now() + for_at_most;
        while Instant::now() < deadline && !self.closed {
            match self.ws.read() {
                Ok(Message::Text(t)) => self.on_text(&t),
                Ok(Message::Binary(b)) => self.on_binary(&b),
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return;
                }
                Err(
                    tungstenite::Error::ConnectionClosed
                    | tungstenite::Error::AlreadyClosed
                    | tungstenite::Error::Protocol(
                        tungstenite::error::ProtocolError::ResetWithoutClosingHandshake,
                    ),
                ) => self.closed = true,
                Err(e) => panic!("websocket: {e}"),
            }
        }
    }

    fn on_text(&mut self, t: &str) {
        let v: serde_json::Value = serde_json::from_str(t).unwrap();
        if v["op"] != "advertise" {
            return;
        }
        let mut subs = Vec::new();
        for c in v["channels"].as_array().unwrap() {
            let id = c["id"].as_u64().unwrap();
            let s = |k: &str| c[k].as_str().unwrap_or_default().to_owned();
            self.channels.insert(
                id,
                (
                    s("topic"),
                    s("encoding"),
                    s("schemaName"),
                    s("schemaEncoding"),
                ),
            );
            // the subscription id is the channel's
            subs.push(serde_json::json!({"id": id, "channelId": id}));
        }
        let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
        self.ws.send(Message::text(msg.to_string())).unwrap();
    }

    fn on_binary(&mut self, b: &[u8]) {
        if b.first() != Some(&0x01) || b.len() < 13 {
            return;
        }
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as u64;
        let topic = self.channels[&sub].0.clone();
        self.received
            .entry(topic)
            .or_default()
            .push(b[13..].to_vec());
    }

    fn got(&self, topic: &str) -> usize {
        self.received.get(topic).map_or(0, Vec::len)
    }
}

/// What every view advertises: topic → (encoding, schema name, schema encoding).
fn check_channels(c: &Client) {
    let by_topic: BTreeMap<&str, (&str, &str, &str)> = c
        .channels
        .values()
        .map(|(t, e, n, se)| (t.as_str(), (e.as_str(), n.as_str(), se.as_str())))
        .collect();
    let pb = |n| ("protobuf", n, "protobuf");
    let expected = [
        ("/camera/rgb", pb("foxglove.RawImage")),
        ("/camera/depth", pb("foxglove.RawImage")),
        ("/camera/rgb/calibration", pb("foxglove.CameraCalibration")),
        (
            "/camera/depth/calibration",
            pb("foxglove.CameraCalibration"),
        ),
        ("/truth/pose", pb("foxglove.PoseInFrame")),
        ("/nav/pose", pb("foxglove.PoseInFrame")),
        ("/nav/status", ("json", "nav.PoseStatus", "jsonschema")),
        ("/nav/health", ("json", "nav.NodeHealth", "jsonschema")),
        ("/tf", pb("foxglove.FrameTransform")),
        ("/scene/target", pb("foxglove.SceneUpdate")),
    ];
    for (topic, want) in expected {
        assert_eq!(by_topic.get(topic), Some(&want), "{topic}: {by_topic:?}");
    }
}

/// Checks the messages of a run seen through the view.
fn check_messages(c: &Client) {
    assert!(c.got("/nav/pose") >= 1, "no pose: {:?}", c.received.keys());
    assert!(
        c.got("/camera/rgb") >= 1,
        "no image: {:?}",
        c.received.keys()
    );
    assert!(c.got("/nav/status") >= 1);
    assert!(c.got("/tf") >= 1);
    let p = PoseInFrame::decode(&c.received["/nav/pose"][0][..]).unwrap();
    assert_eq!(p.frame_id, "camera");
    assert!(p.pose.unwrap().position.unwrap().z > 1.0);
    let im = RawImage::decode(&c.received["/camera/rgb"][0][..]).unwrap();
    assert_eq!((im.encoding.as_str(), im.width), ("rgb8", 405));
    assert_eq!(im.data.len(), (im.step * im.height) as usize);
    for s in &c.received["/nav/status"] {
        let v: serde_json::Value = serde_json::from_slice(s).expect("status is JSON");
        assert!(
            v["seq"].is_u64() && v["reject_reason"]["name"].is_string(),
            "{v}"
        );
    }
}

/// Waits for the child to exit; its status.
fn wait_exit(child: &mut ChildGuard, within: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(st) = child.0.try_wait().unwrap() {
            return st;
        }
        assert!(Instant::now() < deadline, "did not exit within {within:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn drain(lines: &Receiver<String>, seen: &mut Vec<String>) {
    while let Ok(l) = lines.recv_timeout(Duration::from_millis(200)) {
        seen.push(l);
    }
}

#[test]
fn hil_view_serves_the_runs_poses_and_images_to_a_websocket_client() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let out_s = out.to_string_lossy().to_string();
    let (mut hil, lines) = spawn(&[
        "--quiet",
        "hil",
        "--out",
        &out_s,
        "--scenario",
        "approach",
        "--seed",
        "41",
        "--frames",
        "20",
        "--min-valid-poses",
        "0",
        "--view",
        "--view-port",
        "0",
        // the replay waits for this client's subscriptions
        "--view-wait-s",
        "60",
        "--view-rate-hz",
        "1000",
    ]);
    let mut seen = Vec::new();
    let port = served_port(&lines, &mut seen);
    let mut c = Client::connect(port);
    let deadline = Instant::now() + Duration::from_secs(120);
    while hil.0.try_wait().unwrap().is_none() && Instant::now() < deadline {
        c.pump(Duration::from_millis(200));
    }
    c.pump(Duration::from_millis(300));
    let st = wait_exit(&mut hil, Duration::from_secs(10));
    drain(&lines, &mut seen);
    assert!(st.success(), "hil failed: {seen:?}");
    check_channels(&c);
    check_messages(&c);
    // every frame went out (1000 Hz allows it), and the view said what it did
    assert_eq!(c.got("/nav/status"), 20, "{seen:?}");
    let stats = seen
        .iter()
        .find(|l| l.contains("hil: view: 20 frames received"))
        .unwrap_or_else(|| panic!("{seen:?}"));
    assert!(stats.contains("dropped"), "{stats}");
    assert!(out.join("run.mcap").is_file());
}

#[test]
fn view_follows_a_node_on_its_prefix_and_stops_cleanly_on_sigint() {
    let prefix = Prefix::new("view_live");
    let (mut view, lines) = spawn(&[
        "view",
        "--port",
        "0",
        "--iox-prefix",
        prefix.as_str(),
        "--wait-s",
        "60",
    ]);
    let mut seen = Vec::new();
    let port = served_port(&lines, &mut seen);
    let mut c = Client::connect(port);
    c.pump(Duration::from_millis(300));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut hil = Command::new(workspace_bin("sim-feeder"))
        .current_dir(repo())
        .args(["--quiet", "hil", "--out"])
        .arg(&out)
        .args(["--scenario", "approach", "--seed", "41", "--frames", "40"])
        .args(["--min-valid-poses", "0", "--iox-prefix", prefix.as_str()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while hil.try_wait().unwrap().is_none() && Instant::now() < deadline {
        c.pump(Duration::from_millis(200));
    }
    assert!(hil.wait().unwrap().success(), "the hil run failed");
    c.pump(Duration::from_millis(500));
    check_channels(&c);
    check_messages(&c);
    // SIGINT: the view ends, with its counts
    #[allow(unsafe_code)]
    // SAFETY: kill(2) on our own child's pid
    unsafe {
        libc::kill(view.0.id() as i32, libc::SIGINT)
    };
    let st = wait_exit(&mut view, Duration::from_secs(10));
    drain(&lines, &mut seen);
    assert!(st.success(), "{st}: {seen:?}");
    let stopped = seen
        .iter()
        .find(|l| l.starts_with("view: stopped;"))
        .unwrap_or_else(|| panic!("{seen:?}"));
    assert!(stopped.contains("dropped"), "{stopped}");
}

#[test]
fn view_on_a_port_in_use_names_the_address_and_exits_1() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let prefix = Prefix::new("view_port");
    let o = Command::new(workspace_bin("sim-feeder"))
        .args(["view", "--port", &port, "--iox-prefix", prefix.as_str()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("127.0.0.1:{port}")) && err.contains("in use"),
        "{err}"
    );
}

#[test]
fn view_on_a_prefix_without_a_node_names_the_prefix_and_exits_1() {
    let prefix = Prefix::new("view_no_node");
    let start = Instant::now();
    let o = Command::new(workspace_bin("sim-feeder"))
        .args(["view", "--port", "0", "--wait-s", "0.5"])
        .args(["--iox-prefix", prefix.as_str()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no nav-node") && err.contains(prefix.as_str()),
        "{err}"
    );
    assert!(start.elapsed() < Duration::from_secs(20));
}

#[test]
fn view_on_a_prefix_whose_services_have_no_node_says_so_and_exits_1() {
    // the services exist (opened here, as a feeder or a dead node would leave them), but
    // nothing publishes health
    let prefix = Prefix::new("view_no_publisher");
    let node = nav_ipc::IpcConfig::with_prefix(prefix.as_str())
        .node("view-test")
        .unwrap();
    let _services = (
        nav_ipc::frames(&node).unwrap(),
        nav_ipc::pose(&node).unwrap(),
        nav_ipc::health(&node).unwrap(),
    );
    let o = Command::new(workspace_bin("sim-feeder"))
        .args(["view", "--port", "0", "--wait-s", "0.5"])
        .args(["--iox-prefix", prefix.as_str()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no nav-node")
            && err.contains(prefix.as_str())
            && err.contains("publisher on nav/health"),
        "{err}"
    );
}
