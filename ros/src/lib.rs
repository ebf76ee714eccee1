//! The ROS 2 node shell the three node binaries share: node start-up with the domain id,
//! the typed topic table ([`topics`]), subscription forwarding into channels, publishing with
//! back-pressure, signals and exit codes. Message types live in `formation_msgs`, which knows
//! nothing of DDS; the node logic lives in the node libraries, which know nothing of this crate.
//!
//! # Names
//! Nodes `/formation/world`, `/formation/certifier`, `/formation/agent_I` (I 1-based).
//! Topics `/formation/agent_I/state`, `/formation/agent_I/cmd`, `/formation/agent_I/neighbors`,
//! `/formation/certificate`, `/formation/status`, `/formation/graph`, `/formation/markers`,
//! `/clock`.
//!
//! # QoS per topic (all keep-last 1 on the writer, see [`qos`])
//! | topic | reliability | durability | why |
//! |---|---|---|---|
//! | `agent_I/state` | reliable | transient-local | lockstep must not lose a step; a subscription created when a link appears gets the latest state at once |
//! | `agent_I/neighbors` | reliable | transient-local | as above; the agent may start after the world |
//! | `agent_I/cmd` | reliable | transient-local | the world's reader may match after the agent's first command |
//! | `certificate` | reliable | transient-local | published once; late joiners must get it |
//! | `status` | reliable | transient-local | published on every change; the final status (finished/aborted/refused) reaches everyone, late joiners too |
//! | `graph` | reliable | transient-local | edges and metrics every `--graph-every` steps, for tools |
//! | `markers` | reliable (never waits) | transient-local | RViz2 and Foxglove subscribe reliable by default (a best-effort writer would not match them); a late viewer gets the latest array; a full send window drops the array instead of slowing the run |
//! | `/clock` | best-effort | volatile | the ROS convention for sim time (rclcpp `ClockQoS`) |
//! | `/tf` | reliable (never waits), keep-last 100 | volatile | tf2's `DynamicBroadcasterQoS`; world -> agent_I every `--markers-every` steps |
//! | `/tf_static` | reliable (never waits) | transient-local | tf2's `StaticBroadcasterQoS`: map -> world, once |
//! | `/rosout` | reliable | transient-local | ros2-client's own (keep-last 1, a 10 s lifespan); read by the recorder |

use std::sync::{Arc, Mutex};
use std::time::Duration;

use formation_msgs::RosMessage;

pub mod bad_input;
pub mod cli;
pub mod log;
pub mod matching;
pub mod params;
pub mod ros_args;
pub mod sched;
pub mod security;
pub mod wire;
use futures::StreamExt;
pub use log::DEFAULT_LOG_FILTER;
use matching::MatchedReaders;
use ros2_client::dds::rustdds::StatusEvented;
use ros2_client::{
    Context, MessageInfo, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    Subscription,
};
use serde::de::DeserializeOwned;
use serde::Serialize;

pub use topics::Topic;

/// The namespace of every node and topic of the system.
pub use formation_msgs::topic_names::{agent_namespace, NAMESPACE};

/// The system's one exit-status table (`formation_core::exit`).
pub use formation_core::Exit;

/// Node name of agent `id` (1-based).
pub fn agent_node_name(id: usize) -> String {
    format!("agent_{id}")
}

/// QoS profiles of the topics (table in the module docs).
pub mod qos {
    use std::time::Duration;

    use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};

    /// History of the world's command readers (see `topics::control_input`).
    pub const COMMAND_READER_DEPTH: usize = 64;

    /// Reliable, transient-local, keep-last `depth`; a full send window waits up to 1 s.
    pub fn latched(depth: usize) -> QosProfile {
        QosProfile::publisher_default()
            .reliability(Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_secs(1)),
            })
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth })
    }

    /// Reliable, transient-local, keep-last 1, and a full send window fails at once: the live
    /// view (`/formation/markers`) matches RViz2's default reliable subscription, a late
    /// viewer gets the latest array, and a slow one never holds the world back.
    pub fn markers() -> QosProfile {
        latched(1).reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
    }

    /// `/tf`: reliable, volatile, keep-last 100 (tf2_ros's `DynamicBroadcasterQoS`), and a
    /// full send window fails at once (a slow viewer never holds the world back).
    pub fn tf() -> QosProfile {
        markers()
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 100 })
    }

    /// Best-effort, volatile, keep-last 1 (the ROS clock convention).
    pub fn clock() -> QosProfile {
        QosProfile::subscription_default()
    }

    /// Agent state, neighbour set, command, certificate and graph all use `latched(1)`.
    pub fn state() -> QosProfile {
        latched(1)
    }

    /// How many edge events `/formation/edge_events` keeps for a reader that falls behind
    /// (or joins late): Example 3 has a few hundred in a whole run.
    pub const EDGE_EVENT_DEPTH: usize = 256;

    /// `/formation/edge_events`: a stream, not a state (every event matters to the margin
    /// monitor): reliable, transient-local, keep-last [`EDGE_EVENT_DEPTH`], and a full send
    /// window fails at once (a slow monitor never holds the world back).
    pub fn edge_events() -> QosProfile {
        markers().history(History::KeepLast {
            depth: EDGE_EVENT_DEPTH,
        })
    }
}

