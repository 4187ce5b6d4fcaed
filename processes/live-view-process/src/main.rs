//! `live-view`: the pipeline served live over the Foxglove WebSocket protocol.
//!
//! A subscriber like the recorder, and like it not real time: it polls every topic it shows
//! (with the recorder's deep queues, so publishers never wait for it and are never woken for
//! it), and serves what it saw with Foxglove's official SDK. The SDK brings tokio and its
//! threads; they live in this process only, so that no real-time process links them.
//!
//! Two threads, so that receiving never waits on the server:
//! - the **receive thread** (the main thread) polls the topics every 20 ms divided by the
//!   time scale (at least every 1 ms), feeds the scene model, the health board and the
//!   latency tracker (all pure, in `uwbnav_scene` and this crate's lib), and every 50 ms hands
//!   the latest picture to
//! - the **server thread** over a bounded channel: it encodes (the thin shell `fox`) and logs
//!   on the SDK's channels, whose per-client queues drop the oldest messages of a slow client.
//!   A full hand-over channel drops the message here, counted (`handover_dropped`), and so
//!   are the samples this process missed (`inputs_lost`, seq gaps); the counts are in the
//!   `/health` JSON and logged at exit. The pipeline never waits on a viewer.
//!
//! A viewer that connects late sees the anchors and the goal at once: on each subscription
//! to `/scene` (the SDK's server listener) the static entities are sent again. The field Ṽ
//! is refreshed once a second at most. When told to stop (the launch ended), the server
//! stops listening before the process exits.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, anyhow};
use clap::Parser;
use foxglove::messages::Timestamp;
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, WebSocketServer};
use live_view::field::{self, FieldGrid};
use live_view::fox::{self, Channels, topics};
use live_view::{Drops, HealthBoard, estimate_json, latency_json};
use serde_json::{Value, json};
use uwbnav_node::{HealthReporter, Input, NodeArgs, Sample, exit_code};
use uwbnav_recording::channels::AnySample;
use uwbnav_scene::{Entity, PoseView, SceneModel};
use uwbnav_types::samples::*;

const ROLE: &str = "live-view";
/// Poll period at `--time-scale 1` (divided by the time scale, at least [`MIN_POLL`]).
const POLL_1X: Duration = Duration::from_millis(20);
/// The shortest poll period.
const MIN_POLL: Duration = Duration::from_millis(1);
/// The scene, pose and transform are sent at most this often (20 Hz: smooth to the eye,
/// a few kB each).
const SCENE_PERIOD: Duration = Duration::from_millis(50);
/// The field and the health: once a second.
const SLOW_PERIOD: Duration = Duration::from_secs(1);
/// Depth of the hand-over channel to the server thread.
const HANDOVER: usize = 64;
/// Per-client queue of the SDK, messages (its default is 1024).
const CLIENT_BACKLOG: usize = 256;

/// The live-view process.
#[derive(Debug, Parser)]
#[command(
    name = "live-view",
    version,
    about = "Serve a running pipeline over the Foxglove WebSocket protocol (started by \
             `uwbnav launch --live` / `uwbnav replay --live`). Connect from Foxglove with \
             Open connection → Foxglove WebSocket → ws://HOST:PORT."
)]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
    /// Listen on this address: `ADDR:PORT`, or a port alone for 127.0.0.1.
    #[arg(long, value_name = "ADDR:PORT", value_parser = uwbnav_types::parse_live_address)]
    listen: std::net::SocketAddr,
}

/// What the receive thread hands to the server thread.
enum Out {
    Scene(Vec<Entity>),
    Pose(PoseView),
    Truth(PoseView),
    Field(FieldGrid),
    Json(&'static str, Value),
}

/// Re-sends the static entities when a client subscribes to `/scene`.
struct Listener {
    scene_subscribed: Arc<AtomicBool>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if channel.topic() == topics::SCENE {
            self.scene_subscribed.store(true, Ordering::Release);
        }
    }
}

/// CLOCK_REALTIME now, as a Foxglove timestamp (the live timeline is the wall clock).
fn now() -> Timestamp {
    Timestamp::now()
}

