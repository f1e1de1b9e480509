//! Dependency ordering: depth-first topological sort that reports the cycle it finds.

use super::Ref;
use std::collections::HashMap;

#[derive(Clone, Copy, PartialEq)]
enum Mark {
    Active,
    Done,
}

/// Orders everything reachable from `roots` so that each node comes after its dependencies.
/// On a cycle, returns it as a path that starts and ends at the same node.
pub fn topological(
    roots: impl IntoIterator<Item = Ref>,
    deps: impl Fn(Ref) -> Vec<Ref>,
) -> Result<Vec<Ref>, Vec<Ref>> {
    let mut marks: HashMap<Ref, Mark> = HashMap::new();
    let mut order = Vec::new();
    for root in roots {
        if marks.contains_key(&root) {
            continue;
        }
        // Explicit stack so that long chains of equations cannot overflow the call stack.
        let mut stack: Vec<(Ref, Vec<Ref>)> = vec![(root, deps(root))];
        marks.insert(root, Mark::Active);
        while let Some((node, pending)) = stack.last_mut() {
            let node = *node;
            match pending.pop() {
                None => {
                    marks.insert(node, Mark::Done);
                    order.push(node);
                    stack.pop();
                }
                Some(next) => match marks.get(&next) {
                    Some(Mark::Done) => {}
                    Some(Mark::Active) => {
                        let from = stack.iter().position(|(n, _)| *n == next).unwrap_or(0);
                        let mut cycle: Vec<Ref> = stack[from..].iter().map(|(n, _)| *n).collect();
                        cycle.push(next);
                        return Err(cycle);
                    }
                    None => {
                        marks.insert(next, Mark::Active);
                        let mut next_deps = deps(next);
                        next_deps.reverse();
                        stack.push((next, next_deps));
                    }
                },
            }
        }
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(i: usize) -> Ref {
        Ref::Var(i)
    }

    #[test]
    fn dependencies_come_first() {
        // 0 uses 1, 1 uses 2
        let deps = |r: Ref| match r {
            Ref::Var(0) => vec![v(1)],
            Ref::Var(1) => vec![v(2)],
            _ => vec![],
        };
        assert_eq!(
            topological([v(0), v(1), v(2)], deps),
            Ok(vec![v(2), v(1), v(0)])
        );
    }

    #[test]
    fn cycles_are_returned_as_a_path() {
        let deps = |r: Ref| match r {
            Ref::Var(0) => vec![v(1)],
            Ref::Var(1) => vec![v(2)],
            Ref::Var(2) => vec![v(1)],
            _ => vec![],
        };
        assert_eq!(topological([v(0)], deps), Err(vec![v(1), v(2), v(1)]));
    }
}
