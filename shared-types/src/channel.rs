//! How a channel is declared (once, beside its payload) and opened (the same way by every side).
//!
//! iceoryx2 refuses to open a service with stricter limits than its creator set, so the limits live
//! in one [`ChannelSpec`] per payload and [`open`] is the only way the processes open a service.

use core::fmt::Debug;

use iceoryx2::node::Node;
use iceoryx2::prelude::{ServiceName, ZeroCopySend};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::Service;

/// The iceoryx2 publish-subscribe settings of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Service name without the run prefix, e.g. `robot/odometry`.
    pub name: &'static str,
    /// Nominal publishing rate in Hz (documentation and sizing; 0 = on demand).
    pub rate_hz: u32,
    /// Publishers allowed at once (a restarted process needs room beside its stale predecessor).
    pub max_publishers: usize,
    /// Subscribers allowed at once.
    pub max_subscribers: usize,
    /// Samples a subscriber can hold before the oldest is overwritten.
    pub subscriber_buffer: usize,
    /// Samples a late subscriber receives on connecting.
    pub history: usize,
    /// Samples a subscriber may hold borrowed at once.
    pub subscriber_max_borrowed: usize,
    /// Nodes that may open the service at once.
    pub max_nodes: usize,
}

impl ChannelSpec {
    /// The service name with the run prefix (`<prefix>/robot/odometry`), or the bare name for an
    /// empty prefix. The prefix keeps parallel tests and several robots on one host apart.
    pub fn service_name(&self, prefix: &str) -> String {
        let prefix = prefix.trim_matches('/');
        if prefix.is_empty() {
            self.name.to_string()
        } else {
            format!("{prefix}/{}", self.name)
        }
    }
}

/// A payload that travels on exactly one channel.
pub trait Channel: ZeroCopySend + Debug + Sized + 'static {
    /// The channel's name and limits.
    const SPEC: ChannelSpec;
}

/// Why a channel could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum ChannelError {
    /// The prefixed name is not a valid iceoryx2 service name.
    #[error("channel `{name}`: invalid service name: {reason}")]
    InvalidName {
        /// The prefixed name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// iceoryx2 refused to open or create the service.
    #[error("channel `{name}`: cannot open or create the service: {reason}")]
    Open {
        /// The prefixed name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// Opens (or creates) `T`'s channel under `prefix` with the limits of `T::SPEC`. May allocate:
/// call it at configure time, never from a real-time cycle.
pub fn open<S: Service, T: Channel>(
    node: &Node<S>,
    prefix: &str,
) -> Result<PortFactory<S, T, ()>, ChannelError> {
    let spec = T::SPEC;
    let name = spec.service_name(prefix);
    let service_name = ServiceName::new(&name)
        .map_err(|e| ChannelError::InvalidName { name: name.clone(), reason: format!("{e:?}") })?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .max_publishers(spec.max_publishers)
        .max_subscribers(spec.max_subscribers)
        .subscriber_max_buffer_size(spec.subscriber_buffer)
        .history_size(spec.history)
        .subscriber_max_borrowed_samples(spec.subscriber_max_borrowed)
        .max_nodes(spec.max_nodes)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| ChannelError::Open { name, reason: format!("{e:?}") })
}

/// iceoryx2 logs to stderr on its own; every binary calls this once at start so only errors show
/// (a machine without an iceoryx2 config file is normal here). `IOX2_LOG_LEVEL` still overrides.
pub fn init_iceoryx_logging() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}