/// The server thread: encode and log until the channel closes.
fn serve(rx: Receiver<Out>, ch: Channels, tag_height: f64) {
    while let Ok(m) = rx.recv() {
        let t = now();
        match m {
            Out::Scene(ents) => ch.scene.log(&fox::scene_update(&ents, t)),
            Out::Pose(p) => {
                ch.pose.log(&fox::pose_in_frame(&p, tag_height, t));
                ch.tf.log(&fox::base_link(&p, tag_height, t));
            }
            Out::Truth(p) => ch.truth.log(&fox::pose_in_frame(&p, tag_height, t)),
            Out::Field(g) => ch.field.log(&fox::grid(&g, t)),
            Out::Json(topic, v) => ch.log_json(topic, &v),
        }
    }
}

/// The receive side's inputs.
struct Inputs {
    range: Input<UwbRange>,
    estimate: Input<PoseEstimate>,
    command: Input<PlannerCommand>,
    truth: Input<GroundTruth>,
    health: Input<Health>,
}

fn take<T: Sample>(
    input: &mut Input<T>,
    batch: &mut Vec<AnySample>,
    f: fn(T) -> AnySample,
) -> Result<()> {
    input.poll(|s| batch.push(f(s)))
}

impl Inputs {
    fn poll(&mut self, batch: &mut Vec<AnySample>) -> Result<()> {
        batch.clear();
        take(&mut self.range, batch, AnySample::Range)?;
        take(&mut self.estimate, batch, AnySample::Estimate)?;
        take(&mut self.command, batch, AnySample::Command)?;
        take(&mut self.truth, batch, AnySample::Truth)?;
        take(&mut self.health, batch, AnySample::Health)?;
        batch.sort_by_key(|s| s.header().publish_mono_ns);
        Ok(())
    }

    /// Samples lost per data topic (gaps in seq; the health topic interleaves publishers).
    fn lost(&self) -> Vec<(String, u64)> {
        [
            &self.range.health,
            &self.estimate.health,
            &self.command.health,
            &self.truth.health,
        ]
        .iter()
        .map(|h| (name_str(&h.name), h.lost))
        .collect()
    }
}

/// The hand-over: try, never wait; a full channel is a counted drop.
struct Handover {
    tx: SyncSender<Out>,
    drops: Drops,
}

