//! The markdown table, the target checks and the JSON document of a run.

use serde::Serialize;

use crate::peers::{PeerResult, Published};
use crate::rumbo::{InProcess, OverGrpc};
use crate::stats::rel_diff;

/// Path lengths must agree to this relative difference.
pub(crate) const LENGTH_TOL: f64 = 1e-9;

/// Everything measured on one map.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct MapResult {
    pub map: String,
    pub obstacles: usize,
    pub vertices: usize,
    pub in_process: InProcess,
    pub grpc: OverGrpc,
    pub peers: Vec<PeerResult>,
    /// Published numbers of docs/benchmarks.md (not measured in this run).
    pub published: Vec<(String, Published)>,
    pub published_length: Option<f64>,
    /// Polyanya in process on the same polygons (point robot), unless skipped.
    pub polyanya: Option<crate::polyanya_peer::PolyanyaResult>,
}

impl MapResult {
    pub(crate) fn peer(&self, lib: &str) -> Option<&PeerResult> {
        self.peers.iter().find(|p| p.lib == lib)
    }

    fn published_of(&self, lib: &str) -> Option<Published> {
        self.published
            .iter()
            .find(|(l, _)| l == lib)
            .map(|(_, p)| *p)
    }

    /// rumbo's gRPC length against `other`.
    fn length_diff(&self, other: Option<f64>) -> Option<f64> {
        other.map(|o| rel_diff(self.grpc.length, o))
    }

    /// Every length comparison of this map: (what, relative difference).
    pub(crate) fn length_checks(&self) -> Vec<(String, f64)> {
        let mut out = vec![
            (
                "gRPC vs in-process".to_owned(),
                rel_diff(self.grpc.length, self.in_process.length),
            ),
            (
                "gRPC stored vs inline".to_owned(),
                rel_diff(self.grpc.length, self.grpc.length_stored),
            ),
        ];
        for p in &self.peers {
            if let Some(d) = self.length_diff(p.path_length) {
                out.push((format!("vs {} (measured)", p.lib), d));
            }
        }
        if let Some(d) = self.length_diff(self.published_length) {
            out.push(("vs published length".to_owned(), d));
        }
        out
    }

    /// extremitypathfinder's measured prepare+query over rumbo's gRPC first plan; `(ratio,
    /// is_lower_bound)`, a lower bound when the peer ran past its cap.
    pub(crate) fn speedup_measured(&self) -> Option<(f64, bool)> {
        let p = self.peer("extremitypathfinder")?;
        let rumbo = self.grpc.first_plan_s.median;
        match (p.status.as_str(), p.total_s, p.cap_s) {
            ("ok", Some(t), _) => Some((t / rumbo, false)),
            ("timeout", _, Some(cap)) => Some((cap / rumbo, true)),
            _ => None,
        }
    }

    pub(crate) fn speedup_published(&self) -> Option<f64> {
        self.published_of("extremitypathfinder")
            .map(|p| p.total_s() / self.grpc.first_plan_s.median)
    }
}

/// `v` seconds with three significant digits in µs, ms or s.
pub(crate) fn secs(v: f64) -> String {
    let (x, unit) = if v < 1e-3 {
        (v * 1e6, "µs")
    } else if v < 1.0 {
        (v * 1e3, "ms")
    } else {
        (v, "s")
    };
    let decimals = if x >= 100.0 {
        0
    } else if x >= 10.0 {
        1
    } else {
        2
    };
    format!("{x:.decimals$} {unit}")
}

fn times(v: f64) -> String {
    if v >= 10.0 {
        format!("{v:.0}×")
    } else {
        format!("{v:.1}×")
    }
}

fn rel(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(0.0) => "0".into(),
        Some(d) => format!("{d:.1e}"),
    }
}

fn peer_cell(p: Option<&PeerResult>) -> String {
    let Some(p) = p else { return "-".into() };
    match (p.status.as_str(), p.total_s) {
        ("ok", Some(t)) => format!("{} (x{})", secs(t), p.samples.len()),
        ("timeout", _) => match p.cap_s {
            Some(cap) => format!("> {} (cap)", secs(cap)),
            None => "timeout".into(),
        },
        (status, _) => status.to_owned(),
    }
}

