//! Logging of the node processes: `tracing` to stderr (filtered by `RUST_LOG`, default
//! [`DEFAULT_LOG_FILTER`]) and the same lines on `/rosout` (`rcl_interfaces/msg/Log`) once the
//! process's node exists, so `ros2 topic echo /rosout` and rqt_console show what the log file
//! shows.

use std::fmt::Write as _;
use std::sync::Mutex;

use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{filter, EnvFilter};

/// The default log filter of the node binaries (`RUST_LOG` overrides it): RustDDS and
/// ros2-client only speak up for warnings; RustDDS's warning about every datagram above
/// 1500 bytes (harmless on loopback) is silenced.
pub const DEFAULT_LOG_FILTER: &str =
    "info,rustdds=warn,rustdds::network::udp_sender=error,ros2_client=warn";

/// ros2-client echoes every `/rosout` line as a tracing event of this target; it is neither
/// printed twice nor sent back to `/rosout`.
const ROSOUT_ECHO: &str = "ros2_client::rosout";

/// The `/rosout` writer of this process's node, while it runs ([`attach`], [`detach`]).
static ROSOUT: Mutex<Option<NodeLoggingHandle>> = Mutex::new(None);

/// Installs the subscriber: stderr lines and the `/rosout` forwarder, one filter for both.
pub fn init() {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_LOG_FILTER));
    let not_echo = filter::filter_fn(|m| m.target() != ROSOUT_ECHO);
    let stderr = tracing_subscriber::fmt::layer()
        .with_ansi(false)
        .with_writer(std::io::stderr)
        .with_filter(not_echo.clone());
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(stderr)
        .with(RosoutLayer.with_filter(not_echo))
        .try_init();
}

/// From now on, log lines also go to `/rosout` as `node`'s.
pub fn attach(node: &ros2_client::Node) {
    if let Ok(mut slot) = ROSOUT.lock() {
        *slot = Some(node.logging_handle());
    }
}

/// Stops forwarding (before the node and its participant go away: the handle holds the
/// `/rosout` writer).
pub fn detach() {
    if let Ok(mut slot) = ROSOUT.lock() {
        *slot = None;
    }
}

/// Forwards each event that passed the filter to `/rosout` (reliable, keep-last 1: publishing
/// never blocks).
struct RosoutLayer;

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        // A line logged while this thread forwards one (by RustDDS, inside the publish) is not
        // forwarded: that would re-enter the lock.
        if FORWARDING.with(|f| f.replace(true)) {
            return;
        }
        forward(event);
        FORWARDING.with(|f| f.set(false));
    }
}

thread_local! {
    /// This thread is inside [`forward`].
    static FORWARDING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn forward(event: &Event<'_>) {
    let meta = event.metadata();
    let Ok(slot) = ROSOUT.lock() else { return };
    let Some(handle) = slot.as_ref() else { return };
    let mut text = Message(String::new());
    event.record(&mut text);
    let level = match *meta.level() {
        Level::ERROR => ros2_client::log::LogLevel::Error,
        Level::WARN => ros2_client::log::LogLevel::Warn,
        Level::INFO => ros2_client::log::LogLevel::Info,
        _ => ros2_client::log::LogLevel::Debug,
    };
    handle.rosout_raw(
        ros2_client::builtin_interfaces::Time::now(),
        level,
        handle.base_name(),
        &text.0,
        meta.file().unwrap_or(""),
        meta.module_path().unwrap_or(""),
        meta.line().unwrap_or(0),
    );
}

/// The event's message, then its other fields as `name=value`, as the stderr line shows
/// them: without the `log.*` fields of lines that come from the `log` crate (RustDDS), which
/// `/rosout` carries in its own `file`, `function` and `line`.
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        match field.name() {
            "message" => {
                let _ = write!(self.0, "{value:?}");
            }
            name if name.starts_with("log.") => {}
            name => {
                let _ = write!(self.0, " {name}={value:?}");
            }
        }
    }
}
