//! No module of the product's crates depends, through others, on itself: the modules of each
//! crate form a graph without circles, so that one can be read (and changed) without the ones
//! that use it.
//!
//! How it is checked: a scan of the sources, not the compiler's name resolution. Each file is a
//! module (`foo.rs` and `foo/mod.rs` are `foo`; `lib.rs` and `main.rs` the crate root); test
//! modules (`tests.rs`, `tests/`, an inline `#[cfg(test)] mod tests { … }`) and comments are left
//! out. A module uses another where it names a path into it: `crate::a::b…`, `super::…` (from
//! where the file is), or a `use crate::{a, b::c}` group; the path is taken to the longest prefix
//! that is a module. A module's use of its own ancestors or descendants is not an edge (a parent
//! and the children it is made of are one part). What is left must have no cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

/// The source folders of the product's crates (the node's, the feeder's, the recording's; not
/// the test, fuzz and header-generator crates), from the workspace root.
const CRATES: [&str; 8] = [
    "nav-node/src",
    "nav-node/pipeline/src",
    "nav-node/ipc/src",
    "nav-node/msgs/src",
    "nav-node/stats/src",
    "nav-node/geometry/src",
    "recording/src",
    "sim-feeder/src",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a folder entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n != "tests") {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|e| e == "rs")
            && p.file_name().is_some_and(|n| n != "tests.rs")
        {
            out.push(p);
        }
    }
}

/// The module a file is, from its path under the crate's source folder.
fn module_of(root: &Path, file: &Path) -> Module {
    let rel = file.strip_prefix(root).expect("under the root");
    let mut parts: Module = rel
        .iter()
        .map(|c| c.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs");
    if !matches!(stem, "mod" | "lib" | "main") || !parts.is_empty() && stem != "mod" {
        parts.push(stem.to_string());
    }
    parts
}

/// The source without comments and without an inline test module at its end.
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests {") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The paths the code names from `prefix` on (`crate::a::b` gives `a::b`).
fn paths_after<'a>(code: &'a str, prefix: &str) -> Vec<(usize, &'a str)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find(prefix) {
        let start = from + i;
        from = start + prefix.len();
        if code[..start].chars().next_back().is_some_and(is_ident) {
            continue;
        }
        let rest = &code[from..];
        let end = rest
            .find(|c: char| !(is_ident(c) || c == ':'))
            .unwrap_or(rest.len());
        out.push((start, rest[..end].trim_end_matches(':')));
    }
    out
}

/// Every module path the code of module `m` names, as written (not yet cut to a module).
fn named(m: &Module, code: &str) -> Vec<Module> {
    let split = |p: &str| -> Module {
        p.split("::")
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect()
    };
    let mut out: Vec<Module> = paths_after(code, "crate::")
        .into_iter()
        .map(|(_, p)| split(p))
        .collect();
    for (start, p) in paths_after(code, "super::") {
        // count the `super::` before this one too (`super::super::x`)
        let mut up = 1;
        let mut before = &code[..start];
        while let Some(b) = before.strip_suffix("super::") {
            up += 1;
            before = b;
        }
        if before.ends_with("::") {
            continue; // counted from the first `super::` of the chain
        }
        let mut base: Module = m[..m.len().saturating_sub(up)].to_vec();
        let mut rest = split(p);
        while rest.first().is_some_and(|s| s == "super") {
            rest.remove(0);
            base.pop();
        }
        base.extend(rest);
        out.push(base);
    }
    // `use crate::{a, b::c};`
    let mut from = 0;
    while let Some(i) = code[from..].find("use crate::{") {
        let start = from + i + "use crate::{".len();
        let end = start + code[start..].find("};").unwrap_or(0);
        from = end.max(start);
        for part in code[start..end].split(',') {
            let head = part
                .split('{')
                .next()
                .unwrap_or("")
                .trim()
                .trim_end_matches(':');
            if !head.is_empty() {
                out.push(split(head));
            }
        }
    }
    out
}

