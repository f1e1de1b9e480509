//! Elementary feedback loops by Johnson's algorithm, bounded in count and time.

use super::{Graph, Polarity};
use crate::model::VarId;
use std::collections::{BTreeSet, HashMap};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, PartialEq)]
pub struct Loop {
    /// The variables in order; the loop closes from the last back to the first.
    pub variables: Vec<VarId>,
    /// `links[i]` is the polarity of the link leaving `variables[i]`.
    pub links: Vec<Polarity>,
    pub polarity: Polarity,
}

/// What the search found, and whether a bound cut it short.
#[derive(Debug, Clone)]
pub struct Loops {
    pub loops: Vec<Loop>,
    pub truncated: Option<String>,
}

pub struct Bounds {
    pub max_loops: usize,
    pub max_time: Duration,
}

/// Every elementary circuit of `graph`, numbered shortest first then by names.
pub fn find(
    graph: &Graph,
    names: &dyn Fn(VarId) -> String,
    rotate_to: &dyn Fn(&[VarId]) -> usize,
    bounds: &Bounds,
) -> Loops {
    let index: HashMap<VarId, usize> = graph
        .nodes
        .iter()
        .enumerate()
        .map(|(i, &v)| (v, i))
        .collect();
    let n = graph.nodes.len();
    let mut adjacency: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    let mut polarity: HashMap<(usize, usize), Polarity> = HashMap::new();
    for l in &graph.links {
        if let (Some(&a), Some(&b)) = (index.get(&l.from), index.get(&l.to)) {
            adjacency[a].insert(b);
            polarity.insert((a, b), l.polarity);
        }
    }
    let started = Instant::now();
    let mut circuits: Vec<Vec<usize>> = Vec::new();
    let mut truncated = None;
    'starts: for s in 0..n {
        // Johnson: circuits whose least vertex is s, in the subgraph of vertices >= s.
        let mut blocked = vec![false; n];
        let mut blocked_by: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        let mut path = vec![s];
        // Iterative circuit search: a stack of (vertex, remaining successors, found any).
        let mut stack: Vec<(usize, Vec<usize>, bool)> =
            vec![(s, successors(&adjacency, s, s), false)];
        blocked[s] = true;
        while let Some((v, pending, found)) = stack.last_mut() {
            let v = *v;
            if let Some(w) = pending.pop() {
                if w == s {
                    circuits.push(path.clone());
                    *found = true;
                    if circuits.len() >= bounds.max_loops {
                        truncated =
                            Some(format!("stopped at {} loops (the bound)", bounds.max_loops));
                        break 'starts;
                    }
                    if started.elapsed() > bounds.max_time {
                        truncated = Some(format!(
                            "stopped after {:?} (the time bound)",
                            bounds.max_time
                        ));
                        break 'starts;
                    }
                } else if !blocked[w] {
                    blocked[w] = true;
                    path.push(w);
                    stack.push((w, successors(&adjacency, w, s), false));
                }
                continue;
            }
            let found = *found;
            stack.pop();
            path.pop();
            if found {
                unblock(v, &mut blocked, &mut blocked_by);
            } else {
                for w in successors(&adjacency, v, s) {
                    blocked_by[w].insert(v);
                }
            }
            if let Some((_, _, parent_found)) = stack.last_mut() {
                *parent_found |= found;
            }
        }
    }
    let mut loops: Vec<Loop> = circuits
        .into_iter()
        .map(|c| {
            let vars: Vec<VarId> = c.iter().map(|&i| graph.nodes[i]).collect();
            let shift = rotate_to(&vars);
            let mut idx = c.clone();
            idx.rotate_left(shift);
            let variables: Vec<VarId> = idx.iter().map(|&i| graph.nodes[i]).collect();
            let links: Vec<Polarity> = (0..idx.len())
                .map(|k| polarity[&(idx[k], idx[(k + 1) % idx.len()])])
                .collect();
            let polarity = Polarity::product(links.iter().copied());
            Loop {
                variables,
                links,
                polarity,
            }
        })
        .collect();
    loops.sort_by_key(|l| {
        (
            l.variables.len(),
            l.variables.iter().map(|&v| names(v)).collect::<Vec<_>>(),
        )
    });
    Loops { loops, truncated }
}

fn successors(adjacency: &[BTreeSet<usize>], v: usize, least: usize) -> Vec<usize> {
    adjacency[v]
        .iter()
        .copied()
        .filter(|&w| w >= least)
        .rev()
        .collect()
}

fn unblock(v: usize, blocked: &mut [bool], blocked_by: &mut [BTreeSet<usize>]) {
    let mut stack = vec![v];
    while let Some(u) = stack.pop() {
        if blocked[u] {
            blocked[u] = false;
            stack.extend(std::mem::take(&mut blocked_by[u]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::structure::Link;

    fn complete(n: usize) -> Graph {
        let links = (0..n)
            .flat_map(|a| (0..n).filter(move |&b| b != a).map(move |b| (a, b)))
            .map(|(from, to)| Link {
                from,
                to,
                polarity: Polarity::Positive,
            })
            .collect();
        Graph {
            nodes: (0..n).collect(),
            links,
        }
    }

    fn count(n: usize) -> usize {
        let bounds = Bounds {
            max_loops: 100_000,
            max_time: Duration::from_secs(10),
        };
        find(&complete(n), &|v| v.to_string(), &|_| 0, &bounds)
            .loops
            .len()
    }

    #[test]
    fn counts_the_circuits_of_complete_digraphs() {
        // Elementary circuits of the complete digraph on n vertices: sum over k >= 2 of
        // C(n, k) * (k - 1)!  -> 1, 5, 20, 84 for n = 2..5.
        assert_eq!([count(2), count(3), count(4), count(5)], [1, 5, 20, 84]);
    }

    #[test]
    fn stops_at_its_bound() {
        let bounds = Bounds {
            max_loops: 7,
            max_time: Duration::from_secs(10),
        };
        let found = find(&complete(5), &|v| v.to_string(), &|_| 0, &bounds);
        assert_eq!(found.loops.len(), 7);
        assert!(found.truncated.is_some());
    }
}
