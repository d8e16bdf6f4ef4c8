//! One system per run prefix. Every iceoryx2 service of a system is `<prefix>/robot/…` or
//! `<prefix>/sim/…`, and iceoryx2 services are machine-wide (`/dev/shm`, `/tmp/iceoryx2`, shared
//! by every container or sandbox that shares them). Two systems under one prefix drive each
//! other's robots: one rt-loop gets both perceptions' pose fixes and paths (seen: 2597 fixes and
//! 11.3 m driven for a 4.2 m path: both runs had the empty prefix, because clap fills `robot
//! run`'s `--prefix` from the global `--prefix`, default "", see `run::run_prefix`). A default prefix of the pid alone collides across PID
//! namespaces that share `/dev/shm`, so the default adds random bits, and `robot run` refuses a
//! prefix under which a live process already publishes a system's outputs (observers such as a
//! recorder or `robot foxglove` may well start first).

use anyhow::{bail, Result};
use iceoryx2::node::NodeState;
use iceoryx2::prelude::*;
use iceoryx2::service::Service;
use shared_types::channel::open;
use shared_types::channels::{Odometry, PoseFix, Safety, Status, Truth};
use shared_types::Channel;

/// `run-<pid>-<6 hex digits>`: unique on the machine even where two launchers share a pid.
pub fn default_prefix() -> String {
    format!("run-{}-{:06x}", std::process::id(), rand::random::<u32>() & 0xff_ffff)
}

/// The outputs of a running system: rt-loop's odometry and status, perception's pose fixes and
/// verdicts, the simulator's truth. A live publisher on one of them under `prefix` is a system;
/// a subscriber alone (a recorder, a console, `robot foxglove` started first) is not.
fn publishers(prefix: &str, node: &Node<ipc::Service>) -> Result<Vec<String>> {
    fn check<T: Channel>(node: &Node<ipc::Service>, prefix: &str, found: &mut Vec<String>) -> Result<()> {
        let name = T::SPEC.service_name(prefix);
        let service_name = ServiceName::new(&name).map_err(|e| anyhow::anyhow!("bad service name {name}: {e:?}"))?;
        let exists = ipc::Service::does_exist(&service_name, Config::global_config(), MessagingPattern::PublishSubscribe).map_err(|e| anyhow::anyhow!("cannot look up {name}: {e:?}"))?;
        // Opened only when it exists: the check creates nothing.
        if exists {
            let service = open::<ipc::Service, T>(node, prefix).map_err(|e| anyhow::anyhow!("{e}"))?;
            if service.dynamic_config().number_of_publishers() > 0 {
                found.push(name);
            }
        }
        Ok(())
    }
    let mut found = Vec::new();
    check::<Odometry>(node, prefix, &mut found)?;
    check::<Status>(node, prefix, &mut found)?;
    check::<PoseFix>(node, prefix, &mut found)?;
    check::<Safety>(node, prefix, &mut found)?;
    check::<Truth>(node, prefix, &mut found)?;
    Ok(found)
}

/// The outputs under `prefix` a live process publishes, after removing what dead processes
/// left behind (a crashed run's services must not block a new one).
pub fn live_services(prefix: &str) -> Result<Vec<String>> {
    let config = Config::global_config();
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("iceoryx2 node: {e:?}"))?;
    publishers(prefix, &node)
}

/// Refuses a prefix another live system uses, naming its services.
pub fn ensure_free(prefix: &str) -> Result<()> {
    let live = live_services(prefix)?;
    if !live.is_empty() {
        let shown: Vec<&str> = live.iter().take(4).map(String::as_str).collect();
        bail!(
            "prefix {prefix} is in use by another running system ({} publisher(s): {}{}); two systems under one prefix drive each other's robot: stop it or pick another --prefix",
            live.len(),
            shown.join(", "),
            if live.len() > shown.len() { ", …" } else { "" }
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn default_prefixes_differ_within_one_process() {
        let (a, b) = (super::default_prefix(), super::default_prefix());
        assert!(a.starts_with(&format!("run-{}-", std::process::id())), "{a}");
        assert_ne!(a, b, "random bits: two launchers with one pid (PID namespaces) still differ");
    }

    #[test]
    fn a_prefix_nobody_uses_is_free() {
        let prefix = format!("free-{}-{}", std::process::id(), shared_types::Stamp::now().nanos);
        assert!(super::live_services(&prefix).unwrap().is_empty());
        super::ensure_free(&prefix).unwrap();
    }
}