/// Sets `ROS_DISTRO=jazzy` when it is unset (ros2-client warns otherwise).
pub fn ensure_ros_distro() {
    if std::env::var_os("ROS_DISTRO").is_none() {
        // Called first thing in main, before any thread exists.
        std::env::set_var("ROS_DISTRO", "jazzy");
    }
}

/// What every node process does first: `ROS_DISTRO` (see [`ensure_ros_distro`]) and logging
/// to stderr and `/rosout` ([`log`]; `RUST_LOG` sets the filter).
pub fn init_node_process() {
    die_with_parent();
    ensure_ros_distro();
    log::init();
}

/// Asks the kernel to send this process SIGTERM when its parent (the supervisor that
/// started it, `launch.sh`) dies, whatever kills it (PR_SET_PDEATHSIG): a supervisor
/// SIGKILLed or OOM-killed leaves no node behind, and each node still ends as on any
/// SIGTERM (its files whole, exit 143). A parent that died before the call is noticed by the
/// change of parent, and the process ends at once.
fn die_with_parent() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: getppid and prctl(PR_SET_PDEATHSIG, signal) read and set one attribute of
        // this process; no memory is passed.
        let (before, set, after) = unsafe {
            let before = libc::getppid();
            let set = libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            (before, set, libc::getppid())
        };
        if set != 0 {
            eprintln!("warning: PR_SET_PDEATHSIG failed: this node may outlive its supervisor");
        } else if after != before {
            eprintln!("the supervisor (pid {before}) is gone: exiting");
            std::process::exit(i32::from(Exit::Sigterm.code()));
        }
    }
}

/// Which remote participants a node's participant discovers. Each node's participant
/// announces the node's name (`/formation/agent_3`, RustDDS patch 12); SPDP data of an
/// ignored participant is dropped on arrival, so no endpoints are matched and no SEDP (nor
/// DDS Security handshake) passes between the two.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Peers {
    /// Every participant of the domain.
    All,
    /// All but the agents of a namespace (`/formation/agent_J` for `NAMESPACE`): what the
    /// certifier uses. It reads only the world's topics, and the agents take its certificate
    /// from the world's relay, so matching it with each agent would be N pairs of discovery
    /// (and, under `--secure`, N PKI-DH handshakes with their key exchange) for nothing.
    NotAgentsIn(&'static str),
    /// All but the agents of a namespace and its certifier (`NAMESPACE/certifier`): what an
    /// agent uses. An agent reads only what the world writes (every agent's state, and the
    /// certificate the world accepted, relayed), so matching the agents with each other is
    /// N (N - 1) / 2 pairs of discovery for nothing (Example 3's start-up), and matching the
    /// certifier N more.
    NotAgentsNorCertifierIn(&'static str),
}

impl Peers {
    /// The same filter for a node whose namespace `--ros-args` moved to `namespace`.
    fn in_namespace(self, namespace: &str) -> Peers {
        // One small string for the process's one node.
        let moved = || -> &'static str { Box::leak(namespace.to_string().into_boxed_str()) };
        match self {
            Peers::NotAgentsIn(ns) if ns != namespace => Peers::NotAgentsIn(moved()),
            Peers::NotAgentsNorCertifierIn(ns) if ns != namespace => {
                Peers::NotAgentsNorCertifierIn(moved())
            }
            other => other,
        }
    }

    /// Whether a remote participant announcing `name` is ignored. (Ignoring only ever stops
    /// a match: a participant that claims an agent's name to be ignored harms itself.)
    pub fn ignores(self, name: &str) -> bool {
        match self {
            Peers::All => false,
            Peers::NotAgentsIn(namespace) => is_agent_in(namespace, name),
            Peers::NotAgentsNorCertifierIn(namespace) => {
                is_agent_in(namespace, name) || name.strip_prefix(namespace) == Some("/certifier")
            }
        }
    }
}

/// Whether `name` is an agent node's of `namespace` (`NAMESPACE/agent_J`).
fn is_agent_in(namespace: &str, name: &str) -> bool {
    name.strip_prefix(namespace)
        .and_then(|rest| rest.strip_prefix("/agent_"))
        .is_some_and(|id| !id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()))
}

/// A started ROS 2 node: the context and the node, with its discovery task (the readers its
/// writers matched, [`matching`]) running on tokio. No ros2-client `Spinner` runs: it would
/// subscribe `/clock` with the wrong type ([`matching`] says why).
pub struct RosNode {
    pub node: Node,
    matched: Arc<Mutex<MatchedReaders>>,
    discovery: tokio::task::JoinHandle<()>,
    /// The parameter services' task, when they were asked for ([`params`]).
    parameters: Option<tokio::task::JoinHandle<()>>,
    // Dropped last: the participant announces its departure.
    _context: Context,
}

/// Starting or using ROS 2 failed.
#[derive(Debug)]
pub struct RosError(pub String);

impl std::fmt::Display for RosError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RosError {}

fn ros_err(what: &str, e: impl std::fmt::Debug) -> RosError {
    RosError(format!("{what}: {e:?}"))
}

