//! Who may watch and command: the listen-address policy, the token, the Origin and Host checks.
//!
//! A console that moves a machine must not be reachable by anyone on the network, nor by a web
//! page the operator happens to have open: on a loopback address it needs no token, but the
//! browser's Origin (and the Host, against DNS rebinding) must be the console's own; on any other
//! address every command and the WebSocket need the token, compared in constant time.

use std::net::SocketAddr;
use std::path::Path;

use subtle::ConstantTimeEq;

/// Why a request was refused; each maps to a 4xx status with this text.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// No token or a wrong one (401).
    #[error("a valid token is required on this address (Authorization: Bearer TOKEN, or ?token= on the WebSocket)")]
    Token,
    /// The browser's Origin is another site's (403).
    #[error("Origin `{0}` is not this console's; commands and live data are only for the console's own page")]
    Origin(String),
    /// A Host header that is not a loopback name on a loopback console (403).
    #[error("Host `{0}` is not a loopback name; without a token this console only answers on loopback names")]
    Host(String),
    /// No Host header at all (400).
    #[error("the request has no Host header")]
    NoHost,
}

/// The access policy of one console.
#[derive(Clone)]
pub struct Access {
    /// The token every command and the WebSocket need; `None` on a loopback address.
    token: Option<String>,
}

impl std::fmt::Debug for Access {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the token itself.
        f.debug_struct("Access").field("token_required", &self.token.is_some()).finish()
    }
}

/// Reads a token file: the first line, trimmed; at least 16 characters so it cannot be guessed.
pub fn read_token_file(path: &Path) -> Result<String, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read the token file: {e}", path.display()))?;
    let token = text.lines().next().unwrap_or("").trim().to_string();
    if token.chars().count() < 16 {
        return Err(format!("{}: the token must be at least 16 characters on its first line", path.display()));
    }
    if !token.chars().all(|c| c.is_ascii_graphic()) || token.contains(['#', '&', '%', '?']) {
        return Err(format!("{}: the token may hold printable ASCII only, without # & % ?", path.display()));
    }
    Ok(token)
}

/// 128 random bits as 32 hex digits, from the operating system's generator (via `rand`'s
/// thread generator, seeded by the OS).
pub fn generate_token() -> String {
    let bytes: [u8; 16] = rand::random();
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Access {
    /// The policy for `listen`: a loopback address needs no token unless one is given; any other
    /// address (0.0.0.0 included: it is every interface) needs `token`, which must be `Some`.
    pub fn new(listen: SocketAddr, token: Option<String>) -> Result<Access, String> {
        if !listen.ip().is_loopback() && token.is_none() {
            return Err(format!("{listen} is not a loopback address: a token is required"));
        }
        Ok(Access { token })
    }

    /// True when requests must carry the token.
    pub fn token_required(&self) -> bool {
        self.token.is_some()
    }

    /// Checks one request: the token (when required), the Origin (when the browser sent one) and,
    /// without a token, that the Host is a loopback name.
    pub fn check(&self, presented: Option<&str>, origin: Option<&str>, host: Option<&str>) -> Result<(), Refusal> {
        let host = host.ok_or(Refusal::NoHost)?;
        match &self.token {
            Some(token) => {
                let presented = presented.unwrap_or("");
                // Constant time over the token's length: the comparison leaks no prefix.
                if !bool::from(presented.as_bytes().ct_eq(token.as_bytes())) {
                    return Err(Refusal::Token);
                }
            }
            None => {
                if !is_loopback_host(host) {
                    return Err(Refusal::Host(host.to_string()));
                }
            }
        }
        if let Some(origin) = origin {
            // The page is served by this console, so its Origin is http://<the Host it used>.
            if origin != format!("http://{host}") {
                return Err(Refusal::Origin(origin.to_string()));
            }
        }
        Ok(())
    }
}

/// `localhost`, `127.x.y.z` or `[::1]`, with or without a port.
fn is_loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(name, _)| name)
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    #[test]
    fn only_loopback_runs_without_a_token() {
        assert!(Access::new(addr("127.0.0.1:8080"), None).is_ok());
        assert!(Access::new(addr("127.0.0.2:8080"), None).is_ok());
        assert!(Access::new(addr("[::1]:8080"), None).is_ok());
        assert!(Access::new(addr("0.0.0.0:8080"), None).is_err());
        assert!(Access::new(addr("192.168.1.5:8080"), None).is_err());
    }

    #[test]
    fn token_origin_and_host() {
        let open = Access::new(addr("127.0.0.1:8080"), None).unwrap();
        assert_eq!(open.check(None, None, Some("127.0.0.1:8080")), Ok(()));
        assert_eq!(open.check(None, Some("http://127.0.0.1:8080"), Some("127.0.0.1:8080")), Ok(()));
        assert_eq!(open.check(None, Some("http://evil.example"), Some("127.0.0.1:8080")), Err(Refusal::Origin("http://evil.example".into())));
        assert_eq!(open.check(None, None, Some("evil.example:8080")), Err(Refusal::Host("evil.example:8080".into())));
        assert_eq!(open.check(None, None, Some("localhost:8080")), Ok(()));
        assert_eq!(open.check(None, None, Some("[::1]:8080")), Ok(()));
        assert_eq!(open.check(None, None, None), Err(Refusal::NoHost));

        let guarded = Access::new(addr("0.0.0.0:8080"), Some("0123456789abcdef0123".into())).unwrap();
        assert_eq!(guarded.check(None, None, Some("10.0.0.2:8080")), Err(Refusal::Token));
        assert_eq!(guarded.check(Some("0123456789abcdef012"), None, Some("10.0.0.2:8080")), Err(Refusal::Token));
        assert_eq!(guarded.check(Some("0123456789abcdef0123"), None, Some("10.0.0.2:8080")), Ok(()));
        assert_eq!(guarded.check(Some("0123456789abcdef0123"), Some("http://10.0.0.2:8080"), Some("10.0.0.2:8080")), Ok(()));
        assert!(guarded.check(Some("0123456789abcdef0123"), Some("http://other:8080"), Some("10.0.0.2:8080")).is_err());
    }

    #[test]
    fn token_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("token");
        std::fs::write(&path, "short\n").unwrap();
        assert!(read_token_file(&path).unwrap_err().contains("at least 16"));
        std::fs::write(&path, "  0123456789abcdefXYZ  \nignored").unwrap();
        assert_eq!(read_token_file(&path).unwrap(), "0123456789abcdefXYZ");
        assert!(read_token_file(&dir.path().join("missing")).unwrap_err().contains("cannot read"));
        assert_eq!(generate_token().len(), 32);
        assert_ne!(generate_token(), generate_token());
    }
}