/// The module graph of the crate in `root`: module → the modules it uses.
fn graph(root: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mut files = Vec::new();
    rust_files(root, &mut files);
    let sources: Vec<(Module, String)> = files
        .iter()
        .map(|f| {
            let text =
                std::fs::read_to_string(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            (module_of(root, f), code(&text))
        })
        .collect();
    let modules: BTreeSet<Module> = sources.iter().map(|(m, _)| m.clone()).collect();
    let mut g = BTreeMap::new();
    for (m, code) in &sources {
        let edges: &mut BTreeSet<Module> = g.entry(m.clone()).or_default();
        for path in named(m, code) {
            let Some(target) = (1..=path.len())
                .rev()
                .map(|k| path[..k].to_vec())
                .find(|p| modules.contains(p))
            else {
                continue;
            };
            let related = target.starts_with(m) || m.starts_with(&target);
            if !related {
                edges.insert(target);
            }
        }
    }
    g
}

/// A cycle of `g`, as the modules along it, if there is one.
fn cycle(g: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        Open,
        Done,
    }
    fn visit(
        g: &BTreeMap<Module, BTreeSet<Module>>,
        m: &Module,
        state: &mut BTreeMap<Module, State>,
        stack: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        state.insert(m.clone(), State::Open);
        stack.push(m.clone());
        for n in g.get(m).into_iter().flatten() {
            match state.get(n) {
                Some(State::Open) => {
                    let from = stack.iter().position(|s| s == n).expect("on the stack");
                    let mut c = stack[from..].to_vec();
                    c.push(n.clone());
                    return Some(c);
                }
                Some(State::Done) => {}
                None => {
                    if let Some(c) = visit(g, n, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(m.clone(), State::Done);
        None
    }
    let mut state = BTreeMap::new();
    for m in g.keys() {
        if !state.contains_key(m)
            && let Some(c) = visit(g, m, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

fn show(c: &[Module]) -> String {
    c.iter()
        .map(|m| {
            if m.is_empty() {
                "crate".to_string()
            } else {
                m.join("::")
            }
        })
        .collect::<Vec<_>>()
        .join(" → ")
}

#[test]
fn no_crate_of_the_workspace_has_a_circle_among_its_modules() {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut found = Vec::new();
    for krate in CRATES {
        let g = graph(&workspace.join(krate));
        assert!(!g.is_empty(), "{krate}: no modules found");
        if let Some(c) = cycle(&g) {
            found.push(format!("{krate}: {}", show(&c)));
        }
    }
    assert!(found.is_empty(), "module circles:\n{}", found.join("\n"));
}

/// The scan finds a circle where there is one (two modules naming each other, through
/// `crate::` and through `super::`), and none between a parent and its children.
#[test]
fn the_scan_finds_a_circle_and_not_a_parent_s_use_of_its_children() {
    let dir = std::env::temp_dir().join(format!("nav_module_graph_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(
        dir.join("a/mod.rs"),
        "mod x;\nuse x::Y;\n// crate::b::Z in a comment\n",
    )
    .unwrap();
    std::fs::write(dir.join("a/x.rs"), "use super::Q;\npub struct Y;\n").unwrap();
    std::fs::write(dir.join("b.rs"), "pub struct Z;\n").unwrap();
    let g = graph(&dir);
    assert_eq!(g.len(), 4, "{g:?}");
    assert_eq!(cycle(&g), None, "{g:?}");
    std::fs::write(dir.join("b.rs"), "use crate::a::x::Y;\npub struct Z;\n").unwrap();
    std::fs::write(
        dir.join("a/x.rs"),
        "use super::super::b::Z;\npub struct Y;\n",
    )
    .unwrap();
    let c = cycle(&graph(&dir)).expect("a → b → a");
    assert_eq!(show(&c), "a::x → b → a::x", "{c:?}");
    // the same circle through a `use crate::{…}` group, beside a use of its own ancestor
    std::fs::write(dir.join("a/x.rs"), "use crate::{b::Z, a};\npub struct Y;\n").unwrap();
    let c = cycle(&graph(&dir)).expect("a::x → b → a::x");
    assert_eq!(show(&c), "a::x → b → a::x", "{c:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