impl RosNode {
    /// Creates node `namespace/name` and spawns its discovery task on the current tokio `LocalSet`
    /// (ros2-client's streams are not `Send`: every binary runs a current-thread runtime
    /// inside a `LocalSet`, see [`run_local`]).
    pub fn start(namespace: &str, name: &str) -> Result<RosNode, RosError> {
        RosNode::start_secured(namespace, name, &security::Security::Off)
    }

    /// Every node logs to `/rosout` and offers no parameter services: the nodes declare no
    /// parameters (the scenario file is their configuration), and the six `rcl_interfaces`
    /// services of each node are twelve DDS endpoints that every other participant of the
    /// domain discovers. Without them Example 3's 52 participants announce about half the
    /// endpoints at start-up (issue 11; the README's speed section has the figures).
    fn node_options() -> NodeOptions {
        NodeOptions::new()
            .enable_rosout(true)
            .start_parameter_services(false)
    }

    /// [`RosNode::start`] with DDS Security: with an enclave, the participant authenticates
    /// with its certificate and obeys its governance and permissions (the enclave was
    /// checked by [`security::resolve`] before this, so a refusal here is RustDDS's own).
    pub fn start_secured(
        namespace: &str,
        name: &str,
        security: &security::Security,
    ) -> Result<RosNode, RosError> {
        RosNode::start_with(namespace, name, security, Peers::All)
    }

    /// [`RosNode::start_secured`], discovering the remote participants `peers` lets through.
    /// The participant announces the node's fully qualified name (RustDDS patch 12).
    pub fn start_with(
        namespace: &str,
        name: &str,
        security: &security::Security,
        peers: Peers,
    ) -> Result<RosNode, RosError> {
        let domain = domain_id()?;
        // `--ros-args -r __ns:=... -r __node:=...` ([`ros_args`]); the agents a namespace's
        // agents ignore are those of the namespace they are in.
        let ros = ros_args::current();
        let namespace = ros.namespace_or(namespace).to_string();
        let name = ros.node_name_or(name).to_string();
        let peers = peers.in_namespace(&namespace);
        let node_name = NodeName::new(&namespace, &name).map_err(|e| ros_err("node name", e))?;
        let participant = security::participant_builder(domain, security)
            .name(node_name.fully_qualified_name())
            .participant_lease(participant_lease(security), PARTICIPANT_ANNOUNCEMENT)
            .nack_response_delay(NACK_RESPONSE_DELAY)
            .repair_heartbeat(REPAIR_HEARTBEAT_FIRST, REPAIR_HEARTBEAT_MAX, LOSS_MEMORY)
            .coalesce_datagrams(COALESCED_PASSES, DATAGRAM_LIMIT)
            .sedp_sample_retention(SEDP_SAMPLE_RETENTION)
            .ignore_participants_named(move |remote| peers.ignores(remote))
            .build()
            .map_err(|e| ros_err("DDS participant", e))?;
        let context = Context::from_domain_participant(participant)
            .map_err(|e| ros_err("ROS 2 context", e))?;
        let node = context
            .new_node(node_name, Self::node_options())
            .map_err(|e| ros_err("ROS 2 node", e))?;
        log::attach(&node);
        let matched = Arc::new(Mutex::new(MatchedReaders::default()));
        let discovery = track_matches(&context, Arc::clone(&matched));
        Ok(RosNode {
            node,
            matched,
            discovery,
            parameters: None,
            _context: context,
        })
    }

    /// How many remote readers `publisher` has matched and not lost (ros2-client's
    /// `Publisher::get_subscription_count` needs its spinner).
    pub fn subscription_count<M: Serialize>(&self, publisher: &Publisher<M>) -> usize {
        self.matched
            .lock()
            .map_or(0, |table| table.count(publisher.guid()))
    }

    fn dds_topic<M: RosMessage>(
        &self,
        topic: &Topic<M>,
    ) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
        let resolved = topic.resolved_name();
        let (namespace, base) = match resolved.rsplit_once('/') {
            Some(("", base)) => ("/", base),
            Some((namespace, base)) => (namespace, base),
            None => ("/", resolved.as_str()),
        };
        let name = Name::new(namespace, base).map_err(|e| ros_err("topic name", e))?;
        self.node
            .create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), &topic.qos)
            .map_err(|e| ros_err(&format!("topic {topic}"), e))
    }

    /// A publisher on `topic` (its message type, name and QoS come from the topic table).
    pub fn publisher<M: RosMessage + Serialize>(
        &mut self,
        topic: &Topic<M>,
    ) -> Result<Publisher<M>, RosError> {
        let dds_topic = self.dds_topic(topic)?;
        self.node
            .create_publisher(&dds_topic, Some(topic.qos.clone()))
            .map_err(|e| ros_err(&format!("publisher {topic}"), e))
    }

    /// A subscription to `topic`.
    pub fn subscription<M: RosMessage + 'static>(
        &mut self,
        topic: &Topic<M>,
    ) -> Result<Subscription<M>, RosError> {
        let dds_topic = self.dds_topic(topic)?;
        self.node
            .create_subscription(
                &dds_topic,
                Some(topic.reader_qos.as_ref().unwrap_or(&topic.qos).clone()),
            )
            .map_err(|e| ros_err(&format!("subscription {topic}"), e))
    }

    /// Serves the node's parameters read-only ([`params`]: `--parameter-services`).
    pub fn serve_parameters(&mut self) -> Result<(), RosError> {
        if self.parameters.is_none() {
            self.parameters = Some(params::serve(&mut self.node)?);
        }
        Ok(())
    }

    /// Stops the discovery task, drops the node, then the context, in that order, so that
    /// RustDDS can announce the departure cleanly.
    pub async fn shutdown(self) {
        let RosNode {
            node,
            discovery,
            parameters,
            _context,
            ..
        } = self;
        log::detach();
        discovery.abort();
        let _ = discovery.await;
        if let Some(task) = parameters {
            task.abort();
            let _ = task.await;
        }
        drop(node);
        drop(_context);
    }
}

