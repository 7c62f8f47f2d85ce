//! The layering of src/: every import runs one way, from a stage to itself or to a stage before
//! it in the pipeline, and no files import each other in a circle. The stages are src/'s
//! folders, in the order of `STAGES` (the order src/lib.rs draws); src/main.rs and src/cli/ are
//! the command line, above them all.
//!
//! What counts as an import: a path `crate::STAGE::MODULE` (`refshade::STAGE::MODULE` in the
//! command line), also inside `use crate::STAGE::{a, b}`, outside comments and outside a file's
//! `#[cfg(test)] mod` (a test may build a scene whatever its stage). The check reads the source
//! as text, as a reviewer would; `break_it` below shows it catches what it is meant to.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// src/'s stages, first to last; a file of stage i may import from stages 0..=i.
const STAGES: [&str; 8] = [
    "base", "accel", "scene", "sample", "shade", "film", "render", "cli",
];

/// A source file: its path under src/ ("accel/bvh.rs") and text.
struct Source {
    path: String,
    text: String,
}

/// The stage of a file under src/: its folder, `cli` for the command line, None for lib.rs.
fn stage_of(path: &str) -> Option<&str> {
    if path == "main.rs" {
        return Some("cli");
    }
    let (folder, _) = path.split_once('/')?;
    STAGES.iter().copied().find(|s| *s == folder)
}

/// The code of a file that counts: comment lines dropped, the test module cut off.
fn code(text: &str) -> String {
    let mut kept = Vec::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]")
            && lines
                .peek()
                .is_some_and(|next| next.trim_start().starts_with("mod "))
        {
            break;
        }
        if !t.starts_with("//") {
            kept.push(line);
        }
    }
    kept.join("\n")
}

/// The modules `(stage, module)` a file's code names, given the files that exist.
fn imports(src: &Source, files: &BTreeSet<String>) -> BTreeSet<(String, String)> {
    let root = if stage_of(&src.path) == Some("cli") {
        "refshade::"
    } else {
        "crate::"
    };
    let code = code(&src.text);
    let mut found = BTreeSet::new();
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices(root) {
        // A path preceded by an identifier character is another crate's (`mycrate::`).
        if code[..i]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            continue;
        }
        let rest = &code[i + root.len()..];
        let stage = ident(rest);
        let Some(after) = rest[stage.len()..].strip_prefix("::") else {
            continue;
        };
        let names: Vec<String> = if let Some(group) = after.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            group[..end].split(',').map(|n| ident(n.trim())).collect()
        } else {
            vec![ident(after)]
        };
        for name in names {
            if files.contains(&format!("{stage}/{name}.rs")) {
                found.insert((stage.clone(), name));
            }
        }
    }
    found
}

/// Every violation: an import that runs back up the stages, and every circle of files.
fn violations(sources: &[Source]) -> Vec<String> {
    let files: BTreeSet<String> = sources.iter().map(|s| s.path.clone()).collect();
    let rank = |stage: &str| STAGES.iter().position(|s| *s == stage);
    let mut problems = Vec::new();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for src in sources {
        let from = stage_of(&src.path);
        for (stage, module) in imports(src, &files) {
            let to = format!("{stage}/{module}.rs");
            if let (Some(f), Some(t)) = (from.and_then(rank), rank(&stage))
                && t > f
            {
                problems.push(format!(
                    "{} imports {stage}::{module}: {stage}/ comes after {}/ in the pipeline",
                    src.path,
                    from.unwrap_or("?")
                ));
            }
            if to != src.path {
                edges.entry(src.path.clone()).or_default().insert(to);
            }
        }
    }
    // Circles: a depth-first search, reporting each back edge's circle once.
    fn visit(
        u: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
        circles: &mut Vec<String>,
    ) {
        state.insert(u.to_string(), 1);
        stack.push(u.to_string());
        for v in edges.get(u).into_iter().flatten() {
            match state.get(v.as_str()) {
                Some(1) => {
                    let at = stack.iter().position(|s| s == v).unwrap_or(0);
                    let mut circle = stack[at..].to_vec();
                    circle.push(v.clone());
                    circles.push(format!("circle: {}", circle.join(" -> ")));
                }
                None => visit(v, edges, state, stack, circles),
                _ => {}
            }
        }
        stack.pop();
        state.insert(u.to_string(), 2);
    }
    let mut state = BTreeMap::new();
    let mut stack = Vec::new();
    for u in edges.keys() {
        if !state.contains_key(u.as_str()) {
            visit(u, &edges, &mut state, &mut stack, &mut problems);
        }
    }
    problems
}

fn read_tree(dir: &Path, under: &Path, out: &mut Vec<Source>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            read_tree(&p, under, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(Source {
                path: p
                    .strip_prefix(under)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/"),
                text: std::fs::read_to_string(&p).unwrap(),
            });
        }
    }
}

#[test]
fn imports_run_one_way_through_the_stages_without_circles() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut sources = Vec::new();
    read_tree(&src, &src, &mut sources);
    let staged = sources
        .iter()
        .filter(|s| stage_of(&s.path).is_some())
        .count();
    // Every file but lib.rs belongs to a stage: a new top-level file or folder must be placed.
    let unplaced: Vec<&str> = sources
        .iter()
        .map(|s| s.path.as_str())
        .filter(|p| stage_of(p).is_none() && *p != "lib.rs")
        .collect();
    assert!(
        unplaced.is_empty(),
        "files in no stage of STAGES: {unplaced:?}"
    );
    let problems = violations(&sources);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    eprintln!(
        "layering: {staged} files in {} stages, no import runs back, no circle",
        STAGES.len()
    );
}

/// The check finds what it is for: an import back up the stages, a circle, the grouped form,
/// and it ignores comments and test modules.
#[test]
fn break_it() {
    let file = |path: &str, text: &str| Source {
        path: path.into(),
        text: text.into(),
    };
    let tree = [
        file("base/power.rs", "use crate::scene::material::MAX;\n"),
        file(
            "scene/material.rs",
            "// crate::shade::lighting is only named here\n",
        ),
        file("scene/object.rs", "use crate::scene::{material, light};\n"),
        file("scene/light.rs", "use crate::scene::object::X;\n"),
        file(
            "shade/lighting.rs",
            "use crate::scene::light::L;\n#[cfg(test)]\nmod tests {\n    use crate::render::tiles::render;\n}\n",
        ),
        file("render/tiles.rs", "use crate::shade::lighting;\n"),
        file("main.rs", "use refshade::render::tiles::render;\n"),
    ];
    let problems = violations(&tree);
    assert_eq!(problems.len(), 2, "{problems:#?}");
    assert!(problems[0].starts_with("base/power.rs imports scene::material"));
    assert_eq!(
        problems[1],
        "circle: scene/light.rs -> scene/object.rs -> scene/light.rs"
    );
}
