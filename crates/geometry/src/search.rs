//! Shortest paths on a weighted graph: Dijkstra (thesis Algorithm 1) and A* with an admissible
//! heuristic (Algorithm 2), on a binary heap, O((V + E) log V); Dijkstra is A* with h ≡ 0.
//!
//! Unlike code E.1 there is no iteration cap and no "1000 as infinity". Edges may be lazy
//! (existence checked before closing a node through them: `SearchSpace::edge_exists`), with
//! the same result as on the graph of existing edges. More: docs/geometry.md, "Search".

use crate::cancel::Cancel;
use crate::config_space::GeometryError;
use rumbo_math::Real;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// An edge out of a node, as reported by [`SearchSpace::successors`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Successor {
    /// The node the edge leads to.
    pub node: usize,
    /// The edge's cost (its length, m, for the visibility graph).
    pub cost: Real,
    /// Whether existence must be confirmed by [`SearchSpace::edge_exists`] first.
    pub lazy: bool,
}

/// A graph to search.
pub trait SearchSpace {
    /// Number of nodes (ids `0..node_count()`).
    fn node_count(&self) -> usize;
    /// Appends the edges out of `u` to `out`.
    fn successors(&self, u: usize, out: &mut Vec<Successor>);
    /// Confirms a lazy edge `u → v` (called at most once per popped lazy entry).
    fn edge_exists(&self, u: usize, v: usize) -> bool;
    /// An admissible, consistent estimate of the cost from `u` to the goal.
    fn heuristic(&self, u: usize) -> Real;
}

/// Which search to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Algorithm {
    /// Algorithm 1: uniform-cost search (h ≡ 0).
    Dijkstra,
    /// Algorithm 2: A* with the space's heuristic (Euclidean distance for the planner).
    AStar,
}

/// A shortest path found by [`search`].
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// Node ids from start to goal.
    pub path: Vec<usize>,
    /// Sum of edge costs along `path`.
    pub cost: Real,
    /// Number of nodes closed (moved to CERRADOS), including start and goal.
    pub expanded: usize,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    f: Real,
    g: Real,
    node: usize,
    parent: usize,
    lazy: bool,
}

impl PartialEq for Entry {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    /// Max-heap order: smallest f first, then largest g (deeper first on ties).
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.total_cmp(&self.f).then(self.g.total_cmp(&o.g))
    }
}

/// Runs Dijkstra (Algorithm 1) or A* (Algorithm 2) from `start` to `goal`. `None` if the
/// goal is unreachable.
pub fn search(
    space: &impl SearchSpace,
    start: usize,
    goal: usize,
    algorithm: Algorithm,
) -> Option<SearchResult> {
    search_until(space, start, goal, algorithm, &Cancel::never()).expect("never cancelled")
}

/// [`search`] until `cancel` is set (checked at every entry taken off the heap), then
/// [`GeometryError::Cancelled`].
pub fn search_until(
    space: &impl SearchSpace,
    start: usize,
    goal: usize,
    algorithm: Algorithm,
    cancel: &Cancel,
) -> Result<Option<SearchResult>, GeometryError> {
    let n = space.node_count();
    let h = |u: usize| match algorithm {
        Algorithm::Dijkstra => 0.0,
        Algorithm::AStar => space.heuristic(u),
    };
    let mut best: Vec<Real> = vec![Real::INFINITY; n]; // best confirmed g (an upper bound)
    let mut parent: Vec<usize> = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut heap = BinaryHeap::new();
    let mut succ = Vec::new();
    let mut expanded = 0;
    best[start] = 0.0;
    heap.push(Entry {
        f: h(start),
        g: 0.0,
        node: start,
        parent: usize::MAX,
        lazy: false,
    });
    while let Some(e) = heap.pop() {
        cancel.check()?;
        if closed[e.node] {
            continue;
        }
        if e.lazy {
            if !space.edge_exists(e.parent, e.node) {
                continue;
            }
        } else if e.g > best[e.node] {
            continue; // stale duplicate
        }
        closed[e.node] = true;
        parent[e.node] = e.parent;
        expanded += 1;
        if e.node == goal {
            let mut path = vec![goal];
            let mut u = goal;
            while parent[u] != usize::MAX {
                u = parent[u];
                path.push(u);
            }
            path.reverse();
            return Ok(Some(SearchResult {
                path,
                cost: e.g,
                expanded,
            }));
        }
        succ.clear();
        space.successors(e.node, &mut succ);
        for s in &succ {
            if closed[s.node] {
                continue;
            }
            let g = e.g + s.cost;
            if s.lazy {
                heap.push(Entry {
                    f: g + h(s.node),
                    g,
                    node: s.node,
                    parent: e.node,
                    lazy: true,
                });
            } else if g < best[s.node] {
                best[s.node] = g;
                heap.push(Entry {
                    f: g + h(s.node),
                    g,
                    node: s.node,
                    parent: e.node,
                    lazy: false,
                });
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Figure 1.9-like weighted graph with an explicit edge list.
    struct G {
        adj: Vec<Vec<(usize, Real, bool)>>,
        missing: Vec<(usize, usize)>,
        h: Vec<Real>,
    }

    impl SearchSpace for G {
        fn node_count(&self) -> usize {
            self.adj.len()
        }
        fn successors(&self, u: usize, out: &mut Vec<Successor>) {
            out.extend(self.adj[u].iter().map(|&(node, cost, lazy)| Successor {
                node,
                cost,
                lazy,
            }));
        }
        fn edge_exists(&self, u: usize, v: usize) -> bool {
            !self.missing.contains(&(u, v))
        }
        fn heuristic(&self, u: usize) -> Real {
            self.h[u]
        }
    }

    fn graph() -> G {
        // 0 -1- 1 -1- 3 ; 0 -4- 2 -1- 3 ; 0 -(lazy 0.5, missing)- 3 ; 1 -(lazy 0.5)- 3
        G {
            adj: vec![
                vec![(1, 1.0, false), (2, 4.0, false), (3, 0.5, true)],
                vec![(0, 1.0, false), (3, 1.0, false), (3, 0.6, true)],
                vec![(0, 4.0, false), (3, 1.0, false)],
                vec![(1, 1.0, false), (2, 1.0, false)],
            ],
            missing: vec![(0, 3)],
            h: vec![1.0, 0.5, 1.0, 0.0],
        }
    }

    #[test]
    fn dijkstra_and_a_star_agree_and_lazy_edges_are_checked() {
        let g = graph();
        for alg in [Algorithm::Dijkstra, Algorithm::AStar] {
            let r = search(&g, 0, 3, alg).unwrap();
            assert_eq!(r.path, vec![0, 1, 3]);
            assert_relative_eq!(r.cost, 1.6, epsilon = 1e-15);
            assert!(r.expanded >= 3);
        }
    }

    #[test]
    fn unreachable_goal_is_none() {
        let g = G {
            adj: vec![vec![(1, 1.0, false)], vec![(0, 1.0, false)], vec![]],
            missing: vec![],
            h: vec![0.0; 3],
        };
        assert_eq!(search(&g, 0, 2, Algorithm::Dijkstra), None);
        assert_eq!(search(&g, 0, 2, Algorithm::AStar), None);
    }
}