/// Spawns the task that keeps `table` up to date from the participant's discovery events
/// (it ends when aborted, or when the participant's event stream ends).
fn track_matches(
    context: &Context,
    table: Arc<Mutex<MatchedReaders>>,
) -> tokio::task::JoinHandle<()> {
    let listener = context.domain_participant().status_listener();
    tokio::task::spawn_local(async move {
        let events = listener.as_async_status_stream();
        futures::pin_mut!(events);
        while let Some(event) = events.next().await {
            if let Ok(mut table) = table.lock() {
                table.apply(&event);
            }
        }
    })
}

/// The DDS domain: `ROS_DOMAIN_ID` (0 to 232) when set, else 0.
pub fn domain_id() -> Result<u16, RosError> {
    parse_domain_id(std::env::var("ROS_DOMAIN_ID").ok().as_deref())
}

/// The domain of a `ROS_DOMAIN_ID` value (unset or blank: 0).
fn parse_domain_id(value: Option<&str>) -> Result<u16, RosError> {
    match value.map(str::trim) {
        None | Some("") => Ok(0),
        Some(v) => match v.parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(RosError(format!(
                "ROS_DOMAIN_ID: expected an integer from 0 to 232, got '{v}'"
            ))),
        },
    }
}

/// Stops the forwarding tasks and waits until their subscriptions are dropped.
pub async fn stop_tasks(tasks: impl IntoIterator<Item = tokio::task::JoinHandle<()>>) {
    for t in tasks {
        t.abort();
        let _ = t.await;
    }
}

/// Moves every sample of `sub` into `tx` (wrapped by `wrap`) until the receiver closes or
/// the returned task is aborted (which drops the subscription: the DDS reader goes away).
/// Deserialisation errors are logged and skipped: a malformed sample never panics.
pub fn forward<M, T, F>(
    sub: Subscription<M>,
    tx: tokio::sync::mpsc::UnboundedSender<T>,
    wrap: F,
) -> tokio::task::JoinHandle<()>
where
    M: DeserializeOwned + 'static,
    T: 'static,
    F: Fn(M) -> T + 'static,
{
    forward_with_info(sub, tx, move |m, _info| wrap(m))
}

/// [`forward`], handing `wrap` the sample's [`MessageInfo`] too (its source timestamp).
pub fn forward_with_info<M, T, F>(
    sub: Subscription<M>,
    tx: tokio::sync::mpsc::UnboundedSender<T>,
    wrap: F,
) -> tokio::task::JoinHandle<()>
where
    M: DeserializeOwned + 'static,
    T: 'static,
    F: Fn(M, &MessageInfo) -> T + 'static,
{
    tokio::task::spawn_local(async move {
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        while let Some(item) = stream.next().await {
            match item {
                Ok((msg, info)) => {
                    if tx.send(wrap(msg, &info)).is_err() {
                        break;
                    }
                }
                Err(e) => tracing::warn!("dropped an undecodable sample: {e:?}"),
            }
        }
    })
}

/// Set to the exit code of the first SIGINT/SIGTERM (0 while none arrived).
static STOP_REQUESTED: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

/// The exit status of a SIGINT/SIGTERM received so far, if any.
pub fn stop_requested() -> Option<Exit> {
    match STOP_REQUESTED.load(std::sync::atomic::Ordering::SeqCst) {
        0 => None,
        c => Exit::from_code(i32::from(c)),
    }
}

/// Resolves on the first SIGINT or SIGTERM with the matching exit status ([`Exit::Sigint`],
/// [`Exit::Sigterm`]) and records it ([`stop_requested`]). A second signal exits the process
/// at once with that code (the escape hatch if a clean shutdown is stuck).
pub async fn shutdown_signal() -> Exit {
    use tokio::signal::unix::{signal, SignalKind};
    let (Ok(mut int), Ok(mut term)) = (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    ) else {
        // Without signal handlers the default action (terminate) still applies.
        futures::future::pending::<()>().await;
        return Exit::Failure;
    };
    let first = tokio::select! {
        _ = int.recv() => Exit::Sigint,
        _ = term.recv() => Exit::Sigterm,
    };
    STOP_REQUESTED.store(first.code(), std::sync::atomic::Ordering::SeqCst);
    tokio::task::spawn_local(async move {
        let second = tokio::select! {
            _ = int.recv() => Exit::Sigint,
            _ = term.recv() => Exit::Sigterm,
        };
        eprintln!("second signal: exiting now");
        std::process::exit(i32::from(second.code()));
    });
    first
}

