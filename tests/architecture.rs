//! The layer rule of ARCHITECTURE.md, enforced: a module of the library imports only the
//! layers below its own (and the shared `error`, `io`, `seeding`), and no modules import
//! each other in a circle. Every `crate::` path of a module counts — `use` lines and paths
//! written inline in the code alike — with re-exports followed to the module that defines
//! the name; comments and strings do not. Glob re-exports are refused, since they hide
//! where a name comes from. The binary (`main.rs`, `cli/`) sits above every layer.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module, by its path below the crate root (`["experiment", "layout", "scan"]`).
type Module = Vec<String>;

/// The layers, lowest first, with the layers each may import besides its own and the
/// shared modules.
const LAYERS: &[(&str, &[&str])] = &[
    ("sim", &[]),
    ("fuzzy", &[]),
    ("draw", &[]),
    ("env", &["sim", "fuzzy", "draw"]),
    ("agents", &["env"]),
    ("config", &["agents", "env", "fuzzy", "sim"]),
    ("store", &["config", "agents", "env", "fuzzy", "sim"]),
    ("experiment", &["store", "config", "agents", "env", "fuzzy", "sim", "draw"]),
    ("report", &["experiment", "store", "config", "agents", "env", "fuzzy", "sim", "draw"]),
    (
        "workflow",
        &["report", "experiment", "store", "config", "agents", "env", "fuzzy", "sim", "draw"],
    ),
];

/// The shared modules every layer may use, and what each of them may use.
const SHARED: &[(&str, &[&str])] = &[("error", &[]), ("io", &["error"]), ("seeding", &["error"])];

/// One `crate::` path of a module.
#[derive(Debug, Clone)]
struct Use {
    /// Its segments after `crate`.
    path: Vec<String>,
    /// The name it is re-exported as, when it is a `pub use`.
    reexport: Option<String>,
    /// The line it is on.
    line: usize,
}

