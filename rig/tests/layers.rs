//! The crate's modules import each other without a circle (issue 37): no
//! two modules reach each other, directly or through others, at the level
//! of files nor at the level of the layers (`link`, `host`, `virtual`, ...).
//! Read from the sources: every `use crate::...` and `use super::...`
//! line, and every `crate::...` path written out in the code, is an edge
//! from the file it is in to the module it names. And the modules are
//! private: `lib.rs` declares no `pub mod`, the API is its `pub use`s.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module's path inside the crate, `[]` for the root.
type Module = Vec<String>;

/// The module a source file is: `src/a/b.rs` and `src/a/b/mod.rs` are `a::b`.
fn module_of(src: &Path, file: &Path) -> Module {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string()).collect();
    if matches!(parts.last().map(String::as_str), Some("mod") | Some("lib")) {
        parts.pop();
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") && p.file_name().is_some_and(|n| n != "main.rs") {
            out.push(p);
        }
    }
}

/// The code of a file without its comments (line comments, doc comments).
fn code_lines(text: &str) -> Vec<String> {
    text.lines().map(|l| l.split("//").next().unwrap_or("").to_string()).collect()
}

/// `a::{b::C, d}` written out: `a::b::C`, `a::d` (nested braces too).
fn expand(tree: &str) -> Vec<String> {
    let tree: String = tree.chars().filter(|c| !c.is_whitespace()).collect();
    let Some(open) = tree.find('{') else { return vec![tree] };
    let prefix = &tree[..open];
    let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
    let (mut depth, mut start, mut parts) = (0, 0, Vec::new());
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    parts.into_iter().filter(|p| !p.is_empty()).flat_map(|p| expand(&format!("{prefix}{p}"))).collect()
}

/// The paths a file names: its `use` trees and the `crate::` paths in its code.
fn named_paths(code: &[String]) -> Vec<String> {
    let joined = code.join("\n");
    let mut out = Vec::new();
    let mut rest = joined.as_str();
    while let Some(i) = rest.find("use ") {
        let before_ok = i == 0 || !rest.as_bytes()[i - 1].is_ascii_alphanumeric() && rest.as_bytes()[i - 1] != b'_';
        let tail = &rest[i + 4..];
        let end = tail.find(';').unwrap_or(tail.len());
        if before_ok && (tail.starts_with("crate::") || tail.starts_with("super::")) {
            out.extend(expand(&tail[..end]));
        }
        rest = &rest[i + 4..];
    }
    for line in code.iter().filter(|l| !l.trim_start().starts_with("use ") && !l.trim_start().starts_with("pub use ")) {
        let mut s = line.as_str();
        while let Some(i) = s.find("crate::") {
            let path: String = s[i..].chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':' || *c == '#').collect();
            out.push(path);
            s = &s[i + 7..];
        }
    }
    out
}

/// The module `path` (from module `from`) points into: its longest prefix that is a module.
fn target(path: &str, from: &Module, modules: &BTreeSet<Module>) -> Option<Module> {
    let mut parts: Vec<String> = path.split("::").filter(|p| !p.is_empty()).map(|p| p.trim_start_matches("r#").to_string()).collect();
    let mut base: Module = match parts.first().map(String::as_str) {
        Some("crate") => vec![],
        Some("super") => from[..from.len().saturating_sub(1)].to_vec(),
        _ => return None,
    };
    parts.remove(0);
    let mut best = None;
    for p in parts {
        base.push(p);
        if modules.contains(&base) {
            best = Some(base.clone());
        }
    }
    best
}

/// Each module's imports, by file.
fn graph(src: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<Module> = files.iter().map(|f| module_of(src, f)).collect();
    let mut g = BTreeMap::new();
    for f in &files {
        let from = module_of(src, f);
        let code = code_lines(&std::fs::read_to_string(f).unwrap());
        let to: BTreeSet<Module> = named_paths(&code).iter().filter_map(|p| target(p, &from, &modules)).filter(|t| *t != from).collect();
        g.insert(from, to);
    }
    g
}

/// A circle in `g`, if there is one (depth-first search).
fn find_cycle<N: Ord + Clone>(g: &BTreeMap<N, BTreeSet<N>>) -> Option<Vec<N>> {
    fn visit<N: Ord + Clone>(n: &N, g: &BTreeMap<N, BTreeSet<N>>, state: &mut BTreeMap<N, u8>, stack: &mut Vec<N>) -> Option<Vec<N>> {
        match state.get(n) {
            Some(1) => {
                let at = stack.iter().position(|m| m == n).unwrap();
                let mut c = stack[at..].to_vec();
                c.push(n.clone());
                return Some(c);
            }
            Some(_) => return None,
            None => {}
        }
        state.insert(n.clone(), 1);
        stack.push(n.clone());
        for m in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, g, state, stack) {
                return Some(c);
            }
        }
        stack.pop();
        state.insert(n.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    g.keys().find_map(|n| visit(n, g, &mut state, &mut Vec::new()))
}