/// Publishes `msg`. A reliable writer whose send window is full waits (up to 1 s per
/// attempt, see [`qos::latched`]); this retries for up to `PUBLISH_PATIENCE` in all, and
/// gives up early when a stop signal arrived.
pub async fn publish<M: Serialize + Clone + std::fmt::Debug>(
    p: &Publisher<M>,
    msg: M,
) -> Result<(), RosError> {
    let until = std::time::Instant::now() + PUBLISH_PATIENCE;
    loop {
        match p.async_publish(msg.clone()).await {
            Ok(()) => return Ok(()),
            Err(e) => {
                if let Some(code) = stop_requested() {
                    return Err(RosError(format!(
                        "publish abandoned: stop signal (exit {})",
                        code.code()
                    )));
                }
                if std::time::Instant::now() >= until {
                    return Err(RosError(format!(
                        "publish failed for {} s: {e:?}",
                        PUBLISH_PATIENCE.as_secs()
                    )));
                }
                tokio::time::sleep(PUBLISH_RETRY).await;
            }
        }
    }
}

/// The lease every node's participant announces (RustDDS patch 16): a participant that
/// crashed is dropped by the others, with its readers and writers, this long after its last
/// announcement (plus at most one announcement period), instead of RustDDS's 50 s. Until
/// then its readers are still matched, which costs a reliable writer nothing (keep-last
/// writers never wait for them, patch 15) but repair traffic.
pub const PARTICIPANT_LEASE: Duration = Duration::from_secs(3);

/// The lease of a participant with DDS Security (RustDDS's default is 50 s). A secured peer
/// that lets a lease expire does not recover: the participant is authenticated again on its
/// next announcement, but the other side keeps the handshake it finished and never answers,
/// so the two exchange nothing from then on (RustDDS 0.15.1). A secured start-up keeps the
/// machine busy for seconds (Example 3: 101 handshakes on 2 cores, every process starved at
/// once), longer than [`PARTICIPANT_LEASE`]: 3 s leases expired in every such launch.
pub const SECURE_PARTICIPANT_LEASE: Duration = Duration::from_secs(30);

/// The lease this node's participant announces: [`SECURE_PARTICIPANT_LEASE`] with an enclave.
pub fn participant_lease(security: &security::Security) -> Duration {
    match security {
        security::Security::Off => PARTICIPANT_LEASE,
        security::Security::Enclave(_) => SECURE_PARTICIPANT_LEASE,
    }
}

/// How often every node's participant announces itself (SPDP): three announcements per
/// lease, so that two lost ones do not end it.
pub const PARTICIPANT_ANNOUNCEMENT: Duration = Duration::from_secs(1);

/// How long a reliable writer waits after a NACK before it repairs (RustDDS patches 4 and
/// 21; RustDDS's default is 5 ms): none. A reliable reader holds back every later sample until
/// the missing one arrives, and lockstep waits for it; the repair round that serves several
/// NACKs at once saves nothing when each step carries one small sample per topic.
pub const NACK_RESPONSE_DELAY: Duration = Duration::ZERO;

/// The first repair heartbeat after a reliable write (RustDDS patches 4, 9 and 21; RustDDS
/// sends none and a DATA lost on the wire waits for the periodic heartbeat, up to 1 s): 1 ms,
/// a few round trips on a LAN. Lockstep Example 2 under 5% loss ran at 3 steps/s without it
/// and about 200 with it.
pub const REPAIR_HEARTBEAT_FIRST: Duration = Duration::from_millis(1);

/// The longest delay the repair heartbeats reach, doubling while a reader stays behind, and
/// the cap of the first one when it follows the measured acknowledgement latency.
pub const REPAIR_HEARTBEAT_MAX: Duration = Duration::from_millis(100);

/// How long a NACK keeps the first repair heartbeat at [`REPAIR_HEARTBEAT_FIRST`] instead of
/// the acknowledgement latency (RustDDS patch 9): on a lossy link the next loss is likely,
/// while on a loaded lossless one a 1 ms heartbeat only races the acknowledgement (Example 3
/// sent 238 heartbeat-only datagrams per step before).
pub const LOSS_MEMORY: Duration = Duration::from_millis(200);

/// How many busy event-loop passes a datagram waits for other messages to the same
/// destination to join it (RustDDS patches 5 and 21; RustDDS sends each message at once):
/// Example 2 lockstep sent 37.5 datagrams a step instead of 153, and ran 642 steps/s instead
/// of 474.
pub const COALESCED_PASSES: u32 = 4;

/// The largest datagram coalescing makes: a 1500-byte Ethernet MTU less the IPv4 and UDP
/// headers, so no joined datagram is fragmented on a LAN.
pub const DATAGRAM_LIMIT: usize = 1472;

