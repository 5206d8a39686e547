//! The module map of `docs/architecture.md`, checked on the source tree.
//!
//! * No import cycle between files: every `crate::…`, `super::…` and
//!   `self::…` path in a file (outside comments, strings and its inline
//!   `#[cfg(test)]` module) is resolved to the file that defines the longest
//!   matching module prefix, and the graph of those edges must have no
//!   strongly connected component larger than one file. A `mod x;`
//!   declaration is not an import.
//! * The layering: the leaves (the plain data `tracks`, `camera`, `pose`,
//!   `lab`, `pulses`, `coeffs` among them) import no pipeline stage, `io`
//!   does not import `ingest` (it reads and writes the leaves' types),
//!   `ingest` and `fit` meet only in the pulse-table contract (`pulses`),
//!   nothing imports `cli`, and clap and anyhow live only in the CLI.
//! * No `src/` file over 800 lines.
//! * One chart module: no file outside `src/plot/` writes SVG.
//! * One name per concept: each public type name is defined once.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

/// Debts being paid (issue 13): each file-level cycle (its files, sorted)
/// and each long file still allowed. A debt that is paid must leave this
/// list, so that it cannot come back unnoticed.
const KNOWN_CYCLES: &[&[&str]] = &[];
const KNOWN_LONG_FILES: &[&str] = &[];

fn src_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            src_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a source file: `src/fit/lm.rs` → `[fit, lm]`,
/// `src/fit/mod.rs` → `[fit]`, `src/lib.rs` → `[]`.
fn module_of(root: &Path, file: &Path) -> Module {
    let rel = file.strip_prefix(root).unwrap().with_extension("");
    let mut parts: Module = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
    match parts.last().map(String::as_str) {
        Some("mod") | Some("lib") => {
            parts.pop();
        }
        Some("main") if parts.len() == 1 => parts = vec!["<main>".into()],
        _ => {}
    }
    parts
}

/// The code of a file without comments, string and char literals, and
/// without its inline test module.
fn code_of(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            let mut depth = 0;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if b[i] == b'r' && (b[i..].starts_with(b"r\"") || b[i..].starts_with(b"r#")) && !ident_before(b, i) {
            let hashes = b[i + 1..].iter().take_while(|c| **c == b'#').count();
            if b.get(i + 1 + hashes) != Some(&b'"') {
                out.push('r');
                i += 1;
                continue;
            }
            let close: Vec<u8> = std::iter::once(b'"').chain(std::iter::repeat_n(b'#', hashes)).collect();
            i += 2 + hashes;
            while i < b.len() && !b[i..].starts_with(&close) {
                i += 1;
            }
            i += close.len();
            out.push_str("\"\"");
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // A char literal such as ':' (lifetimes have no closing quote).
            i += 3;
        } else if b[i] == b'\'' && b.get(i + 1) == Some(&b'\\') {
            i += 2;
            while i < b.len() && b[i] != b'\'' {
                i += 1;
            }
            i += 1;
        } else {
            let ch = src[i..].chars().next().unwrap();
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    strip_inline_test_modules(&out)
}

/// The code without its inline `#[cfg(test)] mod NAME { … }` blocks (they
/// import `super`, which is no dependency of the module), wherever they stand;
/// the rest of the file, before and after them, is kept. Comments and string
/// contents are already gone, so the braces balance.
fn strip_inline_test_modules(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(k) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..k]);
        let after = &rest[k + "#[cfg(test)]".len()..];
        let item = after.trim_start();
        let header_end = item.find(['{', ';']).unwrap_or(item.len());
        let is_inline_mod = item.starts_with("mod ") && item[header_end..].starts_with('{');
        if !is_inline_mod {
            out.push_str("#[cfg(test)]");
            rest = after;
            continue;
        }
        let body = &item[header_end..];
        let mut depth = 0usize;
        let mut end = body.len();
        for (i, c) in body.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = i + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        rest = &body[end..];
    }
    out.push_str(rest);
    out
}

fn ident_before(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

/// Every path that starts with `crate`, `super` or `self`, with `use`
/// groups (`a::{b, c::d}`) expanded, as absolute module paths.
fn paths_in(code: &str, here: &Module) -> Vec<Module> {
    let toks = tokens(code);
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let t = toks[i].as_str();
        let starts = matches!(t, "crate" | "super" | "self")
            && (i == 0 || toks[i - 1] != "::")
            && toks.get(i + 1).map(String::as_str) == Some("::");
        if !starts {
            i += 1;
            continue;
        }
        let mut base: Module = match t {
            "crate" => Vec::new(),
            "super" => here[..here.len().saturating_sub(1)].to_vec(),
            _ => here.clone(),
        };
        i += 1;
        i = walk(&toks, i, &mut base, &mut out);
    }
    out
}

