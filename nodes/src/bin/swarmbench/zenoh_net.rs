//! swarmbench's Zenoh side: the hub a router listening on the endpoint, the spokes clients
//! connected to it, multicast scouting off; CDR payloads (what DDS would carry).

use formation_msgs::{AgentState, ControlInput};
use formation_ros::RosError;
use tokio::sync::mpsc::UnboundedSender;

/// One side's session, publishers and subscribers.
pub struct Side {
    session: zenoh::Session,
    states: Vec<zenoh::pubsub::Publisher<'static>>,
    inputs: Vec<zenoh::pubsub::Publisher<'static>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Side {
    /// The hub: a publisher per spoke state, a subscriber per spoke input (to `tx`).
    pub async fn hub(
        endpoint: &str,
        n: usize,
        tx: UnboundedSender<(usize, u64)>,
    ) -> Result<Side, RosError> {
        let session = session("router", "listen", endpoint).await?;
        let mut states = Vec::with_capacity(n);
        let mut subscribers = Vec::with_capacity(n);
        for i in 0..n {
            states.push(publisher(&session, state_key(i)).await?);
            subscribers.push(
                subscriber::<ControlInput>(&session, input_key(i), i, tx.clone(), |m| m.step)
                    .await?,
            );
        }
        Ok(Side {
            session,
            states,
            inputs: Vec::new(),
            _subscribers: subscribers,
        })
    }

    /// Spoke `id`: a subscriber per state it reads (to `tx`), a publisher of its input.
    pub async fn spoke(
        endpoint: &str,
        id: usize,
        reads: &[usize],
        tx: UnboundedSender<(usize, u64)>,
    ) -> Result<Side, RosError> {
        let session = session("client", "connect", endpoint).await?;
        let mut subscribers = Vec::with_capacity(reads.len());
        for &j in reads {
            subscribers.push(
                subscriber::<AgentState>(&session, state_key(j), j, tx.clone(), |m| m.step).await?,
            );
        }
        let inputs = vec![publisher(&session, input_key(id)).await?];
        Ok(Side {
            session,
            states: Vec::new(),
            inputs,
            _subscribers: subscribers,
        })
    }

    pub async fn publish_state(&self, i: usize, m: &AgentState) -> Result<(), RosError> {
        put(&self.states[i], m).await
    }

    pub async fn publish_input(&self, m: &ControlInput) -> Result<(), RosError> {
        put(&self.inputs[0], m).await
    }

    pub async fn close(self) {
        let Side {
            session,
            states,
            inputs,
            _subscribers,
        } = self;
        drop((states, inputs, _subscribers));
        let _ = session.close().await;
    }
}

async fn put<M: serde::Serialize>(
    p: &zenoh::pubsub::Publisher<'static>,
    m: &M,
) -> Result<(), RosError> {
    p.put(encode(m)?).await.map_err(|e| zenoh_err("put", e))
}

/// A subscriber that sends (`index`, `step(message)`) of every decodable sample to `tx`.
async fn subscriber<M: serde::de::DeserializeOwned + 'static>(
    session: &zenoh::Session,
    key: String,
    index: usize,
    tx: UnboundedSender<(usize, u64)>,
    step: fn(&M) -> u64,
) -> Result<zenoh::pubsub::Subscriber<()>, RosError> {
    session
        .declare_subscriber(key)
        .callback(
            move |sample| match decode::<M>(&sample.payload().to_bytes()) {
                Ok(m) => {
                    let _ = tx.send((index, step(&m)));
                }
                Err(e) => tracing::warn!("dropped an undecodable sample: {e}"),
            },
        )
        .await
        .map_err(|e| zenoh_err("subscriber", e))
}

fn zenoh_err(what: &str, e: impl std::fmt::Display) -> RosError {
    RosError(format!("zenoh: {what}: {e}"))
}

fn state_key(i: usize) -> String {
    format!("formation/bench/agent_{}/state", i + 1)
}

fn input_key(i: usize) -> String {
    format!("formation/bench/agent_{}/cmd", i + 1)
}

/// A Zenoh session in `mode` ("router" or "client") that listens on or connects to
/// `endpoint`, without multicast scouting (the hub's endpoint is known; a client waits for it).
async fn session(mode: &str, side: &str, endpoint: &str) -> Result<zenoh::Session, RosError> {
    let mut config = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| zenoh_err(&format!("config {key} = {value}"), e))
    };
    set(&mut config, "mode", format!("\"{mode}\""))?;
    set(
        &mut config,
        &format!("{side}/endpoints"),
        format!("[\"{endpoint}\"]"),
    )?;
    set(&mut config, "scouting/multicast/enabled", "false".into())?;
    if side == "connect" {
        // A spoke may start before the hub listens: open waits, retrying every 50 ms (doubling).
        set(&mut config, "connect/timeout_ms", "-1".into())?;
        let retry = "{ period_init_ms: 50, period_max_ms: 1000, period_increase_factor: 2 }";
        set(&mut config, "connect/retry", retry.into())?;
    }
    zenoh::open(config).await.map_err(|e| zenoh_err("open", e))
}

/// A reliable publisher that waits when its queue is full and sends every sample at once.
async fn publisher(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, RosError> {
    session
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .await
        .map_err(|e| zenoh_err("publisher", e))
}

/// The CDR bytes DDS would carry (little endian, with the encapsulation header).
fn encode<M: serde::Serialize>(m: &M) -> Result<Vec<u8>, RosError> {
    let mut bytes = vec![0x00, 0x01, 0x00, 0x00];
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m)
        .map_err(|e| RosError(format!("CDR: {e}")))?;
    bytes.extend(body);
    Ok(bytes)
}

fn decode<M: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<M, String> {
    let body = bytes.get(4..).ok_or("shorter than the CDR header")?;
    cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body)
        .map(|(m, _)| m)
        .map_err(|e| e.to_string())
}