/// The table, one row per map.
pub(crate) fn table(results: &[MapResult]) -> String {
    let mut out = String::new();
    out.push_str(
        "| map | vertices | nodes | edges | rumbo first plan, in-process | rumbo first plan, gRPC | \
         rumbo repeated plan, gRPC (median / p99) | extremitypathfinder prepare+query (measured) | \
         pyvisgraph build+query (measured) | speed-up vs extremitypathfinder (measured) | \
         extremitypathfinder prepare+query (published, not measured) | speed-up vs published | \
         rel. Δlength vs extremitypathfinder | vs pyvisgraph | vs published length |\n",
    );
    out.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in results {
        let speedup = match r.speedup_measured() {
            Some((v, false)) => times(v),
            Some((v, true)) => format!("> {}", times(v)),
            None => "-".into(),
        };
        let published = r
            .published_of("extremitypathfinder")
            .map_or("-".into(), |p| format!("{} (published)", secs(p.total_s())));
        let length_of = |lib: &str| r.length_diff(r.peer(lib).and_then(|p| p.path_length));
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} / {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.map,
            r.vertices,
            r.in_process.nodes,
            r.in_process.edges,
            secs(r.in_process.first_plan_s.median),
            secs(r.grpc.first_plan_s.median),
            secs(r.grpc.repeated_plan_s.median),
            secs(r.grpc.repeated_plan_s.p99),
            peer_cell(r.peer("extremitypathfinder")),
            peer_cell(r.peer("pyvisgraph")),
            speedup,
            published,
            r.speedup_published().map_or("-".into(), times),
            rel(length_of("extremitypathfinder")),
            rel(length_of("pyvisgraph")),
            rel(r.length_diff(r.published_length)),
        ));
    }
    out
}

/// rumbo against Polyanya (issue #21): first plan (rumbo over gRPC with the map inline,
/// Polyanya in process from the polygons), repeated plan (rumbo over gRPC on the stored
/// map asking for the path only, as Polyanya answers; Polyanya's path on its baked mesh
/// plus one RPC round trip `rtt_s`), lengths.
pub(crate) fn polyanya_table(results: &[MapResult], rtt_s: f64) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "| map | vertices | rumbo first plan, gRPC inline | polyanya triangulation + mesh + bake + first path, in process | rumbo / polyanya | rumbo repeated plan (path only), gRPC | polyanya repeated path + one RPC round trip ({}) | rumbo / polyanya | polyanya mesh polygons | rel. Δlength |\n",
        secs(rtt_s)
    ));
    out.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in results {
        let Some(p) = &r.polyanya else { continue };
        let first = r.grpc.first_plan_s.median;
        let repeated = p.repeated_plan_s.median + rtt_s;
        out.push_str(&format!(
            "| {} | {} | {} | {} | {:.1}× | {} | {} | {:.2}× | {} | {:.1e} |\n",
            r.map,
            r.vertices,
            secs(first),
            secs(p.first_plan_s.median),
            first / p.first_plan_s.median,
            secs(r.grpc.repeated_path_only_s.median),
            secs(repeated),
            r.grpc.repeated_path_only_s.median / repeated,
            p.polygons,
            rel_diff(r.grpc.length, p.length),
        ));
    }
    out
}