/// Follows `::name` segments from `toks[i]`, pushing the path (and, for a
/// brace group, each member's path) to `out`; returns the index after it.
fn walk(toks: &[String], mut i: usize, base: &mut Module, out: &mut Vec<Module>) -> usize {
    while i + 1 < toks.len() && toks[i] == "::" {
        let next = &toks[i + 1];
        if next == "{" {
            i += 2;
            loop {
                let mut member = base.clone();
                if toks.get(i).is_some_and(|t| is_ident(t)) {
                    if toks[i] != "self" {
                        if toks[i] == "super" {
                            member.pop();
                        } else {
                            member.push(toks[i].clone());
                        }
                    }
                    i += 1;
                    i = walk(toks, i, &mut member, out);
                    out.push(member);
                }
                while i < toks.len() && toks[i] != "," && toks[i] != "}" {
                    i += 1;
                }
                if i >= toks.len() || toks[i] == "}" {
                    return i + 1;
                }
                i += 1;
            }
        }
        if !is_ident(next) {
            break;
        }
        if next == "super" {
            base.pop();
        } else {
            base.push(next.clone());
        }
        i += 2;
    }
    out.push(base.clone());
    i
}

fn is_ident(t: &str) -> bool {
    t.chars().next().is_some_and(|c| c.is_alphabetic() || c == '_')
}

fn tokens(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut chars = code.char_indices().peekable();
    while let Some((k, c)) = chars.next() {
        if c.is_alphanumeric() || c == '_' {
            let mut end = k + c.len_utf8();
            while let Some(&(j, d)) = chars.peek() {
                if d.is_alphanumeric() || d == '_' {
                    end = j + d.len_utf8();
                    chars.next();
                } else {
                    break;
                }
            }
            out.push(code[k..end].to_string());
        } else if c == ':' && chars.peek().is_some_and(|&(_, d)| d == ':') {
            chars.next();
            out.push("::".into());
        } else if !c.is_whitespace() {
            out.push(c.to_string());
        }
    }
    out
}

struct Tree {
    files: BTreeMap<Module, PathBuf>,
    code: BTreeMap<Module, String>,
    edges: BTreeMap<Module, BTreeSet<Module>>,
}

fn tree() -> Tree {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut paths = Vec::new();
    src_files(&root, &mut paths);
    let files: BTreeMap<Module, PathBuf> = paths.iter().map(|p| (module_of(&root, p), p.clone())).collect();
    let mut code = BTreeMap::new();
    let mut edges = BTreeMap::new();
    for (m, p) in &files {
        let mut c = code_of(&std::fs::read_to_string(p).unwrap());
        // The binary's files name the library by its crate name.
        if matches!(m.first().map(String::as_str), Some("cli") | Some("<main>")) {
            c = c.replace("fitcoupling::", "crate::");
        }
        let mut to = BTreeSet::new();
        for path in paths_in(&c, m) {
            let target = (0..=path.len()).rev().map(|k| path[..k].to_vec()).find(|k| files.contains_key(k));
            if let Some(t) = target
                && &t != m
                && !t.is_empty()
            {
                to.insert(t);
            }
        }
        edges.insert(m.clone(), to);
        code.insert(m.clone(), c);
    }
    Tree { files, code, edges }
}