/// The same graph between the crate's top-level modules (its layers).
fn layers(g: &BTreeMap<Module, BTreeSet<Module>>) -> BTreeMap<String, BTreeSet<String>> {
    let top = |m: &Module| m.first().cloned().unwrap_or_else(|| "lib".into());
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, tos) in g {
        let e = out.entry(top(from)).or_default();
        e.extend(tos.iter().map(top).filter(|t| *t != top(from)));
    }
    out
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn show(c: &[impl std::fmt::Debug]) -> String {
    c.iter().map(|m| format!("{m:?}")).collect::<Vec<_>>().join(" -> ")
}

#[test]
fn no_module_imports_another_that_imports_it_back() {
    let g = graph(&src());
    assert!(g.len() > 30, "read only {} modules", g.len());
    // The root re-exports; nothing below it may go through it.
    let via_root: Vec<_> = g.iter().filter(|(m, to)| !m.is_empty() && to.contains(&vec![])).map(|(m, _)| m.join("::")).collect();
    assert!(via_root.is_empty(), "these modules import through the crate root (name the defining module): {via_root:?}");
    if let Some(c) = find_cycle(&g) {
        panic!("modules import each other: {}", show(&c));
    }
    let l = layers(&g);
    if let Some(c) = find_cycle(&l) {
        panic!("layers import each other: {}", show(&c));
    }
    // The layering the crate documents: the link layer and the virtual rig
    // know nothing of the host; only `address` composes real and virtual.
    for low in ["link", "virtual", "log", "policy", "error", "check", "timing", "stage", "model", "convert"] {
        assert!(!l[low].contains("host"), "{low} imports the host loop");
        assert!(!l[low].contains("address"), "{low} imports address");
    }
    assert!(!l["host"].contains("virtual"), "the host loop imports the virtual rig");
    // (The root and the command line above every layer compose what they like; nothing imports them.)
    let users_of_virtual: Vec<_> = l.iter().filter(|(m, to)| to.contains("virtual") && *m != "lib" && *m != "cli").map(|(m, _)| m.clone()).collect();
    let users_of_cli: Vec<_> = l.iter().filter(|(m, to)| to.contains("cli") && *m != "lib").map(|(m, _)| m.clone()).collect();
    assert!(users_of_cli.is_empty(), "{users_of_cli:?} import the command line");
    assert_eq!(users_of_virtual, vec!["address".to_string()], "only address composes the virtual rig");
}

#[test]
fn the_modules_are_private_and_the_api_is_re_exported() {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let public: Vec<_> = lib.lines().filter(|l| l.trim_start().starts_with("pub mod")).collect();
    assert!(public.is_empty(), "lib.rs declares public modules: {public:?}");
    assert!(lib.lines().filter(|l| l.starts_with("pub use crate::")).count() > 20);
}

#[test]
fn the_check_finds_a_circle_when_there_is_one() {
    // The checker itself: a circle through three files, and one through `super::`.
    let m = |s: &str| s.split("::").map(String::from).collect::<Module>();
    let modules: BTreeSet<Module> = ["a", "a::x", "a::y", "b"].iter().map(|s| m(s)).collect();
    let code = |s: &str| code_lines(s);
    let edges = |from: &str, text: &str| -> BTreeSet<Module> {
        named_paths(&code(text)).iter().filter_map(|p| target(p, &m(from), &modules)).collect()
    };
    let mut g = BTreeMap::new();
    g.insert(m("a::x"), edges("a::x", "use super::y::{Thing, other::More};\n"));
    g.insert(m("a::y"), edges("a::y", "fn f() { crate::b::go(); } // crate::a::x::not_this\n"));
    g.insert(m("b"), edges("b", "use crate::{a::x::X,\n    error::E};\n"));
    assert_eq!(g[&m("a::x")], [m("a::y")].into_iter().collect());
    assert_eq!(g[&m("b")], [m("a::x")].into_iter().collect());
    let c = find_cycle(&g).expect("the circle a::x -> a::y -> b -> a::x");
    assert_eq!(c.len(), 4);
    g.insert(m("b"), BTreeSet::new());
    assert!(find_cycle(&g).is_none());
    assert!(find_cycle(&layers(&g)).is_none());
    // No circle between files, one between layers: a::x -> b -> a::y.
    g.insert(m("a::x"), edges("a::x", "use crate::b;\n"));
    g.insert(m("a::y"), BTreeSet::new());
    g.insert(m("b"), edges("b", "use crate::a::y::Y;\n"));
    assert!(find_cycle(&g).is_none());
    assert_eq!(find_cycle(&layers(&g)).map(|c| c.len()), Some(3), "a -> b -> a");
}
