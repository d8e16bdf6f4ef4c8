//! `robot/rt_wake`: an iceoryx2 *event* service (no payload) that perception notifies right
//! after it published a pose fix, a safety verdict or a plan. rt-loop's relay thread waits on
//! it, so what was published is in the cycle's ring within microseconds and the next cycle that
//! starts uses it, instead of waiting for the relay's 1 ms tick first (issue #17: publish →
//! applied was up to two periods). A lost or missing notification costs only that: the relay's
//! own tick still picks the sample up.
//!
//! Event ids: [`PUBLISHED`] (the notifier's default) after a publish; [`scan_started`] when
//! perception begins processing a scan, a few ms before that scan's pose fix and verdict, so the
//! relay can poll for them instead of depending on the slow notify (47–64 µs on the VM) and its
//! wake: then a fix published just before the cycle reads is still taken by that cycle
//! (issue #17). The id carries the CPU perception's thread was on, because the relay polls
//! under SCHED_FIFO on the cycle's core and must not do so when perception runs there.

use iceoryx2::node::Node;
use iceoryx2::prelude::{EventId, ServiceName};
use iceoryx2::service::port_factory::event::PortFactory;
use iceoryx2::service::Service;

use crate::channel::ChannelError;

/// The event service's name without the run prefix.
pub const NAME: &str = "robot/rt_wake";
/// Notifiers at once: perception, a restarted perception beside its stale predecessor, tests.
const MAX_NOTIFIERS: usize = 8;
/// Listeners at once: rt-loop's relay and its backup relay (`[realtime] backup_relay_core`), and
/// a restarted rt-loop's two. Kept at 4: the service is opened with the same limits on every side,
/// and an rt-loop asking for more than a running perception created it with would fail to open.
const MAX_LISTENERS: usize = 4;
/// Nodes that may open it at once.
const MAX_NODES: usize = 16;

/// The event id of "published a sample" (the notifier's default id, 0).
pub const PUBLISHED: usize = 0;
/// `scan_started` ids are this plus the CPU; the last id means "CPU unknown".
const SCAN_STARTED_BASE: usize = 1;
/// The largest event id: iceoryx2's default `event_id_max_value`, which this service keeps.
const MAX_ID: usize = 255;

/// The id perception notifies when it begins processing a scan on `cpu` (`sched_getcpu`; `None`
/// or beyond the id range: unknown).
pub fn scan_started(cpu: Option<usize>) -> EventId {
    let id = cpu.map_or(MAX_ID, |c| (SCAN_STARTED_BASE + c).min(MAX_ID));
    EventId::new(id)
}

/// What an id received on `robot/rt_wake` says: `None` for a publish (or an unknown id),
/// `Some(cpu)` for a scan started on `cpu` (`Some(None)`: on a CPU that was not known).
pub fn scan_started_on(id: EventId) -> Option<Option<usize>> {
    match id.as_value() {
        v if v < SCAN_STARTED_BASE => None,
        v if v < MAX_ID => Some(Some(v - SCAN_STARTED_BASE)),
        MAX_ID => Some(None),
        _ => None,
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_started_ids_carry_the_cpu_and_are_not_publishes() {
        assert_eq!(scan_started_on(EventId::new(PUBLISHED)), None);
        assert_eq!(scan_started_on(scan_started(Some(0))), Some(Some(0)));
        assert_eq!(scan_started_on(scan_started(Some(7))), Some(Some(7)));
        assert_eq!(scan_started_on(scan_started(None)), Some(None));
        // A CPU beyond the id range is "unknown", never another CPU.
        assert_eq!(scan_started_on(scan_started(Some(900))), Some(None));
        assert_eq!(scan_started_on(EventId::new(MAX_ID + 1)), None);
    }
}