/// Strongly connected components with more than one file (Tarjan).
fn cycles(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Vec<Vec<Module>> {
    struct S<'a> {
        edges: &'a BTreeMap<Module, BTreeSet<Module>>,
        index: BTreeMap<&'a Module, usize>,
        low: BTreeMap<&'a Module, usize>,
        stack: Vec<&'a Module>,
        on: BTreeSet<&'a Module>,
        out: Vec<Vec<Module>>,
    }
    fn visit<'a>(s: &mut S<'a>, v: &'a Module) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on.insert(v);
        for w in &s.edges[v] {
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                s.out.push(comp);
            }
        }
    }
    let mut s = S {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

fn name(m: &Module) -> String {
    if m.is_empty() { "crate".into() } else { m.join("::") }
}

#[test]
fn the_checker_sees_paths_groups_and_cycles() {
    let here: Module = vec!["fit".into(), "lm".into()];
    let code = code_of(
        "use super::profile::{self, Interval};\nuse crate::{pulses::Field, io::{json, table::Table}};\n\
         // use crate::sim;\nlet s = \"crate::cli\";\nfn f() { crate::units::G0 }\n#[cfg(test)]\nmod tests { use crate::stability; fn g() { if true { crate::sim::x() } } }\n\
         fn after_tests() { crate::report::y() }\n#[cfg(test)]\nuse crate::plot;",
    );
    let got: BTreeSet<String> = paths_in(&code, &here).iter().map(name).collect();
    for want in [
        "fit::profile",
        "fit::profile::Interval",
        "pulses::Field",
        "io::json",
        "io::table::Table",
        "units::G0",
        "report::y",
        "plot",
    ] {
        assert!(got.contains(want), "{want} not in {got:?}");
    }
    for never in ["sim", "cli", "stability"] {
        assert!(!got.contains(never), "{never} in {got:?}");
    }
    let m = |s: &str| -> Module { s.split("::").map(String::from).collect() };
    let mut edges = BTreeMap::new();
    edges.insert(m("a"), BTreeSet::from([m("b")]));
    edges.insert(m("b"), BTreeSet::from([m("c")]));
    edges.insert(m("c"), BTreeSet::from([m("a")]));
    edges.insert(m("d"), BTreeSet::from([m("a")]));
    let c = cycles(&edges);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].len(), 3);
}

#[test]
fn no_import_cycle_between_files() {
    let t = tree();
    assert!(t.files.len() > 50, "found only {} source files", t.files.len());
    let mut found = cycles(&t.edges);
    let mut known: Vec<Vec<String>> = KNOWN_CYCLES.iter().map(|c| c.iter().map(|s| s.to_string()).collect()).collect();
    found.retain(|comp| {
        let mut names: Vec<String> = comp.iter().map(name).collect();
        names.sort();
        match known.iter().position(|k| *k == names) {
            Some(i) => {
                known.remove(i);
                false
            }
            None => true,
        }
    });
    assert!(known.is_empty(), "paid debts still listed in KNOWN_CYCLES: {known:?}");
    let text: Vec<String> = found
        .iter()
        .map(|comp| {
            let set: BTreeSet<&Module> = comp.iter().collect();
            let arrows: Vec<String> = comp
                .iter()
                .flat_map(|a| {
                    t.edges[a].iter().filter(|b| set.contains(b)).map(move |b| format!("{} → {}", name(a), name(b)))
                })
                .collect();
            arrows.join(", ")
        })
        .collect();
    assert!(found.is_empty(), "import cycles between files:\n{}", text.join("\n"));
}

