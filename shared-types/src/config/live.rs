//! The `[live]` section: the live view's address, and how an address is read (a port alone
//! means the loopback interface only).

use serde::{Deserialize, Serialize};

/// The live view (`[live]`): `uwbnav launch` starts the live-view process, which serves the
/// pipeline over the Foxglove WebSocket protocol at `address` (`--live` overrides it).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveConfig {
    /// `ADDR:PORT`, or a port alone for `127.0.0.1:PORT` (absent: no live view).
    #[serde(default)]
    pub address: Option<String>,
}

/// The socket address of a live view: `ADDR:PORT` (an IPv4 or a bracketed IPv6 address, or
/// `localhost`), or a port alone (`8765`, `:8765`) for `127.0.0.1`, the loopback interface
/// only, so that nothing is exposed to the network unless asked for. Port 0 is refused: a
/// viewer could not know where to connect.
pub fn parse_live_address(s: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::{IpAddr, Ipv4Addr, SocketAddr};
    let t = s.trim();
    let port_of = |p: &str| -> Result<u16, String> {
        match p.parse::<u16>() {
            Ok(0) => Err(format!(
                "bad live address `{s}`: port 0 is not a port a viewer can connect to"
            )),
            Ok(n) => Ok(n),
            Err(_) => Err(format!(
                "bad live address `{s}`: `{p}` is not a port (1-65535); expected ADDR:PORT \
                 (e.g. 127.0.0.1:8765, 0.0.0.0:8765, [::1]:8765) or a port alone"
            )),
        }
    };
    let loopback = IpAddr::V4(Ipv4Addr::LOCALHOST);
    if let Some(p) = t.strip_prefix(':') {
        return Ok(SocketAddr::new(loopback, port_of(p)?));
    }
    if !t.contains(':') {
        return Ok(SocketAddr::new(loopback, port_of(t)?));
    }
    if let Some(p) = t.strip_prefix("localhost:") {
        return Ok(SocketAddr::new(loopback, port_of(p)?));
    }
    let (host, port) = t.rsplit_once(':').unwrap_or((t, ""));
    let port = port_of(port)?;
    let host = host
        .strip_prefix('[')
        .and_then(|h| h.strip_suffix(']'))
        .unwrap_or(host);
    let ip = host.parse::<IpAddr>().map_err(|_| {
        format!(
            "bad live address `{s}`: `{host}` is not an IP address (IPv4, bracketed IPv6 or \
             localhost)"
        )
    })?;
    Ok(SocketAddr::new(ip, port))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

    #[test]
    fn live_addresses_default_to_the_loopback_and_bad_ones_are_refused() {
        let a = |s: &str| parse_live_address(s).map(|a| a.to_string());
        assert_eq!(a("8765").as_deref(), Ok("127.0.0.1:8765"));
        assert_eq!(a(":8765").as_deref(), Ok("127.0.0.1:8765"));
        assert_eq!(a("localhost:8765").as_deref(), Ok("127.0.0.1:8765"));
        assert_eq!(a("0.0.0.0:9000").as_deref(), Ok("0.0.0.0:9000"));
        assert_eq!(a("[::1]:9000").as_deref(), Ok("[::1]:9000"));
        for bad in [
            "",
            "0",
            "70000",
            "1.2.3:80",
            "robot:80",
            "127.0.0.1:",
            "127.0.0.1:x",
        ] {
            let e = a(bad).expect_err(bad);
            assert!(e.contains("bad live address"), "{e}");
        }
        assert!(
            LaunchFile::from_toml_str(GOOD, "x.toml")
                .unwrap()
                .live
                .address
                .is_none()
        );
        let e = err(&format!("{GOOD}\n[live]\naddress = \"nowhere:1\"\n"));
        assert!(e.to_string().contains("live.address"), "{e}");
        let ok = format!("{GOOD}\n[live]\naddress = \"9001\"\n");
        let lf = LaunchFile::from_toml_str(&ok, "x.toml").unwrap();
        assert_eq!(lf.live.address.as_deref(), Some("9001"));
    }
}