impl Handover {
    fn send(&mut self, m: Out) {
        match self.tx.try_send(m) {
            Ok(()) => self.drops.handed_over += 1,
            Err(TrySendError::Full(_)) => self.drops.handover_dropped += 1,
            // the server thread is gone (it panicked): nothing more is shown
            Err(TrySendError::Disconnected(_)) => self.drops.handover_dropped += 1,
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &cli.node)?;
    let mut inputs = Inputs {
        range: ipc.deep_poller(TOPIC_UWB_RANGE)?,
        estimate: ipc.deep_poller(TOPIC_POSE_ESTIMATE)?,
        command: ipc.deep_poller(TOPIC_PLANNER_COMMAND)?,
        truth: ipc.deep_poller(TOPIC_GROUND_TRUTH)?,
        health: ipc.deep_poller(TOPIC_HEALTH)?,
    };
    let mut health = HealthReporter::new(&ipc, ROLE)?;

    // the server first: an address that cannot be listened on is refused before the
    // pipeline starts (the launcher reports this process's error)
    let ctx = Context::new();
    let channels = Channels::new(&ctx, lf.is_simulated())?;
    let scene_subscribed = Arc::new(AtomicBool::new(false));
    let server = WebSocketServer::new()
        .name(format!("uwbnav {} ({})", lf.name, cli.node.domain))
        .bind(cli.listen.ip().to_string(), cli.listen.port())
        .context(&ctx)
        .message_backlog_size(CLIENT_BACKLOG)
        .listener(Arc::new(Listener {
            scene_subscribed: scene_subscribed.clone(),
        }))
        .start_blocking()
        .map_err(|e| anyhow!("cannot listen on {}: {e}", cli.listen))?;
    say(&format!(
        "{ROLE}: serving the Foxglove WebSocket protocol on ws://{}:{} (Foxglove: Open \
         connection → Foxglove WebSocket)",
        cli.listen.ip(),
        server.port()
    ));
    let (tx, rx) = sync_channel::<Out>(HANDOVER);
    let tag_height = lf.robot.tag_height;
    let server_thread = std::thread::Builder::new()
        .name("live-view-server".into())
        .spawn(move || serve(rx, channels, tag_height))
        .context("cannot start the server thread")?;
    let mut out = Handover {
        tx,
        drops: Drops::default(),
    };

    let mut scene = SceneModel::new(&lf, uwbnav_scene::DEFAULT_PATH_LEN);
    let params = apf_planner::PlannerParams::from_config(&lf);
    let mut board = HealthBoard::default();
    let mut batch = Vec::with_capacity(4 * uwbnav_node::RECORDER_BUFFER);
    health.publish(health_state::READY, 0, &[])?;

    let poll = POLL_1X.div_f64(cli.node.time_scale).max(MIN_POLL);
    let (mut last_scene, mut last_slow) = (Instant::now(), Instant::now() - SLOW_PERIOD);
    let (mut new_estimate, mut new_truth) = (None, None);
    let mut stamp = 0i64;
    let result = (|| -> Result<()> {
        loop {
            inputs.poll(&mut batch)?;
            for s in &batch {
                board.observe(s);
                stamp = stamp.max(s.header().stamp_ns);
                match s {
                    AnySample::Range(r) => scene.on_range(r),
                    AnySample::Estimate(e) => {
                        scene.on_estimate(e);
                        new_estimate = Some(*e);
                        // every estimate: the plots of its deviations are per estimate
                        out.send(Out::Json(topics::ESTIMATE, estimate_json(e)));
                    }
                    AnySample::Truth(t) => {
                        scene.on_truth(t);
                        new_truth = Some(*t);
                    }
                    AnySample::Command(c) => {
                        out.send(Out::Json(topics::COMMAND, command_json(c)));
                        if let Some(l) = board.last_latency()
                            && l.command_seq == c.header.seq
                        {
                            out.send(Out::Json(topics::LATENCY, latency_json(l)));
                        }
                    }
                    _ => {}
                }
            }
            if scene_subscribed.swap(false, Ordering::AcqRel) {
                // a viewer subscribed: the anchors and the goal at once
                out.send(Out::Scene(scene.static_entities()));
            }
            if last_scene.elapsed() >= SCENE_PERIOD {
                last_scene = Instant::now();
                // the whole scene every time (static entities included): a viewer that
                // missed a message, or reconnected, is whole again within 50 ms
                out.send(Out::Scene(scene.entities()));
                if let Some(p) = new_estimate.take().and(scene.estimate()) {
                    out.send(Out::Pose(p));
                }
                if let Some(t) = new_truth.take().and(scene.truth()) {
                    out.send(Out::Truth(t));
                }
            }
            if last_slow.elapsed() >= SLOW_PERIOD {
                last_slow = Instant::now();
                if let Some(p) = scene.estimate() {
                    out.send(Out::Field(field::uncertainty_grid(
                        &params,
                        p.x,
                        p.y,
                        field::SIDE,
                        field::CELLS,
                    )));
                }
                out.drops.inputs_lost = inputs.lost().into_iter().collect();
                let j = board.json(&out.drops, server.client_count());
                out.send(Out::Json(topics::HEALTH, j));
                health.cycles += 1;
                health.publish(health_state::RUNNING, stamp, &[])?;
            }
            if !uwbnav_node::sleep(&ipc, poll) {
                return Ok(());
            }
        }
    })();
    // stop listening before anything else: the launch has ended
    let Handover { tx, mut drops } = out;
    drop(tx);
    let _ = server_thread.join();
    server.stop().wait_blocking();
    drops.inputs_lost = inputs.lost().into_iter().collect();
    say(&format!(
        "{ROLE}: stopped serving; handed over {} messages, dropped {} (hand-over full {}, \
         inputs lost {:?})",
        drops.handed_over,
        drops.total(),
        drops.handover_dropped,
        drops.inputs_lost
    ));
    health.finish(stamp, &[]);
    result
}

/// A line for the user on standard error (dropped when standard error is closed: a viewer
/// must not die of a closed pipe).
fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// A planner command as JSON (the raw-message panel of the layout shows it).
fn command_json(c: &PlannerCommand) -> Value {
    json!({
        "stamp_s": c.header.stamp_ns as f64 * 1e-9,
        "seq": c.header.seq,
        "v": c.v,
        "omega": c.omega,
        "alpha": c.alpha,
        "gamma": c.gamma,
        "v_goal": c.v_goal,
        "v_tilde": c.v_tilde,
        "grad": c.grad,
        "step": c.step,
        "status": c.status,
        "hold_reason": c.hold_reason,
        "trigger": c.trigger,
    })
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    exit_code(ROLE, run(cli))
}