/// Where the time goes: the server's own build and search times and the sample counts.
pub(crate) fn details(results: &[MapResult]) -> String {
    let mut out = String::new();
    out.push_str(
        "| map | in-process build | in-process repeated plan | gRPC first: server build / search | \
         gRPC repeated: server search | gRPC repeated inline (cache hit by content) | response size / prost encode+decode | PutMap | expanded | samples (first in-proc / first gRPC / repeated gRPC) | \
         extremitypathfinder graph nodes / edges |\n",
    );
    out.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in results {
        let epf = r
            .peer("extremitypathfinder")
            .and_then(|p| Some(format!("{} / {}", p.graph_nodes?, p.graph_edges?)))
            .unwrap_or_else(|| "-".into());
        out.push_str(&format!(
            "| {} | {} | {} | {} / {} | {} | {} | {:.1} kB / {} | {} | {} | {} / {} / {} | {} |\n",
            r.map,
            secs(r.in_process.build_s.median),
            secs(r.in_process.repeated_plan_s.median),
            secs(r.grpc.first_server_build_s.median),
            secs(r.grpc.first_server_search_s.median),
            secs(r.grpc.repeated_server_search_s.median),
            secs(r.grpc.repeated_inline_plan_s.median),
            r.grpc.response_bytes as f64 / 1e3,
            secs(r.grpc.response_codec_s.median),
            secs(r.grpc.put_map_s),
            r.in_process.expanded,
            r.in_process.first_plan_s.n,
            r.grpc.first_plan_s.n,
            r.grpc.repeated_plan_s.n,
            epf,
        ));
    }
    out
}

fn verdict(ok: bool) -> &'static str {
    if ok { "met" } else { "NOT met" }
}

/// The targets, checked against this run.
pub(crate) fn targets(results: &[MapResult]) -> String {
    let mut out = String::from("Targets (issue #3):\n");
    for r in results
        .iter()
        .filter(|r| r.obstacles == 200 || r.obstacles == 1000)
    {
        let measured = match r.speedup_measured() {
            Some((v, false)) => format!("{} measured ({})", times(v), verdict(v >= 100.0)),
            Some((v, true)) => format!(
                "> {} measured (peer stopped at its cap: a lower bound{})",
                times(v),
                if v >= 100.0 { ", already met" } else { "" }
            ),
            None => "not measured".into(),
        };
        let published = r.speedup_published().map_or("-".into(), |v| {
            format!(
                "{} vs published ({}; ambition 1000×: {})",
                times(v),
                verdict(v >= 100.0),
                verdict(v >= 1000.0)
            )
        });
        out.push_str(&format!(
            "- first plan over gRPC ≥ 100× faster than extremitypathfinder on {}: {measured}; {published}\n",
            r.map
        ));
    }
    let mut worst = ("none".to_owned(), 0.0f64);
    let mut compared = 0;
    for r in results {
        for (what, d) in r.length_checks() {
            compared += 1;
            if d > worst.1 || d.is_nan() {
                worst = (format!("{} {what}", r.map), d);
            }
        }
    }
    out.push_str(&format!(
        "- same length to {LENGTH_TOL:e}: largest relative difference {} ({}) over {compared} comparisons: {}\n",
        rel(Some(worst.1)),
        worst.0,
        verdict(worst.1 <= LENGTH_TOL)
    ));
    for r in results.iter().filter(|r| r.obstacles == 1000) {
        let s = &r.grpc.repeated_plan_s;
        out.push_str(&format!(
            "- repeated plan on the stored {} over gRPC under 1 ms: median {}, p99 {} (n = {}, all cache hits: {}): {}\n",
            r.map,
            secs(s.median),
            secs(s.p99),
            s.n,
            r.grpc.repeated_all_cache_hits,
            verdict(s.median < 1e-3)
        ));
        let p = &r.grpc.repeated_path_only_s;
        out.push_str(&format!(
            "- the same asking for the path only (omit_inflated_obstacles): median {}, p99 {} (n = {}): {}\n",
            secs(p.median),
            secs(p.p99),
            p.n,
            verdict(p.median < 1e-3)
        ));
    }
    if let Some(r) = results.iter().find(|r| r.map == "thesis") {
        out.push_str(&format!(
            "- thesis map over gRPC under 200 µs (median): first plan with the inline map {} ({}), \
             repeated plan on the stored map {} ({})\n",
            secs(r.grpc.first_plan_s.median),
            verdict(r.grpc.first_plan_s.median < 200e-6),
            secs(r.grpc.repeated_plan_s.median),
            verdict(r.grpc.repeated_plan_s.median < 200e-6),
        ));
    }
    out
}
