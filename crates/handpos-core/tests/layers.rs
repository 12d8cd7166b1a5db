//! The core's modules point down (issue 17, section 6): no module reaches up to the crate root
//! (`lib.rs`, which declares them all) for a re-exported name such as `crate::Real`, every
//! module imports only modules of lower layers than its own, as listed in `lib.rs`'s
//! "Layers" doc, and the module graph has no cycle.
//!
//! The graph is read from the sources: every `crate::...` path outside comments, in `use`
//! lines and in code, of every `src/*.rs`.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs;
use std::path::Path;

/// Module name -> source text, without comments, for every `src/*.rs` but `lib.rs`.
fn modules() -> BTreeMap<String, String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out = BTreeMap::new();
    for entry in fs::read_dir(&src).expect("src/ readable") {
        let path = entry.expect("dir entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("rs") {
            continue;
        }
        let name = path.file_stem().and_then(|s| s.to_str()).expect("utf-8 name").to_string();
        if name == "lib" {
            continue;
        }
        out.insert(name, strip_comments(&fs::read_to_string(&path).expect("source readable")));
    }
    assert!(out.len() > 10, "found only {:?} in {}", out.keys(), src.display());
    out
}

/// The text without `//` comments (doc comments included: their `crate::` links are not
/// dependencies). A `//` inside a string literal would cut the line short; the sources have
/// none before a `crate::` path.
fn strip_comments(text: &str) -> String {
    text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

fn is_ident(ch: char) -> bool {
    ch.is_ascii_alphanumeric() || ch == '_'
}

/// The first segments of every `crate::` path in `text`, a `crate::{a::x, b}` group giving
/// `a` and `b`.
fn crate_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("crate::") {
        let before = rest[..at].chars().next_back();
        rest = &rest[at + "crate::".len()..];
        if before.is_some_and(is_ident) {
            continue; // `some_crate::`
        }
        let tail = rest.trim_start();
        if let Some(group) = tail.strip_prefix('{') {
            // Split the group's top level at commas.
            let (mut depth, mut item, mut end) = (0usize, String::new(), group.len());
            for (i, ch) in group.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        end = i;
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(first_segment(&item));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                item.push(ch);
            }
            if !item.trim().is_empty() {
                out.push(first_segment(&item));
            }
            rest = &group[end..];
        } else {
            out.push(first_segment(tail));
        }
    }
    out
}

fn first_segment(path: &str) -> String {
    path.trim_start().chars().take_while(|&ch| is_ident(ch)).collect()
}

/// Module -> the modules it uses, and module -> the names it takes from the crate root.
#[allow(clippy::type_complexity)]
fn graph() -> (BTreeMap<String, BTreeSet<String>>, BTreeMap<String, BTreeSet<String>>) {
    let modules = modules();
    let mut edges = BTreeMap::new();
    let mut from_root = BTreeMap::new();
    for (name, text) in &modules {
        let mut uses = BTreeSet::new();
        let mut root = BTreeSet::new();
        for seg in crate_paths(text) {
            if modules.contains_key(&seg) {
                if seg != *name {
                    uses.insert(seg);
                }
            } else {
                root.insert(seg);
            }
        }
        edges.insert(name.clone(), uses);
        if !root.is_empty() {
            from_root.insert(name.clone(), root);
        }
    }
    (edges, from_root)
}

/// One shortest cycle through each strongly connected component of more than one module.
fn cycles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    // Reachability by breadth-first search; a graph of twenty nodes needs nothing cleverer.
    let path = |from: &str, to: &str| -> Option<Vec<String>> {
        let mut prev: BTreeMap<&str, &str> = BTreeMap::new();
        let mut queue = VecDeque::from([from]);
        while let Some(node) = queue.pop_front() {
            for next in edges.get(node).into_iter().flatten() {
                if next == to {
                    let mut path = vec![to.to_string(), node.to_string()];
                    let mut at = node;
                    while at != from {
                        at = prev[at];
                        path.push(at.to_string());
                    }
                    path.reverse();
                    return Some(path);
                }
                if next != from && !prev.contains_key(next.as_str()) {
                    prev.insert(next, node);
                    queue.push_back(next);
                }
            }
        }
        None
    };
    let mut seen: BTreeSet<String> = BTreeSet::new();
    let mut out = Vec::new();
    for start in edges.keys() {
        if seen.contains(start) {
            continue;
        }
        if let Some(cycle) = path(start, start) {
            // Everything on a cycle through `start` is in its component: report it once.
            for node in edges.keys() {
                if path(start, node).is_some() && path(node, start).is_some() {
                    seen.insert(node.clone());
                }
            }
            out.push(cycle);
        }
    }
    out
}

