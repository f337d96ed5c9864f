//! The module map of ARCHITECTURE.md is the law of `src/`: each top-level
//! module imports only the modules its row lists, every module has a row
//! and every row a module; `src/ui` is egui code; clap stays in the CLI.
//! Imports are read from the source text: `crate::NAME`, `crate::{NAME, ..}`
//! and `super::` chains that climb to the crate root, outside comments.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The table of ARCHITECTURE.md: module -> modules it may import.
fn allowed() -> BTreeMap<String, BTreeSet<String>> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let mut map = BTreeMap::new();
    for line in text.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        assert_eq!(cells.len(), 3, "ARCHITECTURE.md row with {} cells: {line}", cells.len());
        let names = |cell: &str| -> BTreeSet<String> { cell.split(',').map(|s| s.trim().trim_matches('`').to_string()).filter(|s| !s.is_empty() && s != "—").collect() };
        let module = cells[0].trim_matches('`').to_string();
        assert!(map.insert(module.clone(), names(cells[2])).is_none(), "two rows for `{module}`");
    }
    map
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The source without `//` comments (doc comments name other modules in links).
fn code_of(text: &str) -> String {
    text.lines().map(|l| l.find("//").map_or(l, |i| &l[..i])).collect::<Vec<_>>().join("\n")
}

fn ident_at(s: &str) -> String {
    s.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect()
}

/// The comma-separated items of a `{ .. }` group at its own depth (nested
/// groups kept whole), up to the group's closing brace.
fn top_level_items(group: &str) -> Vec<&str> {
    let (mut depth, mut start, mut items) = (0usize, 0usize, Vec::new());
    for (i, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => {
                items.push(&group[start..i]);
                return items;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(&group[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items.push(&group[start..]);
    items
}

/// The top-level modules a file's code names.
fn imports_of(code: &str, module_depth: usize) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let before = code[..i].chars().last();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            out.extend(top_level_items(group).iter().map(|s| ident_at(s.trim())).filter(|s| !s.is_empty() && s != "self"));
        } else {
            out.insert(ident_at(rest));
        }
    }
    // `super::super::x` from a module `depth` levels down reaches the root.
    let supers = "super::".repeat(module_depth);
    for (i, _) in code.match_indices(&supers) {
        if code[..i].ends_with("super::") {
            continue;
        }
        // Only lowercase names: from inside an inline module (`mod tests`,
        // `mod simd`) the chain stops short of the root and names an item.
        let name = ident_at(&code[i + supers.len()..]);
        if name.starts_with(|c: char| c.is_ascii_lowercase()) && name != "super" {
            out.insert(name);
        }
    }
    out
}

/// (top-level module, depth of the file's module) of a file under `src/`.
fn module_of(rel: &Path) -> (String, usize) {
    let parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let top = parts[0].trim_end_matches(".rs").to_string();
    let depth = parts.len() - usize::from(parts.last().is_some_and(|f| f == "mod.rs"));
    (top, depth)
}

#[test]
fn every_module_imports_only_what_architecture_md_allows() {
    let allowed = allowed();
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut seen = BTreeSet::new();
    let mut bad = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let (top, depth) = module_of(rel);
        if top == "cli" || top == "main" || top == "lib" || top == "bin" {
            continue;
        }
        seen.insert(top.clone());
        let Some(may) = allowed.get(&top) else {
            bad.push(format!("src/{}: module `{top}` has no row in ARCHITECTURE.md", rel.display()));
            continue;
        };
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        for m in imports_of(&code, depth) {
            if m != top && !may.contains(&m) {
                bad.push(format!("src/{}: `{top}` imports `{m}`, which its row does not allow", rel.display()));
            }
        }
        if code.contains("use talkface::") {
            bad.push(format!("src/{}: the library names itself as `talkface::`", rel.display()));
        }
    }
    for m in allowed.keys().filter(|m| !seen.contains(*m)) {
        bad.push(format!("ARCHITECTURE.md: row `{m}` names no module of src/"));
    }
    for (m, may) in &allowed {
        for d in may.iter().filter(|d| !allowed.contains_key(*d)) {
            bad.push(format!("ARCHITECTURE.md: `{m}` may import `{d}`, which has no row"));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn ui_is_egui_code() {
    let mut files = Vec::new();
    rust_files(&root().join("src/ui"), &mut files);
    // The one exception: the app's persisted `State` (eframe storage) is
    // plain serde, yet it is the viewer's and nothing else's (house style:
    // eframe_template keeps it beside the app).
    let exempt = ["state.rs"];
    let not: Vec<String> = files
        .iter()
        .filter(|f| !exempt.iter().any(|e| f.ends_with(e)))
        .filter(|f| !std::fs::read_to_string(f).unwrap().contains("egui"))
        .map(|f| f.display().to_string())
        .collect();
    assert!(not.is_empty(), "files of src/ui without egui (move them into the core): {not:?}");
}

#[test]
fn clap_stays_in_the_cli() {
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let bad: Vec<String> = files
        .iter()
        .filter(|f| !(f.starts_with(src.join("cli")) || f.starts_with(src.join("bin")) || f.ends_with("main.rs")))
        .filter(|f| code_of(&std::fs::read_to_string(f).unwrap()).contains("clap"))
        .map(|f| f.display().to_string())
        .collect();
    assert!(bad.is_empty(), "clap used outside src/cli (the core's configs convert from the CLI's argument structs): {bad:?}");
}

#[test]
fn the_checker_sees_what_it_should() {
    // The parser itself, on made-up code, so that the checks above cannot
    // pass by reading nothing.
    let code = code_of("use crate::audio::Signal;\nuse crate::{model::{A, B}, eval, io::{self}};\n// crate::render in a comment\nlet x = super::super::mesh::CpuMesh::default();\nlet y = super::sibling::f();");
    assert_eq!(imports_of(&code, 2), ["audio", "eval", "io", "mesh", "model"].map(String::from).into_iter().collect());
    assert_eq!(module_of(Path::new("animate/rig/mod.rs")), ("animate".into(), 2));
    assert_eq!(module_of(Path::new("eval/stats.rs")), ("eval".into(), 2));
    assert!(allowed().get("ui").is_some_and(|m| m.contains("render")));
    assert!(allowed().get("model").is_some_and(|m| !m.contains("render") && !m.contains("ui")));
}
