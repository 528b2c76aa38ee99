//! The layout rules of `docs/architecture.md`, checked on the sources of the library and of
//! the Python package's native crate (`python/src`): no two modules import each other
//! (directly or through others), the library's top-level modules use only their own layer and
//! those below it (the table of layers in `docs/architecture.md`), and no source file holds
//! more than 500 lines outside its test module.
//!
//! Imports are read from the text: every `crate::a::b` path and every `super::` path outside
//! comments and `#[cfg(test)]` modules. That is what a reader follows, and it is enough here
//! because the crate names other modules no other way.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir`.
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(sources(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            files.push(path);
        }
    }
    files.sort();
    files
}

/// The module path of a source file, e.g. `["run", "drive", "book"]` for
/// `src/run/drive/book.rs` and `["run", "drive"]` for `src/run/drive/mod.rs`.
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let relative = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = relative
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// The text of a file without its `#[cfg(test)]` module and its comments.
fn code_of(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or_default();
    text.lines()
        .map(|line| match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module paths that `code` (in module `module`) names: `crate::x::y` and `super::x`,
/// each as far as it goes through lower-case path segments.
fn named_modules(code: &str, module: &[String]) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    let bytes = code.as_bytes();
    for start in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = code[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            let preceded_by_ident =
                at > 0 && (bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
            if preceded_by_ident || (at > 0 && bytes[at - 1] == b':') {
                continue;
            }
            let mut path: Vec<String> = if start == "crate::" {
                Vec::new()
            } else {
                // `super` of `a/b.rs` (module `a::b`) is `a`; of `a/b/mod.rs` (also `a::b`) too.
                module[..module.len().saturating_sub(1)].to_vec()
            };
            let mut rest = &code[from..];
            loop {
                let segment: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
                    .collect();
                if segment.is_empty() || segment == "super" {
                    break;
                }
                rest = &rest[segment.len()..];
                path.push(segment);
                match rest.strip_prefix("::") {
                    Some(r) => rest = r,
                    None => break,
                }
            }
            found.push(path);
        }
    }
    found
}

/// For every pair of sibling modules, whether one uses the other (through any of their
/// descendants).
fn sibling_dependencies(src: &Path) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let files = sources(src);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(src, f)).collect();
    let mut deps: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for file in &files {
        let module = module_of(src, file);
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        for mut target in named_modules(&code, &module) {
            // Names of items (functions, constants) end the module path.
            while !target.is_empty() && !modules.contains(&target) {
                target.pop();
            }
            // The nearest common ancestor's children are the two siblings.
            let common = module
                .iter()
                .zip(&target)
                .take_while(|(a, b)| a == b)
                .count();
            if common < module.len() && common < target.len() {
                let from = module[..=common].to_vec();
                let to = target[..=common].to_vec();
                deps.entry(from).or_default().insert(to);
            }
        }
    }
    deps
}

/// The source folders the rules cover: the library's and the Python package's.
fn source_roots() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    vec![root.join("src"), root.join("python").join("src")]
}

/// The circles among the sibling modules of the sources under `src`.
fn import_circles(src: &Path) -> Vec<String> {
    let deps = sibling_dependencies(src);
    let reaches = |from: &Vec<String>, goal: &Vec<String>| {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from.clone()];
        while let Some(m) = stack.pop() {
            for next in deps.get(&m).into_iter().flatten() {
                if next == goal {
                    return true;
                }
                if seen.insert(next.clone()) {
                    stack.push(next.clone());
                }
            }
        }
        false
    };
    let mut circles = Vec::new();
    for (from, targets) in &deps {
        for to in targets {
            if from < to && reaches(to, from) {
                circles.push(format!("{} <-> {}", from.join("::"), to.join("::")));
            }
        }
    }
    circles
}

#[test]
fn no_two_modules_import_each_other() {
    for src in source_roots() {
        let circles = import_circles(&src);
        assert!(
            circles.is_empty(),
            "{}: import circles: {circles:?}",
            src.display()
        );
    }
    // The check sees the imports it should: the drivers use the learners, and the Python
    // package's agent its bridge.
    let deps = sibling_dependencies(&source_roots()[0]);
    assert!(deps[&vec!["run".to_string()]].contains(&vec!["algo".to_string()]));
    let deps = sibling_dependencies(&source_roots()[1]);
    assert!(deps[&vec!["agent".to_string()]].contains(&vec!["bridge".to_string()]));
}

/// The layers of `docs/architecture.md`'s table, lowest first: each the top-level modules
/// its row names in backticks.
fn documented_layers() -> Vec<(String, Vec<String>)> {
    let doc = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md");
    let text = std::fs::read_to_string(doc).unwrap();
    let table = text
        .split("## Layers")
        .nth(1)
        .expect("docs/architecture.md has a section \"Layers\"");
    let mut layers = Vec::new();
    let rows = table
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'));
    for row in rows.skip(2) {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (layer, modules) = (cells[1], cells[2]);
        // The Python package is a crate of its own, outside the library's layers.
        if modules.contains("python/") {
            continue;
        }
        let names = modules
            .split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect();
        layers.push((layer.to_string(), names));
    }
    layers
}

#[test]
fn top_level_modules_use_only_their_layer_and_the_layers_below() {
    let src = &source_roots()[0];
    let layers = documented_layers();
    let layer_of = |module: &str| {
        layers
            .iter()
            .position(|(_, ms)| ms.iter().any(|m| m == module))
    };
    let mut undocumented = BTreeSet::new();
    let mut upward = Vec::new();
    for (from, targets) in sibling_dependencies(src) {
        if from.len() != 1 {
            continue;
        }
        for to in targets {
            match (layer_of(&from[0]), layer_of(&to[0])) {
                (Some(a), Some(b)) if b > a => upward.push(format!(
                    "{} ({}) uses {} ({})",
                    from[0], layers[a].0, to[0], layers[b].0
                )),
                (Some(_), Some(_)) => {}
                (a, b) => {
                    if a.is_none() {
                        undocumented.insert(from[0].clone());
                    }
                    if b.is_none() {
                        undocumented.insert(to[0].clone());
                    }
                }
            }
        }
    }
    assert!(
        undocumented.is_empty(),
        "modules missing from the table of layers in docs/architecture.md: {undocumented:?}"
    );
    assert!(
        upward.is_empty(),
        "modules that use a layer above theirs: {upward:?}"
    );
    // The table is read: the base layer holds the error type, the command line is on top.
    assert_eq!(layer_of("error"), Some(0));
    assert_eq!(layer_of("cli"), Some(layers.len() - 1));
}

#[test]
fn no_source_file_is_over_500_lines_outside_its_tests() {
    let long: Vec<String> = source_roots()
        .iter()
        .flat_map(|src| sources(src))
        .filter_map(|file| {
            let text = std::fs::read_to_string(&file).unwrap();
            let lines = text
                .split("#[cfg(test)]")
                .next()
                .unwrap_or_default()
                .lines()
                .count();
            (lines > 500).then(|| format!("{} ({lines} lines)", file.display()))
        })
        .collect();
    assert!(long.is_empty(), "files over 500 lines: {long:?}");
}