/// The layers `lib.rs` documents, bottom first: the backticked module names before the first
/// `:` of each `//! N. ` line of its "Layers" list.
fn documented_layers() -> Vec<Vec<String>> {
    let lib = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).expect("lib.rs readable");
    let mut layers = Vec::new();
    let mut in_list = false;
    for line in lib.lines() {
        let Some(doc) = line.strip_prefix("//!") else { continue };
        let doc = doc.trim();
        if doc.starts_with("Layers") {
            in_list = true;
            continue;
        }
        if !in_list {
            continue;
        }
        if doc.is_empty() && !layers.is_empty() {
            break; // the blank line that ends the list
        }
        let digits = doc.chars().take_while(char::is_ascii_digit).count();
        if digits == 0 || !doc[digits..].starts_with(". ") {
            continue; // the list's heading, or a layer's second line
        }
        let head = doc[digits + 2..].split(':').next().unwrap_or("");
        layers.push(head.split('`').skip(1).step_by(2).map(str::to_string).collect());
    }
    layers
}

#[test]
fn no_module_imports_from_the_crate_root() {
    let (_, from_root) = graph();
    let listing: Vec<String> = from_root.iter().map(|(m, names)| format!("{m}: crate::{{{}}}", names.iter().cloned().collect::<Vec<_>>().join(", "))).collect();
    assert!(
        from_root.is_empty(),
        "{} modules take names from the crate root instead of from their module \
         (`crate::real::Real`, `crate::error::finite`, ...):\n  {}",
        from_root.len(),
        listing.join("\n  ")
    );
}

#[test]
fn the_module_graph_has_no_cycle() {
    let (mut edges, from_root) = graph();
    // The crate root declares every module: a module that takes a name from it closes a cycle.
    let root = "crate root (lib.rs)".to_string();
    for m in from_root.keys() {
        edges.get_mut(m).expect("a module").insert(root.clone());
    }
    let modules: BTreeSet<String> = edges.keys().cloned().collect();
    edges.insert(root, modules);
    let found = cycles(&edges);
    let listing: Vec<String> = found.iter().map(|c| c.join(" -> ")).collect();
    assert!(found.is_empty(), "import cycles between the core's modules:\n  {}", listing.join("\n  "));
}

#[test]
fn every_import_points_to_a_lower_documented_layer() {
    let (edges, _) = graph();
    let layers = documented_layers();
    assert!(layers.len() > 2, "no \"Layers\" list (`//! 1. `module`, ...: ...`) found in lib.rs: {layers:?}");
    let mut layer_of = BTreeMap::new();
    for (i, layer) in layers.iter().enumerate() {
        for m in layer {
            assert!(edges.contains_key(m), "lib.rs's layer {} lists `{m}`, which is no module of src/", i + 1);
            assert!(layer_of.insert(m.clone(), i).is_none(), "lib.rs lists `{m}` in two layers");
        }
    }
    let missing: Vec<&String> = edges.keys().filter(|m| !layer_of.contains_key(*m)).collect();
    assert!(missing.is_empty(), "modules missing from lib.rs's layers: {missing:?}");
    let mut upward = Vec::new();
    for (m, uses) in &edges {
        for u in uses {
            if layer_of[u] >= layer_of[m] {
                upward.push(format!("{m} (layer {}) uses {u} (layer {})", layer_of[m] + 1, layer_of[u] + 1));
            }
        }
    }
    assert!(upward.is_empty(), "imports that do not point down the layers of lib.rs:\n  {}", upward.join("\n  "));
}

#[test]
fn lib_rs_only_declares_modules_and_re_exports() {
    let lib = strip_comments(&fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).expect("lib.rs readable"));
    let odd: Vec<&str> = lib
        .lines()
        .map(str::trim)
        .filter(|l| ["pub(crate)", "fn ", "struct ", "enum ", "trait ", "impl", "const ", "static "].iter().any(|k| l.starts_with(k) || l.contains(&format!(" {k}"))))
        .collect();
    assert!(odd.is_empty(), "lib.rs should only declare modules and re-export the public API; it has:\n  {}", odd.join("\n  "));
}

#[test]
fn the_parser_sees_groups_and_inline_paths() {
    // The reader above, checked on text whose answer is known.
    let text = strip_comments("use crate::{c, to_f64, Real};\nuse crate::error::{finite, Error};\n/// [`crate::Simulator`]\nfn f(x: &crate::ilos::IlosController<T>) { crate::error::positive(\"a\", x)?; }\nuse crate::{\n    real::Real,\n    vessel::{Vessel, VesselState},\n};\nuse other_crate::x;");
    assert_eq!(crate_paths(&text), ["c", "to_f64", "Real", "error", "ilos", "error", "real", "vessel"]);
    let edges: BTreeMap<String, BTreeSet<String>> = [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d"), ("d", "e"), ("e", "d")]
        .iter()
        .fold(BTreeMap::new(), |mut g, (x, y)| {
            g.entry(x.to_string()).or_default().insert(y.to_string());
            g.entry(y.to_string()).or_default();
            g
        });
    let found = cycles(&edges);
    assert_eq!(found, [vec!["a", "b", "c", "a"], vec!["d", "e", "d"]]);
}
