//! The library's modules import one way: each top-level module has a layer, and a module may only
//! name modules of lower layers (`crate::x` in its code, comments and test modules left out). This
//! guards `docs/design.md`, "Modules": `config` is a leaf every stage reads, `detect` never imports
//! `track`, `robot` never imports `detect`, and the per-frame loop sits above both in `pipeline`.

use std::collections::BTreeMap;
use std::path::Path;

/// Layer per top-level module of `src/` (the binary's `main.rs` and `cli/` are outside the library).
/// `io` (sensor data in) needs only `cloud`; `runfiles` sits above `detect` and `track` because the
/// run's files (`detections.csv`, `tracks.csv`) are written from their types.
const LAYERS: [(&str, u32); 16] = [
    ("cloud", 0),
    ("geometry", 0),
    ("config", 1),
    ("io", 1),
    ("robot", 1),
    // Above `robot`: it casts rays at the robot's collision primitives and its as-built outline.
    ("raycast", 2),
    ("detect", 3),
    ("track", 4),
    ("runfiles", 5),
    ("pipeline", 6),
    ("sim", 6),
    ("eval", 6),
    ("plot", 7),
    // Live serving drives the pipeline per received frame and encodes its tracks.
    ("live", 7),
    ("fusion", 7),
    ("experiment", 8),
];

/// The `crate::name` references in a file's code: comments and everything from the first
/// `#[cfg(test)]` on are left out.
fn references(text: &str) -> Vec<String> {
    let mut names = Vec::new();
    for line in text.lines() {
        let code = line.trim_start();
        if code.starts_with("#[cfg(test)]") {
            break;
        }
        if code.starts_with("//") {
            continue;
        }
        let code = code.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(at) = rest.find("crate::") {
            rest = &rest[at + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            names.push(name);
        }
    }
    names
}

/// Every `.rs` file below `dir`.
fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// module -> the modules its code names.
fn import_graph() -> BTreeMap<String, Vec<(String, String)>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut graph: BTreeMap<String, Vec<(String, String)>> = BTreeMap::new();
    for file in files {
        let rel = file.strip_prefix(&src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = first.trim_end_matches(".rs").to_string();
        if matches!(module.as_str(), "main" | "cli" | "lib") {
            continue;
        }
        let text = std::fs::read_to_string(&file).unwrap();
        for name in references(&text) {
            if name != module {
                graph
                    .entry(module.clone())
                    .or_default()
                    .push((name, rel.display().to_string()));
            }
        }
    }
    graph
}

#[test]
fn every_import_goes_to_a_lower_layer() {
    let layer: BTreeMap<&str, u32> = LAYERS.into_iter().collect();
    let graph = import_graph();
    let mut wrong = Vec::new();
    for (module, imports) in &graph {
        let from = *layer
            .get(module.as_str())
            .unwrap_or_else(|| panic!("module `{module}` has no layer in LAYERS"));
        for (name, file) in imports {
            let Some(&to) = layer.get(name.as_str()) else {
                continue; // an item of lib.rs (a re-export), not a module
            };
            if to >= from {
                wrong.push(format!(
                    "{file}: {module} (layer {from}) imports {name} (layer {to})"
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layers:\n{}",
        wrong.join("\n")
    );
    // The graph was read: the known arrows are there.
    let imports = |m: &str, n: &str| graph[m].iter().any(|(x, _)| x == n);
    assert!(imports("track", "detect") && imports("pipeline", "track"));
    assert!(imports("detect", "config") && imports("detect", "robot"));
    assert!(imports("runfiles", "track") && imports("runfiles", "io"));
}

#[test]
fn references_skip_comments_and_tests() {
    let text = "use crate::a::B;\n// crate::b\n/// crate::c\nlet x = crate::d::f(); // crate::e\n#[cfg(test)]\nuse crate::g;\n";
    assert_eq!(references(text), ["a", "d"]);
}
