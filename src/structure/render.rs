//! The causal graph and its loops as text, Graphviz DOT and JSON.

use super::Graph;
use super::loops::Loops;
use crate::model::{Model, VarKind};
use std::fmt::Write;

fn quoted(s: &str) -> String {
    let mut out = String::from('"');
    for c in s.chars() {
        if c == '"' || c == '\\' {
            out.push('\\');
        }
        out.push(c);
    }
    out.push('"');
    out
}

pub fn graph_text(model: &Model, graph: &Graph) -> String {
    let mut out = String::new();
    for l in &graph.links {
        let _ = writeln!(
            out,
            "{} -> {} ({})",
            model.vars[l.from].name,
            model.vars[l.to].name,
            l.polarity.symbol()
        );
    }
    out
}

pub fn graph_dot(model: &Model, graph: &Graph, title: &str) -> String {
    let mut out = format!(
        "digraph {} {{\n  rankdir=LR;\n  node [fontname=\"sans-serif\"];\n",
        quoted(title)
    );
    for &v in &graph.nodes {
        let shape = match model.vars[v].kind {
            VarKind::Level => "box",
            VarKind::Aux => "ellipse",
            VarKind::Const => "plaintext",
        };
        let _ = writeln!(out, "  {} [shape={shape}];", quoted(&model.vars[v].name));
    }
    for l in &graph.links {
        let _ = writeln!(
            out,
            "  {} -> {} [label={}];",
            quoted(&model.vars[l.from].name),
            quoted(&model.vars[l.to].name),
            quoted(l.polarity.symbol())
        );
    }
    out.push_str("}\n");
    out
}

pub fn graph_json(model: &Model, graph: &Graph) -> String {
    let nodes: Vec<String> = graph
        .nodes
        .iter()
        .map(|&v| {
            format!(
                "{{\"name\":{},\"kind\":{}}}",
                quoted(&model.vars[v].name),
                quoted(model.vars[v].kind.describe())
            )
        })
        .collect();
    let links: Vec<String> = graph
        .links
        .iter()
        .map(|l| {
            format!(
                "{{\"from\":{},\"to\":{},\"polarity\":{}}}",
                quoted(&model.vars[l.from].name),
                quoted(&model.vars[l.to].name),
                quoted(l.polarity.symbol())
            )
        })
        .collect();
    format!(
        "{{\"nodes\":[{}],\"links\":[{}]}}\n",
        nodes.join(","),
        links.join(",")
    )
}

/// `FBL1.(-): DBETADT(+) => BETA(-) => DBETADT`, as the paper writes them.
pub fn loops_text(model: &Model, loops: &Loops) -> String {
    let mut out = String::new();
    for (k, l) in loops.loops.iter().enumerate() {
        let mut chain: Vec<String> = l
            .variables
            .iter()
            .zip(&l.links)
            .map(|(&v, p)| format!("{}({})", model.vars[v].name, p.symbol()))
            .collect();
        chain.push(model.vars[l.variables[0]].name.clone());
        let _ = writeln!(
            out,
            "FBL{}.({}): {}",
            k + 1,
            l.polarity.symbol(),
            chain.join(" => ")
        );
    }
    let _ = writeln!(out, "{} loops", loops.loops.len());
    if let Some(why) = &loops.truncated {
        let _ = writeln!(out, "incomplete: {why}");
    }
    out
}

pub fn loops_json(model: &Model, loops: &Loops) -> String {
    let items: Vec<String> = loops
        .loops
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let vars: Vec<String> = l
                .variables
                .iter()
                .map(|&v| quoted(&model.vars[v].name))
                .collect();
            let links: Vec<String> = l.links.iter().map(|p| quoted(p.symbol())).collect();
            format!(
                "{{\"number\":{},\"polarity\":{},\"length\":{},\"variables\":[{}],\"links\":[{}]}}",
                k + 1,
                quoted(l.polarity.symbol()),
                l.variables.len(),
                vars.join(","),
                links.join(",")
            )
        })
        .collect();
    let truncated = loops
        .truncated
        .as_deref()
        .map_or_else(|| "null".to_string(), quoted);
    format!(
        "{{\"loops\":[{}],\"truncated\":{truncated}}}\n",
        items.join(",")
    )
}
