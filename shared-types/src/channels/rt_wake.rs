//! `robot/rt_wake`: an iceoryx2 *event* service (no payload) that perception notifies right
//! after it published a pose fix, a safety verdict or a plan. rt-loop's relay thread waits on
//! it, so what was published is in the cycle's ring within microseconds and the next cycle that
//! starts uses it, instead of waiting for the relay's 1 ms tick first (issue #17: publish →
//! applied was up to two periods). A lost or missing notification costs only that: the relay's
//! own tick still picks the sample up.

use iceoryx2::node::Node;
use iceoryx2::prelude::ServiceName;
use iceoryx2::service::port_factory::event::PortFactory;
use iceoryx2::service::Service;

use crate::channel::ChannelError;

/// The event service's name without the run prefix.
pub const NAME: &str = "robot/rt_wake";
/// Notifiers at once: perception, a restarted perception beside its stale predecessor, tests.
const MAX_NOTIFIERS: usize = 8;
/// Listeners at once: rt-loop and a restarted one.
const MAX_LISTENERS: usize = 4;
/// Nodes that may open it at once.
const MAX_NODES: usize = 16;

/// Opens (or creates) `robot/rt_wake` under `prefix`, with the same limits on every side.
/// Configure time (allocates).
pub fn open<S: Service>(node: &Node<S>, prefix: &str) -> Result<PortFactory<S>, ChannelError> {
    let prefix = prefix.trim_matches('/');
    let name = if prefix.is_empty() { NAME.to_string() } else { format!("{prefix}/{NAME}") };
    let service_name = ServiceName::new(&name).map_err(|e| ChannelError::InvalidName { name: name.clone(), reason: format!("{e:?}") })?;
    node.service_builder(&service_name)
        .event()
        .max_notifiers(MAX_NOTIFIERS)
        .max_listeners(MAX_LISTENERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| ChannelError::Open { name, reason: format!("{e:?}") })
}
