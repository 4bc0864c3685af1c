//! The rate limit of the query routes: a GCRA token bucket per caller key (`token <id>`, or
//! `address <ip>` for anonymous callers) from `governor`, and the client address behind trusted
//! proxies.

use std::net::{IpAddr, SocketAddr};
use std::num::NonZeroU32;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::ConnectInfo;
use axum::http::request::Parts;
use governor::clock::{Clock, DefaultClock};
use governor::{DefaultKeyedRateLimiter, Quota, RateLimiter};

use super::problem::ApiError;
use skillgraph_service::config::RateLimitConfig;

/// How often buckets that are full again are dropped, so the key table stays small.
const CLEANUP_INTERVAL: Duration = Duration::from_secs(60);

/// The limiter shared by every request (`None` where `rate_limit.enabled` is false).
#[derive(Clone)]
pub struct Limiter {
    buckets: Option<Arc<DefaultKeyedRateLimiter<String>>>,
    trusted_proxies: Arc<[IpAddr]>,
}

impl Limiter {
    pub fn new(config: &RateLimitConfig) -> Limiter {
        let buckets = config.enabled.then(|| {
            let burst = NonZeroU32::new(config.burst).unwrap_or(NonZeroU32::MIN);
            let period = Duration::from_secs_f64(1.0 / config.per_second);
            let quota = Quota::with_period(period)
                .expect("a positive rate has a positive period")
                .allow_burst(burst);
            Arc::new(RateLimiter::keyed(quota))
        });
        Limiter {
            buckets,
            trusted_proxies: config.trusted_proxies.clone().into(),
        }
    }

    /// Takes one request from `key`'s bucket, or says when to come back (429, `Retry-After`).
    pub fn check(&self, key: &str) -> Result<(), ApiError> {
        let Some(buckets) = &self.buckets else {
            return Ok(());
        };
        buckets.check_key(&key.to_string()).map_err(|not_until| {
            let wait = not_until.wait_time_from(DefaultClock::default().now());
            metrics::counter!("skillgraph_rate_limited_total").increment(1);
            let retry_after = wait.as_secs_f64().ceil().max(1.0) as u64;
            ApiError::TooManyRequests {
                retry_after,
                detail: format!(
                    "over the rate limit of the query routes; retry in {retry_after} s"
                ),
            }
        })
    }

    /// Drops full buckets every minute until the runtime stops.
    pub fn spawn_cleanup(&self) {
        if let Some(buckets) = self.buckets.clone() {
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(CLEANUP_INTERVAL);
                loop {
                    tick.tick().await;
                    buckets.retain_recent();
                    buckets.shrink_to_fit();
                }
            });
        }
    }

    /// The client's address: the peer, or — when the peer is a trusted proxy — the rightmost
    /// `X-Forwarded-For` address that is not a trusted proxy.
    pub fn client_address(&self, parts: &Parts) -> Option<IpAddr> {
        let peer = parts
            .extensions
            .get::<ConnectInfo<SocketAddr>>()
            .map(|c| c.0.ip())?;
        client_address(peer, forwarded(parts), &self.trusted_proxies)
    }
}

fn forwarded(parts: &Parts) -> Vec<String> {
    parts
        .headers
        .get_all("x-forwarded-for")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|s| s.trim().to_string())
        .collect()
}

fn client_address(peer: IpAddr, forwarded: Vec<String>, trusted: &[IpAddr]) -> Option<IpAddr> {
    if !trusted.contains(&peer) {
        return Some(peer);
    }
    let mut client = peer;
    for hop in forwarded.iter().rev() {
        // An unparsable hop was written by someone we do not trust: stop at the last good one.
        let Ok(ip) = hop.parse::<IpAddr>() else {
            break;
        };
        client = ip;
        if !trusted.contains(&ip) {
            break;
        }
    }
    Some(client)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ip(s: &str) -> IpAddr {
        s.parse().unwrap()
    }

    fn hops(s: &[&str]) -> Vec<String> {
        s.iter().map(|h| h.to_string()).collect()
    }

    #[test]
    fn forwarded_addresses_are_believed_only_from_trusted_proxies() {
        let proxy = ip("10.0.0.1");
        let trusted = [proxy, ip("10.0.0.2")];
        // Anyone else's header is ignored.
        assert_eq!(
            client_address(ip("203.0.113.9"), hops(&["1.2.3.4"]), &trusted),
            Some(ip("203.0.113.9"))
        );
        // Through two trusted proxies: the first untrusted hop from the right is the client;
        // what the client itself prepended is not believed.
        assert_eq!(
            client_address(
                proxy,
                hops(&["6.6.6.6", "198.51.100.7", "10.0.0.2"]),
                &trusted
            ),
            Some(ip("198.51.100.7"))
        );
        assert_eq!(
            client_address(proxy, hops(&["garbage"]), &trusted),
            Some(proxy)
        );
        assert_eq!(client_address(proxy, vec![], &trusted), Some(proxy));
    }

    #[test]
    fn a_caller_gets_the_burst_then_429_with_retry_after() {
        let limiter = Limiter::new(&RateLimitConfig {
            enabled: true,
            per_second: 1.0 / 60.0,
            burst: 3,
            trusted_proxies: vec![],
        });
        for _ in 0..3 {
            limiter.check("token 1").unwrap();
        }
        match limiter.check("token 1") {
            Err(ApiError::TooManyRequests { retry_after, .. }) => {
                assert!((1..=60).contains(&retry_after))
            }
            other => panic!("{other:?}"),
        }
        // Buckets are per key.
        limiter.check("token 2").unwrap();
    }
}