#[test]
fn the_layers_point_one_way() {
    let t = tree();
    let top = |m: &Module| m.first().cloned().unwrap_or_default();
    // Which top-level modules each may import (docs/architecture.md).
    let forbidden: &[(&str, &[&str])] = &[
        ("units", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("geometry", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("coupling", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("pulses", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("tracks", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("craft", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("table", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("coeffs", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("camera", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("pose", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("lab", &["ingest", "fit", "stability", "sim", "io", "report", "plot", "cli", "campaign"]),
        ("ingest", &["fit", "stability", "sim", "report", "plot", "cli", "campaign"]),
        ("fit", &["ingest", "sim", "report", "plot", "cli", "campaign"]),
        ("stability", &["ingest", "sim", "report", "plot", "cli", "campaign"]),
        ("sim", &["report", "cli", "campaign"]),
        ("io", &["ingest", "fit", "stability", "sim", "report", "plot", "cli", "campaign"]),
        ("report", &["cli", "campaign"]),
        ("plot", &["ingest", "fit", "stability", "sim", "report", "cli", "campaign"]),
        ("campaign", &["cli"]),
    ];
    let mut bad = Vec::new();
    for (m, to) in &t.edges {
        let from = top(m);
        if from == "cli" || from == "<main>" {
            continue;
        }
        let deny = forbidden.iter().find(|(f, _)| *f == from).map(|(_, d)| *d).unwrap_or(&["cli"]);
        for target in to {
            if deny.contains(&top(target).as_str()) {
                bad.push(format!("{} imports {}", name(m), name(target)));
            }
        }
    }
    for (m, code) in &t.code {
        if matches!(top(m).as_str(), "cli" | "<main>") {
            continue;
        }
        for krate in ["clap", "anyhow", "indicatif"] {
            let toks = tokens(code);
            if toks.windows(2).any(|w| w[0] == krate && w[1] == "::") {
                bad.push(format!("{} uses {krate} (only the CLI may)", name(m)));
            }
        }
    }
    assert!(bad.is_empty(), "layering broken:\n{}", bad.join("\n"));
}

#[test]
fn no_source_file_over_800_lines() {
    let t = tree();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut long: Vec<(String, usize)> = t
        .files
        .values()
        .filter_map(|p| {
            let n = std::fs::read_to_string(p).unwrap().lines().count();
            let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
            (n > 800).then_some((rel, n))
        })
        .collect();
    long.sort();
    let paid: Vec<&&str> = KNOWN_LONG_FILES.iter().filter(|k| !long.iter().any(|(f, _)| f == *k)).collect();
    assert!(paid.is_empty(), "paid debts still listed in KNOWN_LONG_FILES: {paid:?}");
    long.retain(|(f, _)| !KNOWN_LONG_FILES.contains(&f.as_str()));
    let text: Vec<String> = long.iter().map(|(f, n)| format!("{f} ({n} lines)")).collect();
    assert!(long.is_empty(), "files over 800 lines:\n{}", text.join("\n"));
}

/// Prints the top-level module map of `docs/architecture.md`:
/// `cargo test --test it architecture::module_map -- --ignored --nocapture`.
#[test]
#[ignore = "prints the table for docs/architecture.md"]
fn module_map() {
    let t = tree();
    let top = |m: &Module| m.first().cloned().unwrap_or_else(|| "crate".into());
    let mut map: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, to) in &t.edges {
        let from = top(m);
        let entry = map.entry(from.clone()).or_default();
        for target in to {
            if top(target) != from {
                entry.insert(top(target));
            }
        }
    }
    println!("| module | imports (crate modules) |\n|---|---|");
    for (m, to) in &map {
        let list: Vec<String> = to.iter().map(|s| format!("`{s}`")).collect();
        println!("| `{m}` | {} |", if list.is_empty() { "—".into() } else { list.join(", ") });
    }
}

/// One chart module: SVG is written only under `src/plot/` (the report
/// inlines what `plot::svg::render` writes; the studies write it).
#[test]
fn only_plot_writes_svg() {
    let t = tree();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut writers: Vec<String> = t
        .files
        .values()
        .filter(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            text.contains("<svg") || text.contains("SVGBackend")
        })
        .map(|p| p.strip_prefix(&root).unwrap().to_string_lossy().into_owned())
        .filter(|rel| !rel.starts_with("plot/"))
        .collect();
    writers.sort();
    assert!(writers.is_empty(), "SVG written outside src/plot/: {writers:?}");
}

/// Type names still used for two different things (docs/conventions.md,
/// "One name per concept"): debts, each with its places. A name that becomes
/// unique must leave this list.
const KNOWN_SHARED_NAMES: &[&str] = &[];

/// One name per concept: a `pub struct`, `enum`, `type` or `trait` name is
/// defined once in `src/` (outside the CLI's per-command `Args`), so that an
/// import says which thing it is.
#[test]
fn each_public_type_name_is_defined_once() {
    let t = tree();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut places: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for p in t.files.values() {
        let rel = p.strip_prefix(&root).unwrap().to_string_lossy().into_owned();
        let code = code_of(&std::fs::read_to_string(p).unwrap());
        for line in code.lines() {
            let mut words = line.split_whitespace();
            if words.next() != Some("pub") {
                continue;
            }
            let Some("struct" | "enum" | "type" | "trait") = words.next() else { continue };
            let Some(name) = words.next() else { continue };
            let name: String = name.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if name == "Args" && rel.starts_with("cli/") {
                continue;
            }
            places.entry(name).or_default().push(rel.clone());
        }
    }
    let shared: BTreeMap<&String, &Vec<String>> = places.iter().filter(|(_, v)| v.len() > 1).collect();
    let paid: Vec<&&str> = KNOWN_SHARED_NAMES.iter().filter(|k| !shared.keys().any(|n| n == *k)).collect();
    assert!(paid.is_empty(), "names now unique, still listed in KNOWN_SHARED_NAMES: {paid:?}");
    let new: Vec<String> = shared
        .iter()
        .filter(|(n, _)| !KNOWN_SHARED_NAMES.contains(&n.as_str()))
        .map(|(n, v)| format!("{n}: {}", v.join(", ")))
        .collect();
    assert!(new.is_empty(), "type names defined more than once:\n{}", new.join("\n"));
}
