//! One system per run prefix. Every iceoryx2 service of a system is `<prefix>/robot/…` or
//! `<prefix>/sim/…`, and iceoryx2 services are machine-wide (`/dev/shm`, `/tmp/iceoryx2`, shared
//! by every container or sandbox that shares them). Two systems under one prefix drive each
//! other's robots: one rt-loop gets both perceptions' pose fixes and paths (seen: 2597 fixes and
//! 11.3 m driven for a 4.2 m path: both runs had the empty prefix, because clap fills `robot
//! run`'s `--prefix` from the global `--prefix`, default "", see `run::run_prefix`). A default prefix of the pid alone collides across PID
//! namespaces that share `/dev/shm`, so the default adds random bits, and `robot run` refuses a
//! prefix under which a live process already has a service.

use anyhow::{bail, Result};
use iceoryx2::node::NodeState;
use iceoryx2::prelude::*;
use iceoryx2::service::Service;

/// `run-<pid>-<6 hex digits>`: unique on the machine even where two launchers share a pid.
pub fn default_prefix() -> String {
    format!("run-{}-{:06x}", std::process::id(), rand::random::<u32>() & 0xff_ffff)
}

/// The services under `prefix` that a live process (other than this one) holds, after removing
/// what dead processes left behind (a crashed run's services must not block a new one).
pub fn live_services(prefix: &str) -> Result<Vec<String>> {
    let config = Config::global_config();
    // Dead nodes' stale resources: cleaned so their services disappear or show no live node.
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
    let prefix = prefix.trim_matches('/');
    // The bare names (no prefix) are `robot/…` and `sim/…`.
    let heads: Vec<String> = if prefix.is_empty() { vec!["robot/".into(), "sim/".into()] } else { vec![format!("{prefix}/")] };
    let mut found = Vec::new();
    let listed = ipc::Service::list(config, |details| {
        let name = details.static_details.name().to_string();
        if heads.iter().any(|h| name.starts_with(h.as_str())) {
            let live = details.dynamic_details.as_ref().is_some_and(|d| d.nodes.iter().any(|n| matches!(n, NodeState::Alive(_) | NodeState::Inaccessible(_))));
            if live {
                found.push(name);
            }
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        bail!("cannot list the iceoryx2 services to check prefix {prefix}: {e:?}");
    }
    found.sort();
    Ok(found)
}

/// Refuses a prefix another live system uses, naming its services.
pub fn ensure_free(prefix: &str) -> Result<()> {
    let live = live_services(prefix)?;
    if !live.is_empty() {
        let shown: Vec<&str> = live.iter().take(4).map(String::as_str).collect();
        bail!(
            "prefix {prefix} is in use by another running system ({} live service(s): {}{}); two systems under one prefix drive each other's robot: stop it or pick another --prefix",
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
