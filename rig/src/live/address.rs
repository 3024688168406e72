//! Where the live stream listens: `--live ADDR:PORT`.

use std::net::{Ipv4Addr, SocketAddr};

use crate::error::{Error, Result};

/// The listening address `s` names (`127.0.0.1:8765`, `[::1]:8765`,
/// `0.0.0.0:8765` for every interface, `localhost:8765`; port 0: any free
/// port). A bad one is an [`Error::Config`] naming `field`.
pub fn parse_live_address(field: &str, s: &str) -> Result<SocketAddr> {
    let expected = "expected ADDR:PORT, e.g. 127.0.0.1:8765 (this machine only) or 0.0.0.0:8765 (every interface)";
    if let Ok(a) = s.trim().parse::<SocketAddr>() {
        return Ok(a);
    }
    match s.trim().rsplit_once(':') {
        Some(("localhost", port)) => match port.parse::<u16>() {
            Ok(p) => Ok(SocketAddr::from((Ipv4Addr::LOCALHOST, p))),
            Err(e) => Err(Error::config(field, format!("port `{port}`: {e} (a port is 0 to 65535); {expected}"))),
        },
        Some((_, port)) if port.parse::<u16>().is_err() => {
            Err(Error::config(field, format!("`{s}`: port `{port}` is not a port (0 to 65535); {expected}")))
        }
        Some((host, _)) => Err(Error::config(field, format!("`{s}`: `{host}` is not an IP address; {expected}"))),
        None => Err(Error::config(field, format!("`{s}` has no port; {expected}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_bad_ones_name_the_option() {
        assert_eq!(parse_live_address("--live", "127.0.0.1:8765").unwrap(), "127.0.0.1:8765".parse().unwrap());
        assert_eq!(parse_live_address("--live", "[::1]:0").unwrap(), "[::1]:0".parse().unwrap());
        assert_eq!(parse_live_address("--live", "localhost:9").unwrap(), "127.0.0.1:9".parse().unwrap());
        for bad in ["", "8765", "127.0.0.1", "127.0.0.1:70000", "127.0.0.1:-1", "foo.example:8765", "localhost:x", "1.2.3:80"] {
            let e = parse_live_address("--live", bad).unwrap_err().to_string();
            assert!(e.contains("--live") && e.contains("ADDR:PORT"), "{bad}: {e}");
        }
    }
}
