//! Reading a service's Prometheus endpoint (`server.metrics_address`) in tests and
//! benchmarks: where it listens, one scrape, and the samples of a metric.

use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// The metrics address a service printed on stderr (`metrics on ADDR`), waiting up to
/// 10 s for the line; `stderr` reads the service's log so far.
pub async fn address(name: &str, stderr: impl Fn() -> String) -> String {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    loop {
        let log = stderr();
        if let Some(a) = log
            .lines()
            .find_map(|l| l.strip_prefix("metrics on ").map(|a| a.trim().to_owned()))
        {
            return a;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "{name} printed no `metrics on` line:\n{log}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// `GET /metrics` over plain HTTP/1.1: the status line, headers and body (checked to be
/// 200 and OpenMetrics text).
pub async fn scrape(address: &str) -> String {
    let mut s = tokio::net::TcpStream::connect(address).await.unwrap();
    s.write_all(b"GET /metrics HTTP/1.1\r\nhost: rumbo\r\nconnection: close\r\n\r\n")
        .await
        .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).await.unwrap();
    assert!(out.starts_with("HTTP/1.1 200"), "{address}: {out}");
    assert!(
        out.to_ascii_lowercase()
            .contains("content-type: application/openmetrics-text"),
        "{out}"
    );
    out
}

/// The sum of the samples named `name` whose labels include every `labels` pair.
pub fn value(text: &str, name: &str, labels: &[(&str, &str)]) -> f64 {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let (series, v) = l.rsplit_once(' ')?;
            let (n, rest) = series.split_once('{').unwrap_or((series, ""));
            (n == name
                && labels
                    .iter()
                    .all(|(k, v)| rest.contains(&format!("{k}=\"{v}\""))))
            .then(|| v.parse::<f64>().ok())
            .flatten()
        })
        .sum()
}

/// A histogram's cumulative buckets `(upper bound, count)`, in order, `+Inf` last.
pub fn buckets(text: &str, histogram: &str) -> Vec<(f64, f64)> {
    let prefix = format!("{histogram}_bucket{{le=\"");
    let mut out: Vec<(f64, f64)> = text
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix(&prefix)?;
            let (le, rest) = rest.split_once('"')?;
            let le = if le == "+Inf" {
                f64::INFINITY
            } else {
                le.parse().ok()?
            };
            Some((le, rest.rsplit(' ').next()?.parse().ok()?))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The share of a histogram's observations above `bound`, which must be one of its
/// bucket bounds; `None` without observations or without that bound.
pub fn share_above(buckets: &[(f64, f64)], bound: f64) -> Option<f64> {
    let total = buckets.last()?.1;
    let at = buckets.iter().find(|(le, _)| *le == bound)?.1;
    (total > 0.0).then(|| (total - at) / total)
}

/// The smallest bucket bound that holds at least `q` of a histogram's observations (an
/// upper bound of its q-quantile); `None` without observations.
pub fn quantile_bound(buckets: &[(f64, f64)], q: f64) -> Option<f64> {
    let total = buckets.last()?.1;
    if total <= 0.0 {
        return None;
    }
    buckets
        .iter()
        .find(|(_, n)| *n >= q * total)
        .map(|(le, _)| *le)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# TYPE h histogram\n\
        h_bucket{le=\"0.001\"} 50\n\
        h_bucket{le=\"0.005\"} 95\n\
        h_bucket{le=\"+Inf\"} 100\n\
        h_count 100\n\
        c_total{kind=\"a\",x=\"1\"} 2\n\
        c_total{kind=\"b\"} 3\n";

    #[test]
    fn histogram_buckets_shares_and_quantile_bounds() {
        let b = buckets(TEXT, "h");
        assert_eq!(
            b,
            vec![(0.001, 50.0), (0.005, 95.0), (f64::INFINITY, 100.0)]
        );
        assert_eq!(share_above(&b, 0.005), Some(0.05));
        assert_eq!(share_above(&b, 0.002), None, "not a bound");
        assert_eq!(quantile_bound(&b, 0.5), Some(0.001));
        assert_eq!(quantile_bound(&b, 0.9), Some(0.005));
        assert_eq!(quantile_bound(&b, 0.99), Some(f64::INFINITY));
        assert_eq!(quantile_bound(&[], 0.5), None);
    }

    #[test]
    fn values_sum_the_samples_with_the_labels() {
        assert_eq!(value(TEXT, "c_total", &[]), 5.0);
        assert_eq!(value(TEXT, "c_total", &[("kind", "a")]), 2.0);
        assert_eq!(value(TEXT, "h_count", &[]), 100.0);
        assert_eq!(value(TEXT, "missing", &[]), 0.0);
    }
}
