//! Request rates for the overview: every [`INTERVAL`] the request counters of the Prometheus
//! recorder (`http_requests_total`) are sampled and the last [`SAMPLES`] kept, so the console
//! can say requests per second per route over the last five minutes.

use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use metrics_exporter_prometheus::PrometheusHandle;

/// Time between samples.
pub const INTERVAL: Duration = Duration::from_secs(10);
/// Samples kept: 31 samples span 30 intervals, five minutes.
const SAMPLES: usize = 31;

/// Request counts at one moment, by (method, route): (all, 4xx + 5xx).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counts(pub BTreeMap<(String, String), (f64, f64)>);

struct Sample {
    at: Instant,
    counts: Counts,
}

/// The sampler's ring of recent samples (none when metrics are not recorded).
pub struct RateSampler {
    samples: Option<Arc<Mutex<VecDeque<Sample>>>>,
}

/// Rates over the kept window.
pub struct Rates {
    pub window: Duration,
    /// (method, route, requests/s, errors/s), busiest first.
    pub routes: Vec<(String, String, f64, f64)>,
    /// (seconds before now, requests/s over the interval ending then), oldest first.
    pub history: Vec<(f64, f64)>,
}

/// Parses `http_requests_total{method="GET",route="/v1/query",status="200"} 12` lines.
pub fn parse(text: &str) -> Counts {
    let mut counts = Counts::default();
    for line in text.lines() {
        let Some(rest) = line.strip_prefix("http_requests_total{") else {
            continue;
        };
        let Some((labels, value)) = rest.rsplit_once("} ") else {
            continue;
        };
        let Ok(value) = value.trim().parse::<f64>() else {
            continue;
        };
        let mut method = String::new();
        let mut route = String::new();
        let mut status = String::new();
        for pair in labels.split("\",") {
            if let Some((k, v)) = pair.split_once("=\"") {
                let v = v.trim_end_matches('"').to_string();
                match k {
                    "method" => method = v,
                    "route" => route = v,
                    "status" => status = v,
                    _ => {}
                }
            }
        }
        let error = status.starts_with('4') || status.starts_with('5');
        let entry = counts.0.entry((method, route)).or_default();
        entry.0 += value;
        if error {
            entry.1 += value;
        }
    }
    counts
}

impl RateSampler {
    /// Takes a first sample now and one every [`INTERVAL`] while the runtime runs.
    pub fn start(handle: Option<PrometheusHandle>) -> RateSampler {
        let Some(handle) = handle else {
            return RateSampler { samples: None };
        };
        let samples = Arc::new(Mutex::new(VecDeque::with_capacity(SAMPLES)));
        let ring = Arc::downgrade(&samples);
        let take = move |ring: &Mutex<VecDeque<Sample>>| {
            let counts = parse(&handle.render());
            let mut ring = ring.lock().expect("rate samples lock");
            if ring.len() == SAMPLES {
                ring.pop_front();
            }
            ring.push_back(Sample {
                at: Instant::now(),
                counts,
            });
        };
        take(&samples);
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(INTERVAL);
            tick.tick().await;
            loop {
                tick.tick().await;
                // The console is gone with its application: stop sampling.
                let Some(ring) = ring.upgrade() else { return };
                take(&ring);
            }
        });
        RateSampler {
            samples: Some(samples),
        }
    }

    /// Rates over the samples kept so far; `None` without metrics or before a second sample.
    pub fn rates(&self) -> Option<Rates> {
        let ring = self.samples.as_ref()?.lock().expect("rate samples lock");
        let (first, last) = (ring.front()?, ring.back()?);
        let window = last.at.duration_since(first.at);
        if window.is_zero() {
            return None;
        }
        let secs = window.as_secs_f64();
        let mut routes: Vec<(String, String, f64, f64)> = last
            .counts
            .0
            .iter()
            .map(|((method, route), (all, errors))| {
                let (a0, e0) = first
                    .counts
                    .0
                    .get(&(method.clone(), route.clone()))
                    .copied()
                    .unwrap_or_default();
                (
                    method.clone(),
                    route.clone(),
                    (all - a0).max(0.0) / secs,
                    (errors - e0).max(0.0) / secs,
                )
            })
            .filter(|r| r.2 > 0.0)
            .collect();
        routes.sort_by(|a, b| b.2.total_cmp(&a.2));
        let total = |c: &Counts| c.0.values().map(|v| v.0).sum::<f64>();
        let history = ring
            .iter()
            .zip(ring.iter().skip(1))
            .map(|(a, b)| {
                let dt = b.at.duration_since(a.at).as_secs_f64().max(1e-9);
                (
                    -last.at.duration_since(b.at).as_secs_f64(),
                    (total(&b.counts) - total(&a.counts)).max(0.0) / dt,
                )
            })
            .collect();
        Some(Rates {
            window,
            routes,
            history,
        })
    }

    pub fn recording(&self) -> bool {
        self.samples.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_are_summed_per_route_with_errors_apart() {
        let text = "# HELP x\n\
            http_requests_total{method=\"GET\",route=\"/v1/skills\",status=\"200\"} 10\n\
            http_requests_total{method=\"GET\",route=\"/v1/skills\",status=\"404\"} 2\n\
            http_requests_total{method=\"POST\",route=\"/v1/query\",status=\"503\"} 1\n\
            http_request_duration_seconds_count{method=\"GET\",route=\"/v1/skills\"} 12\n";
        let c = parse(text);
        assert_eq!(c.0[&("GET".into(), "/v1/skills".into())], (12.0, 2.0));
        assert_eq!(c.0[&("POST".into(), "/v1/query".into())], (1.0, 1.0));
        assert_eq!(c.0.len(), 2);
    }
}