/// How long the SEDP readers' caches keep discovery samples beyond their History depth
/// (RustDDS patches 20 and 21; RustDDS keeps up to 4096 a topic): Discovery reads each within
/// milliseconds, and a participant stopped for longer has lost every lease (3 s) by then.
/// Without it every process grew with every endpoint that ever appeared (about 2 MB of the
/// certifier's 7.8 MB heap after 158 restarts).
pub const SEDP_SAMPLE_RETENTION: Duration = Duration::from_secs(60);

/// How long [`publish`] keeps trying.
pub const PUBLISH_PATIENCE: Duration = Duration::from_secs(10);

/// The pause between two of [`publish`]'s attempts (each already waited for the window).
const PUBLISH_RETRY: Duration = Duration::from_millis(10);

/// The topic table: every topic of the system declared once, with its message type (the
/// ROS type name is the message type's own, [`RosMessage`]) and QoS, so that a publisher can
/// never be paired with the wrong type name or QoS.
pub mod topics {
    use std::fmt;
    use std::marker::PhantomData;

    use formation_msgs::rcl_interfaces::Log;
    use formation_msgs::rosgraph_msgs::Clock;
    use formation_msgs::tf2_msgs::TFMessage;
    use formation_msgs::topic_names as names;
    use formation_msgs::visualization_msgs::MarkerArray;
    use formation_msgs::{
        AgentState, Certificate, ControlInput, GraphState, NeighborSet, RecorderProgress,
        RobustMargin, RunStatus,
    };
    use formation_record::OfferedQos;
    use ros2_client::qos::{Durability, History, Reliability};
    use ros2_client::QosProfile;

    use super::{agent_namespace, qos, NAMESPACE};

    /// A topic carrying `M`: namespace, name and QoS.
    pub struct Topic<M> {
        pub namespace: String,
        pub name: String,
        pub qos: QosProfile,
        /// The readers' QoS when it differs from the writers' (a deeper history).
        pub reader_qos: Option<QosProfile>,
        message: PhantomData<fn() -> M>,
    }

    impl<M> Topic<M> {
        fn new(namespace: impl Into<String>, name: &str, qos: QosProfile) -> Topic<M> {
            Topic {
                namespace: namespace.into(),
                name: name.to_string(),
                qos,
                reader_qos: None,
                message: PhantomData,
            }
        }

        fn with_reader_qos(mut self, qos: QosProfile) -> Topic<M> {
            self.reader_qos = Some(qos);
            self
        }

        /// The same topic read with a history of `depth` samples (the recorder's readers:
        /// a sample that arrives while the previous one is being written is not displaced).
        pub fn read_deep(self, depth: usize) -> Topic<M> {
            let qos = self.qos.clone().history(History::KeepLast { depth });
            self.with_reader_qos(qos)
        }

        /// What the topic's writers offer, as a recording keeps it for `ros2 bag play`.
        pub fn offered_qos(&self) -> OfferedQos {
            let q = &self.qos;
            OfferedQos {
                reliable: matches!(q.reliability, Reliability::Reliable { .. }),
                transient_local: q.durability == Durability::TransientLocal,
                keep_last: match q.history {
                    History::KeepLast { depth } => Some(depth),
                    History::KeepAll => None,
                },
                deadline: q.deadline,
                lifespan: q.lifespan,
                liveliness_lease: q.liveliness_lease,
            }
        }
    }

    impl<M: formation_msgs::RosMessage> Topic<M> {
        /// The ROS 2 type name, `pkg/msg/Name` (what discovery and MCAP's schema name carry).
        pub fn type_name(&self) -> String {
            formation_msgs::MsgType::of::<M>().type_name()
        }

        /// The complete `ros2msg` definition of the topic's type, as MCAP stores it.
        pub fn ros2msg_schema(&self) -> String {
            M::ros2msg_schema()
        }
    }

    impl<M> Topic<M> {
        /// The topic's fully qualified name on this node: the table's, moved by the node's
        /// `--ros-args` (its namespace, the remaps; [`crate::ros_args`]).
        pub fn resolved_name(&self) -> String {
            let table = names::full(&self.namespace, &self.name);
            crate::ros_args::current().topic_name(NAMESPACE, &table)
        }
    }

