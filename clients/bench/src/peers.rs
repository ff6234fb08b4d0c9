//! The peers measured in the same run (pyvisgraph 0.2.1 and extremitypathfinder 2.7.2, pure
//! Python), one Python process per (map, library) running `peers/peer_plan.py`, and the
//! numbers published by the peer baseline (docs/benchmarks.md, with their source).

use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::Result;
use serde::{Deserialize, Serialize};
use tokio::process::Command;

use crate::maps::BenchMap;

pub(crate) const LIBS: [&str; 2] = ["extremitypathfinder", "pyvisgraph"];

/// How to run the peers.
#[derive(Debug, Clone)]
pub(crate) struct PeerRunner {
    pub python: PathBuf,
    pub script: PathBuf,
    /// A small map built and queried before timing (imports and first calls).
    pub warmup_map: PathBuf,
    /// Seconds one build + query may take before the peer is recorded as "> cap".
    pub cap: f64,
    /// Most samples per peer; more than one only while a sample takes under 10 s.
    pub samples: usize,
}

/// One peer's measurement on one map.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct PeerResult {
    pub lib: String,
    /// `ok`, `timeout` (past the cap), `error` or `skipped`.
    pub status: String,
    /// Median over samples of build + first start→goal query (s).
    pub total_s: Option<f64>,
    pub build_s: Option<f64>,
    pub query_s: Option<f64>,
    #[serde(default)]
    pub samples: Vec<PeerSample>,
    pub path_length: Option<f64>,
    pub graph_nodes: Option<u64>,
    pub graph_edges: Option<u64>,
    pub cap_s: Option<f64>,
    pub note: Option<String>,
    /// Wall time of the whole worker process, imports and warm-up included (s).
    pub wall_s: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct PeerSample {
    pub build_s: f64,
    pub query_s: f64,
    pub total_s: f64,
}

impl PeerResult {
    fn failed(lib: &str, status: &str, note: String) -> PeerResult {
        PeerResult {
            lib: lib.to_owned(),
            status: status.to_owned(),
            total_s: None,
            build_s: None,
            query_s: None,
            samples: Vec::new(),
            path_length: None,
            graph_nodes: None,
            graph_edges: None,
            cap_s: None,
            note: Some(note),
            wall_s: None,
        }
    }

    pub(crate) fn skipped(lib: &str, why: &str) -> PeerResult {
        PeerResult::failed(lib, "skipped", why.to_owned())
    }
}

impl PeerRunner {
    /// Runs `lib` on `map` in a fresh single-threaded Python process. The worker stops its
    /// own sample at the cap (SIGALRM); the process is killed (by its handle) if it
    /// overruns that by far.
    pub(crate) async fn run(&self, lib: &str, map: &BenchMap) -> Result<PeerResult> {
        let started = Instant::now();
        let child = Command::new(&self.python)
            .arg("-B")
            .arg(&self.script)
            .arg("--lib")
            .arg(lib)
            .arg("--map")
            .arg(&map.path)
            .arg("--warmup")
            .arg(&self.warmup_map)
            .arg("--cap")
            .arg(self.cap.to_string())
            .arg("--samples")
            .arg(self.samples.to_string())
            .env("OMP_NUM_THREADS", "1")
            .env("OPENBLAS_NUM_THREADS", "1")
            .env("MKL_NUM_THREADS", "1")
            .env("NUMBA_NUM_THREADS", "1")
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .env("PYTHONHASHSEED", "0")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .kill_on_drop(true)
            .spawn()?;
        // Worst case: warm-up + samples under 10 s each + one capped sample.
        let hard = Duration::from_secs_f64(self.cap + 10.0 * self.samples as f64 + 120.0);
        let output = match tokio::time::timeout(hard, child.wait_with_output()).await {
            Ok(output) => output?,
            Err(_) => {
                // Dropping the future drops the child, which kill_on_drop kills.
                return Ok(PeerResult::failed(
                    lib,
                    "timeout",
                    format!("worker killed after {hard:?}"),
                ));
            }
        };
        let wall = started.elapsed().as_secs_f64();
        let stdout = String::from_utf8_lossy(&output.stdout);
        let line = stdout.lines().rev().find_map(|l| l.strip_prefix("RESULT "));
        let mut result = match (output.status.success(), line) {
            (true, Some(json)) => serde_json::from_str::<PeerResult>(json)?,
            _ => {
                let stderr = String::from_utf8_lossy(&output.stderr);
                let tail: String = stderr
                    .lines()
                    .rev()
                    .take(15)
                    .collect::<Vec<_>>()
                    .into_iter()
                    .rev()
                    .collect::<Vec<_>>()
                    .join("\n");
                PeerResult::failed(lib, "error", format!("{}: {tail}", output.status))
            }
        };
        result.wall_s = Some(wall);
        Ok(result)
    }
}