/// The text of `source` with every comment, string and character literal blanked out (new
/// lines kept, so line numbers hold).
fn code_only(source: &str) -> String {
    let b: Vec<char> = source.chars().collect();
    let mut out = String::with_capacity(source.len());
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if c == 'r' && (next == Some('"') || next == Some('#')) && !ident_before(&b, i) {
            // A raw string: r"…", r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            let closes = |k: usize| b[k] == '"' && (1..=hashes).all(|h| b.get(k + h) == Some(&'#'));
            let end = (j + 1..b.len()).find(|&k| closes(k)).map_or(b.len(), |k| k + 1 + hashes);
            for &ch in &b[i..end] {
                out.push(blank(ch));
            }
            i = end;
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < b.len() && b[i] != '"' {
                let step = if b[i] == '\\' { 2 } else { 1 };
                for k in 0..step {
                    if let Some(&ch) = b.get(i + k) {
                        out.push(blank(ch));
                    }
                }
                i += step;
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' && is_char_literal(&b, i) {
            let end = if b[i + 1] == '\\' {
                (i + 3..b.len()).find(|&k| b[k] == '\'').unwrap_or(b.len() - 1)
            } else {
                i + 2
            };
            for &ch in &b[i..=end] {
                out.push(blank(ch));
            }
            i = end + 1;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn ident_before(b: &[char], i: usize) -> bool {
    i > 0 && (b[i - 1].is_alphanumeric() || b[i - 1] == '_')
}

/// Whether the `'` at `i` opens a character literal (`'a'`, `'\n'`), not a lifetime.
fn is_char_literal(b: &[char], i: usize) -> bool {
    matches!((b.get(i + 1), b.get(i + 2)), (Some('\\'), _) | (Some(_), Some('\'')))
}

/// Every `crate::` path of `code` (comments and strings blanked out), groups expanded.
fn crate_paths(code: &str) -> Vec<Use> {
    let chars: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(k) = find(&chars, i, "crate::") {
        i = k + "crate::".len();
        if k > 0 && (chars[k - 1].is_alphanumeric() || chars[k - 1] == '_') {
            continue;
        }
        let line = chars[..k].iter().filter(|&&c| c == '\n').count() + 1;
        let reexport = statement_start(&chars, k).starts_with("pub");
        let mut paths = Vec::new();
        i = parse_tree(&chars, i, Vec::new(), &mut paths);
        for (path, alias) in paths {
            let name = alias.or_else(|| path.last().cloned());
            out.push(Use { reexport: if reexport { name } else { None }, path, line });
        }
    }
    out
}

/// The start of the statement that `crate::` at `k` is in, trimmed: `pub use`, `use`, or
/// code.
fn statement_start(chars: &[char], k: usize) -> String {
    let start =
        chars[..k].iter().rposition(|&c| c == ';' || c == '{' || c == '}').map_or(0, |p| p + 1);
    chars[start..k].iter().collect::<String>().split_whitespace().collect::<Vec<_>>().join(" ")
}

fn find(chars: &[char], from: usize, needle: &str) -> Option<usize> {
    let n: Vec<char> = needle.chars().collect();
    (from..chars.len().saturating_sub(n.len() - 1)).find(|&k| chars[k..k + n.len()] == n[..])
}

fn skip_space(chars: &[char], mut i: usize) -> usize {
    while i < chars.len() && chars[i].is_whitespace() {
        i += 1;
    }
    i
}

fn ident(chars: &[char], i: usize) -> (String, usize) {
    let mut j = i;
    while j < chars.len() && (chars[j].is_alphanumeric() || chars[j] == '_') {
        j += 1;
    }
    (chars[i..j].iter().collect(), j)
}

/// Parse the path (or group) at `i` below `prefix`, pushing each full path with its alias;
/// the position after it.
fn parse_tree(
    chars: &[char],
    mut i: usize,
    mut prefix: Vec<String>,
    out: &mut Vec<(Vec<String>, Option<String>)>,
) -> usize {
    loop {
        i = skip_space(chars, i);
        if chars.get(i) == Some(&'{') {
            i += 1;
            loop {
                i = skip_space(chars, i);
                match chars.get(i) {
                    Some('}') => return i + 1,
                    Some(',') => i += 1,
                    None => return i,
                    _ => i = parse_tree(chars, i, prefix.clone(), out),
                }
            }
        }
        if chars.get(i) == Some(&'*') {
            out.push((prefix.iter().cloned().chain(["*".to_string()]).collect(), None));
            return i + 1;
        }
        let (name, j) = ident(chars, i);
        if name.is_empty() {
            out.push((prefix, None));
            return i;
        }
        i = j;
        let after = skip_space(chars, i);
        if chars.get(after) == Some(&':') && chars.get(after + 1) == Some(&':') {
            if name != "self" {
                prefix.push(name);
            }
            i = after + 2;
            continue;
        }
        if name != "self" {
            prefix.push(name);
        }
        let (word, k) = ident(chars, after);
        if word == "as" {
            let (alias, end) = ident(chars, skip_space(chars, k));
            out.push((prefix, Some(alias)));
            return end;
        }
        out.push((prefix, None));
        return i;
    }
}

/// The modules of the library under `src` (the binary left out), with their paths.
fn modules(src: &Path) -> BTreeMap<Module, PathBuf> {
    fn walk(src: &Path, dir: &Path, out: &mut BTreeMap<Module, PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(src, &path, out);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = path.strip_prefix(src).unwrap().with_extension("");
            let mut module: Module = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
            if module.last().is_some_and(|l| l == "mod" || l == "lib") {
                module.pop();
            }
            if module.first().is_some_and(|f| f == "main" || f == "cli") {
                continue;
            }
            out.insert(module, path);
        }
    }
    let mut out = BTreeMap::new();
    walk(src, src, &mut out);
    out
}

/// The relative re-exports of a module's children (`pub use child::{A, B};`), as paths.
fn child_reexports(module: &Module, code: &str, modules: &BTreeMap<Module, PathBuf>) -> Vec<Use> {
    let mut out = Vec::new();
    for (n, line) in code.lines().enumerate() {
        let t = line.trim_start();
        let Some(rest) = t.strip_prefix("pub use ") else { continue };
        let (first, _) = rest.split_once("::").unwrap_or((rest, ""));
        let mut child = module.clone();
        child.push(first.trim().to_string());
        if first == "crate" || !modules.contains_key(&child) {
            continue;
        }
        let chars: Vec<char> = rest.chars().collect();
        let mut paths = Vec::new();
        parse_tree(&chars, 0, module.clone(), &mut paths);
        for (path, alias) in paths {
            let name = alias.or_else(|| path.last().cloned());
            out.push(Use { path, reexport: name, line: n + 1 });
        }
    }
    out
}

/// What the analysis of a tree finds wrong.
#[derive(Debug, Default)]
struct Findings {
    upward: Vec<String>,
    cycles: Vec<Vec<String>>,
    /// The rooms of a folder (its files and sub-folders) that import one another both ways,
    /// each group named by its rooms.
    folder_cycles: Vec<Vec<String>>,
    globs: Vec<String>,
}

fn layer_of(module: &Module) -> &str {
    module.first().map_or("", String::as_str)
}

/// May a module of layer `from` import one of layer `to`?
fn allowed(from: &str, to: &str) -> bool {
    if from == to {
        return true;
    }
    if let Some((_, may)) = SHARED.iter().find(|(s, _)| *s == from) {
        return may.contains(&to);
    }
    if SHARED.iter().any(|(s, _)| *s == to) {
        return true;
    }
    LAYERS.iter().find(|(l, _)| *l == from).is_some_and(|(_, may)| may.contains(&to))
}

/// Analyse the library under `src`.
fn analyse(src: &Path) -> Findings {
    let modules = modules(src);
    let mut uses: BTreeMap<Module, Vec<Use>> = BTreeMap::new();
    for (module, path) in &modules {
        let code = code_only(&std::fs::read_to_string(path).unwrap());
        let mut found = crate_paths(&code);
        found.extend(child_reexports(module, &code, &modules));
        uses.insert(module.clone(), found);
    }
    let mut reexports: BTreeMap<(Module, String), Vec<String>> = BTreeMap::new();
    let mut findings = Findings::default();
    for (module, list) in &uses {
        for u in list.iter().filter(|u| u.reexport.is_some()) {
            if u.path.last().is_some_and(|l| l == "*") {
                findings.globs.push(format!(
                    "{}:{}: pub use {}",
                    modules[module].display(),
                    u.line,
                    u.path.join("::")
                ));
            }
            reexports.insert((module.clone(), u.reexport.clone().unwrap()), u.path.clone());
        }
    }
    let resolve = |path: &[String]| -> Module {
        let mut path = path.to_vec();
        for _ in 0..16 {
            let Some(k) = (1..=path.len()).rev().find(|&k| modules.contains_key(&path[..k])) else {
                return Vec::new();
            };
            let module = path[..k].to_vec();
            match path.get(k).and_then(|name| reexports.get(&(module.clone(), name.clone()))) {
                Some(target) if *target != path[..=k] => {
                    path = target.iter().chain(&path[k + 1..]).cloned().collect();
                }
                _ => return module,
            }
        }
        panic!("re-exports of {} go round in a circle", path.join("::"));
    };
    let mut edges: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (module, list) in &uses {
        let out = edges.entry(module.clone()).or_default();
        for u in list.iter().filter(|u| u.reexport.is_none()) {
            let target = resolve(&u.path);
            if target.is_empty() || target == *module {
                continue;
            }
            if !allowed(layer_of(module), layer_of(&target)) {
                findings.upward.push(format!(
                    "{}:{}: crate::{} ({} imports {})",
                    modules[module].display(),
                    u.line,
                    u.path.join("::"),
                    layer_of(module),
                    layer_of(&target)
                ));
            }
            out.insert(target);
        }
    }
    findings.cycles = cycles(&edges);
    findings.folder_cycles = folder_cycles(&edges);
    findings
}

/// The circles between the rooms of each folder: every module below a folder counts as the
/// room (file or sub-folder) of that folder it lies in, and the folder's own `mod.rs` as a
/// room of its own, so that inside every folder the arrows run one way only, as between
/// layers.
fn folder_cycles(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Vec<Vec<String>> {
    let folders: BTreeSet<Module> =
        edges.keys().flat_map(|m| (0..m.len()).map(|k| m[..k].to_vec())).collect();
    let mut out = Vec::new();
    for folder in &folders {
        let room = |m: &Module| -> Option<Module> {
            if m == folder {
                Some(folder.iter().cloned().chain(["(mod)".to_string()]).collect())
            } else if m.len() > folder.len() && m.starts_with(folder) {
                Some(m[..=folder.len()].to_vec())
            } else {
                None
            }
        };
        let mut rooms: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
        for (from, targets) in edges {
            let Some(a) = room(from) else { continue };
            let out = rooms.entry(a.clone()).or_default();
            out.extend(targets.iter().filter_map(&room).filter(|b| *b != a));
        }
        for target in rooms.values().flatten().cloned().collect::<Vec<_>>() {
            rooms.entry(target).or_default();
        }
        out.extend(cycles(&rooms));
    }
    out
}

/// The strongly connected components of more than one module (Tarjan).
fn cycles(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Vec<Vec<String>> {
    struct State<'a> {
        edges: &'a BTreeMap<Module, BTreeSet<Module>>,
        index: BTreeMap<&'a Module, usize>,
        low: BTreeMap<&'a Module, usize>,
        stack: Vec<&'a Module>,
        on: BTreeSet<&'a Module>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a Module) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on.insert(v);
        for w in s.edges.get(v).into_iter().flatten() {
            let Some((w, _)) = s.edges.get_key_value(w) else { continue };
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
            let mut component = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on.remove(w);
                component.push(w.join("::"));
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                s.out.push(component);
            }
        }
    }
    let mut s = State {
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

#[test]
fn no_module_imports_a_layer_above_it_and_none_import_each_other_in_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let f = analyse(&src);
    assert!(f.upward.is_empty(), "imports against the layer rule:\n{}", f.upward.join("\n"));
    assert!(f.cycles.is_empty(), "modules importing each other in a circle: {:?}", f.cycles);
    assert!(
        f.folder_cycles.is_empty(),
        "rooms of a folder importing each other both ways: {:?}",
        f.folder_cycles
    );
    assert!(f.globs.is_empty(), "glob re-exports:\n{}", f.globs.join("\n"));
}

/// The analysis itself, on a tree with one of each thing it must find and things it must
/// not count.
#[test]
fn the_analysis_finds_upward_imports_inline_paths_circles_and_globs_only() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path();
    let write = |rel: &str, text: &str| {
        let p = src.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    };
    write("lib.rs", "pub mod sim;\npub mod report;\npub mod experiment;\n");
    write(
        "sim/mod.rs",
        "//! Mentions crate::report::x in a comment.\npub mod a;\npub mod b;\n\
         const S: &str = \"crate::report::y\";\nconst C: char = '{';\n\
         fn f<'a>(x: &'a u8) -> u8 { crate::report::z(); *x }\n",
    );
    write("sim/a.rs", "use crate::sim::b::B;\npub struct A;\n");
    write("sim/b.rs", "use crate::sim::{a::A, self};\npub struct B;\n");
    write(
        "experiment/mod.rs",
        "pub mod run;\npub mod kind;\npub mod reproduce;\npub mod sweep;\npub use kind::Kind;\n\
         pub use run::*;\n",
    );
    // Two rooms of experiment/ that import each other, through a file of one of them, with
    // no circle of modules.
    write("experiment/reproduce/mod.rs", "pub mod shard;\nuse crate::experiment::sweep::S;\n");
    write("experiment/reproduce/shard.rs", "pub struct Shard;\n");
    write(
        "experiment/sweep.rs",
        "use crate::experiment::reproduce::shard::Shard;\npub struct S;\n",
    );
    write("experiment/kind.rs", "pub struct Kind;\n");
    write("experiment/run.rs", "use crate::experiment::Kind;\n/* crate::report::q */\n");
    write("report/mod.rs", "use crate::experiment::{Kind, run};\n");
    let f = analyse(src);
    assert_eq!(f.upward.len(), 1, "{:#?}", f.upward);
    assert!(f.upward[0].contains("sim/mod.rs:6") && f.upward[0].contains("crate::report::z"));
    assert_eq!(f.cycles, vec![vec!["sim::a".to_string(), "sim::b".to_string()]]);
    let rooms = |a: &str, b: &str| vec![a.to_string(), b.to_string()];
    assert_eq!(
        f.folder_cycles,
        vec![rooms("experiment::reproduce", "experiment::sweep"), rooms("sim::a", "sim::b")]
    );
    assert_eq!(f.globs.len(), 1, "{:?}", f.globs);
    assert!(f.globs[0].contains("experiment::run::*"), "{:?}", f.globs);
}