    impl<M> fmt::Display for Topic<M> {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str(&self.resolved_name())
        }
    }

    /// `/formation/agent_I/state` (agent `id`, 1-based), published by the world.
    pub fn agent_state(id: usize) -> Topic<AgentState> {
        Topic::new(agent_namespace(id), names::STATE, qos::state())
    }

    /// `/formation/agent_I/neighbors`, published by the world (the sensing/link layer).
    pub fn neighbor_set(id: usize) -> Topic<NeighborSet> {
        Topic::new(agent_namespace(id), names::NEIGHBORS, qos::state())
    }

    /// `/formation/agent_I/cmd`, published by agent I. The world's reader keeps the last
    /// [`qos::COMMAND_READER_DEPTH`] samples, so that a burst of bad samples from another
    /// writer cannot displace the valid one before it is taken.
    pub fn control_input(id: usize) -> Topic<ControlInput> {
        Topic::new(agent_namespace(id), names::CMD, qos::state())
            .with_reader_qos(qos::latched(qos::COMMAND_READER_DEPTH))
    }

    /// `/formation/certificate`, published by the certifier.
    pub fn certificate() -> Topic<Certificate> {
        Topic::new(NAMESPACE, names::CERTIFICATE, qos::state())
    }

    /// `/formation/graph`, published by the world: edges and run metrics, for tools.
    pub fn graph() -> Topic<GraphState> {
        Topic::new(NAMESPACE, names::GRAPH, qos::state())
    }

    /// `/formation/edge_events`, published by the world (`world_node run --edge-events`) at
    /// its first step and after every step that changed E(t): the graph with each edge's
    /// `edge_uncertain`, what the certifier's margin monitor follows.
    pub fn edge_events() -> Topic<GraphState> {
        Topic::new(NAMESPACE, names::EDGE_EVENTS, qos::edge_events())
    }

    /// `/formation/margin`, published by the certifier (`certifier_node run --margin`): the
    /// certified robust margin of the current uncertain graph, latched.
    pub fn margin() -> Topic<RobustMargin> {
        Topic::new(NAMESPACE, names::MARGIN, qos::state())
    }

    /// `/formation/status`, published by the world when the run status changes: what agents
    /// and the certifier read to know when the run is over.
    pub fn run_status() -> Topic<RunStatus> {
        Topic::new(NAMESPACE, names::STATUS, qos::state())
    }

    /// `/formation/markers`, published by the world every `--markers-every` steps and at the
    /// end: the live view (`formation_world::markers`).
    pub fn markers() -> Topic<MarkerArray> {
        Topic::new(NAMESPACE, names::MARKERS, qos::markers())
    }

    /// `/tf`, published by the world with the markers: `world -> agent_I`.
    pub fn tf() -> Topic<TFMessage> {
        Topic::new("/", "tf", qos::tf())
    }

    /// `/tf_static`, published by the world once: `map -> world` (tf2's static QoS:
    /// transient-local, keep-last 1, what [`qos::markers`] is).
    pub fn tf_static() -> Topic<TFMessage> {
        Topic::new("/", "tf_static", qos::markers())
    }

    /// `/clock` (sim time), published by the world.
    pub fn clock() -> Topic<Clock> {
        Topic::new("/", names::CLOCK, qos::clock())
    }

    /// `/rosout`, where every node logs (ros2-client's writer, its QoS): recorded by the
    /// recorder.
    pub fn rosout() -> Topic<Log> {
        let qos = QosProfile::from(&*ros2_client::builtin_topics::rosout::QOS);
        Topic::new("/", "rosout", qos)
    }

    /// `/formation/recorder/progress`, published by the recorder (`recorder_node`): what it
    /// holds, for the lockstep gate of a world started with `--record`.
    pub fn recorder_progress() -> Topic<RecorderProgress> {
        Topic::new(names::RECORDER_NAMESPACE, names::PROGRESS, qos::state())
    }

    /// `/formation/bench/ping` and `/formation/bench/pong`: the transport benchmark
    /// (`pingpong`), with the message and QoS of an agent's state and command topics.
    pub fn bench_ping() -> Topic<AgentState> {
        Topic::new(names::BENCH_NAMESPACE, names::PING, qos::state())
    }

    /// See [`bench_ping`].
    pub fn bench_pong() -> Topic<AgentState> {
        Topic::new(names::BENCH_NAMESPACE, names::PONG, qos::state())
    }

    /// `/formation/bench/agent_I/state`: Example 3's traffic without the nodes (`swarmbench`),
    /// the message and QoS of [`agent_state`].
    pub fn bench_state(id: usize) -> Topic<AgentState> {
        let ns = format!("{}/agent_{id}", names::BENCH_NAMESPACE);
        Topic::new(ns, names::STATE, qos::state())
    }

    /// `/formation/bench/agent_I/cmd`: see [`bench_state`]; the QoS of [`control_input`].
    pub fn bench_cmd(id: usize) -> Topic<ControlInput> {
        let ns = format!("{}/agent_{id}", names::BENCH_NAMESPACE);
        Topic::new(ns, names::CMD, qos::state())
            .with_reader_qos(qos::latched(qos::COMMAND_READER_DEPTH))
    }
}

/// How often [`linger`] looks whether it may leave.
const LINGER_POLL: Duration = Duration::from_millis(100);

/// Waits while `served()` (some reader still matches a writer of ours: reliable samples may
/// be in flight to it), for at most `limit`: a node's last step before its participant goes.
pub async fn linger(limit: Duration, served: impl Fn() -> bool) {
    let until = tokio::time::Instant::now() + limit;
    while tokio::time::Instant::now() < until && served() {
        tokio::time::sleep(LINGER_POLL).await;
    }
}