/// A peer's numbers as published in docs/benchmarks.md (main run, pure Python, and
/// for random_1000 the supplementary run without the cap): build s and first query ms.
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Published {
    pub build_s: f64,
    pub first_query_s: f64,
}

impl Published {
    pub(crate) fn total_s(&self) -> f64 {
        self.build_s + self.first_query_s
    }
}

/// The published (not measured here) numbers of `lib` on `map`.
pub(crate) fn published(lib: &str, map: &str) -> Option<Published> {
    let p = |build_s: f64, first_query_ms: f64| {
        Some(Published {
            build_s,
            first_query_s: first_query_ms * 1e-3,
        })
    };
    match (lib, map) {
        ("pyvisgraph", "thesis") => p(0.000373, 0.371),
        ("pyvisgraph", "random_10") => p(0.01344, 2.28),
        ("pyvisgraph", "random_50") => p(0.5685, 25.4),
        ("pyvisgraph", "random_200") => p(13.61, 279.0),
        ("pyvisgraph", "random_1000") => p(344.3, 1940.0),
        ("pyvisgraph", "maze_50") => p(0.4313, 14.2),
        ("pyvisgraph", "maze_200") => p(8.137, 78.2),
        ("extremitypathfinder", "thesis") => p(0.001332, 0.79),
        ("extremitypathfinder", "random_10") => p(0.02787, 2.7),
        ("extremitypathfinder", "random_50") => p(0.9556, 16.3),
        ("extremitypathfinder", "random_200") => p(16.18, 97.8),
        ("extremitypathfinder", "random_1000") => p(406.1, 1100.0),
        ("extremitypathfinder", "maze_50") => p(0.5484, 9.31),
        ("extremitypathfinder", "maze_200") => p(8.69, 40.3),
        _ => None,
    }
}

/// The full-precision start→goal lengths published in docs/benchmarks.md, which every
/// peer library and the brute-force reference matched to 4e-16.
pub(crate) fn published_length(map: &str) -> Option<f64> {
    match map {
        "thesis" => Some(2.2994373774267745),
        "random_10" => Some(40.03386075656788),
        "random_50" => Some(89.78225471378695),
        "random_200" => Some(179.75924499860946),
        "random_1000" => Some(402.26851806287885),
        "maze_50" => Some(63.835495967739355),
        "maze_200" => Some(135.04139091112899),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_worker_result_may_omit_every_figure_but_not_its_lib_and_status() {
        let r: PeerResult =
            serde_json::from_str(r#"{"lib": "pyvisgraph", "status": "timeout"}"#).unwrap();
        assert_eq!(
            (r.lib.as_str(), r.status.as_str()),
            ("pyvisgraph", "timeout")
        );
        assert!(r.samples.is_empty());
        let figures = [
            r.total_s,
            r.build_s,
            r.query_s,
            r.path_length,
            r.cap_s,
            r.wall_s,
        ];
        assert!(figures.iter().all(Option::is_none));
        assert!(r.graph_nodes.is_none() && r.graph_edges.is_none() && r.note.is_none());
        let null: PeerResult =
            serde_json::from_str(r#"{"lib": "x", "status": "ok", "total_s": null}"#).unwrap();
        assert!(null.total_s.is_none());
        assert!(serde_json::from_str::<PeerResult>(r#"{"lib": "x"}"#).is_err());
    }
}