/// Runs `fut` on a current-thread tokio runtime inside a `LocalSet` (what [`RosNode`] and
/// [`forward`] need). RustDDS runs its own network threads besides.
///
/// When `fut` is done the runtime is shut down without waiting for `spawn_blocking` work
/// still running (the certifier's SDP solve, when a signal stopped it): the process exits
/// with `fut`'s result at once instead of when the solve ends.
pub fn run_local<F: std::future::Future>(fut: F) -> std::io::Result<F::Output> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let local = tokio::task::LocalSet::new();
    let out = local.block_on(&rt, fut);
    drop(local);
    rt.shutdown_background();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_secured_participant_announces_the_longer_lease() {
        assert_eq!(
            participant_lease(&security::Security::Off),
            PARTICIPANT_LEASE
        );
        let enclave = security::Security::Enclave("/ks/enclaves/formation/world".into());
        assert_eq!(participant_lease(&enclave), SECURE_PARTICIPANT_LEASE);
        assert!(SECURE_PARTICIPANT_LEASE > PARTICIPANT_LEASE);
    }

    #[test]
    fn topic_table_names_and_types() {
        assert_eq!(
            topics::agent_state(3).to_string(),
            "/formation/agent_3/state"
        );
        assert_eq!(
            topics::neighbor_set(1).to_string(),
            "/formation/agent_1/neighbors"
        );
        assert_eq!(
            topics::control_input(6).to_string(),
            "/formation/agent_6/cmd"
        );
        assert_eq!(topics::certificate().to_string(), "/formation/certificate");
        assert_eq!(topics::graph().to_string(), "/formation/graph");
        assert_eq!(topics::run_status().to_string(), "/formation/status");
        assert_eq!(topics::clock().to_string(), "/clock");
        assert_eq!(topics::markers().to_string(), "/formation/markers");
        assert_eq!(
            topics::markers().type_name(),
            "visualization_msgs/msg/MarkerArray"
        );
        // The type name comes from the message type itself.
        fn type_of<M: RosMessage>(_: &Topic<M>) -> (&'static str, &'static str) {
            (M::PACKAGE, M::NAME)
        }
        assert_eq!(
            type_of(&topics::control_input(1)),
            ("formation_msgs", "ControlInput")
        );
        assert_eq!(type_of(&topics::clock()), ("rosgraph_msgs", "Clock"));
        assert_eq!(topics::clock().type_name(), "rosgraph_msgs/msg/Clock");
        let schema = topics::agent_state(1).ros2msg_schema();
        assert!(
            schema.contains("\nMSG: std_msgs/Header\n")
                && schema.contains("\nMSG: builtin_interfaces/Time\n")
        );
    }

    /// What a recording says each topic's writers offer: the in-process recording
    /// (`formation_world::mcap`, no DDS) uses formation_record's constants, which must be the
    /// table's.
    #[test]
    fn recorded_qos_is_the_table_s() {
        use formation_record::OfferedQos;
        for offered in [
            topics::agent_state(2).offered_qos(),
            topics::neighbor_set(2).offered_qos(),
            topics::control_input(2).offered_qos(),
            topics::certificate().offered_qos(),
            topics::graph().offered_qos(),
            topics::run_status().offered_qos(),
            topics::markers().offered_qos(),
        ] {
            assert_eq!(offered, OfferedQos::LATCHED);
        }
        assert_eq!(topics::clock().offered_qos(), OfferedQos::CLOCK);
        let rosout = topics::rosout().offered_qos();
        assert_eq!(topics::rosout().to_string(), "/rosout");
        assert!(rosout.reliable && rosout.transient_local);
        assert_eq!(rosout.lifespan, Some(Duration::from_secs(10)));
    }

    #[test]
    fn the_certifier_ignores_the_agents_and_an_agent_the_agents_and_the_certifier() {
        let certifier = Peers::NotAgentsIn(NAMESPACE);
        let agent = Peers::NotAgentsNorCertifierIn(NAMESPACE);
        for name in ["/formation/agent_1", "/formation/agent_50"] {
            assert!(certifier.ignores(name), "{name}");
            assert!(agent.ignores(name), "{name}");
            assert!(!Peers::All.ignores(name), "{name}");
        }
        assert!(agent.ignores("/formation/certifier"));
        assert!(!certifier.ignores("/formation/certifier"));
        for name in [
            "/formation/world",
            "/formation/recorder",
            "/formation/agent_",
            "/formation/agent_1x",
            "/formation/certifier_2",
            "/other/agent_1",
            "/other/certifier",
            "/formation/bench/agent_1",
            "",
        ] {
            assert!(!certifier.ignores(name), "{name}");
            assert!(!agent.ignores(name), "{name}");
        }
        // A namespace moved by --ros-args moves what is ignored with it.
        let moved = agent.in_namespace("/team_b");
        assert!(moved.ignores("/team_b/certifier") && moved.ignores("/team_b/agent_3"));
        assert!(!moved.ignores("/formation/certifier"));
    }

    #[test]
    fn domain_id_is_checked() {
        assert_eq!(parse_domain_id(None).unwrap(), 0);
        assert_eq!(parse_domain_id(Some(" ")).unwrap(), 0);
        assert_eq!(parse_domain_id(Some(" 42 ")).unwrap(), 42);
        assert_eq!(parse_domain_id(Some("232")).unwrap(), 232);
        for bad in ["233", "-1", "x", "1.5"] {
            let e = parse_domain_id(Some(bad)).unwrap_err().to_string();
            assert!(e.starts_with("ROS_DOMAIN_ID:") && e.contains(bad), "{e}");
        }
    }
}
