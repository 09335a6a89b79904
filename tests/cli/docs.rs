//! The docs stay true to the code: the code map's dependency table, and
//! the README's two commands sharing one build.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

use crate::common::{read, root};

/// `docs/architecture.md`'s table: crate -> the names in its "may depend
/// on" column (notes in parentheses dropped).
fn documented() -> BTreeMap<String, BTreeSet<String>> {
    let text = read(&root().join("docs/architecture.md"));
    let mut out = BTreeMap::new();
    for line in text.lines().filter(|l| l.starts_with("| `ipp-")) {
        let cols: Vec<&str> = line.split('|').map(str::trim).collect();
        let name = cols[1].split('`').nth(1).unwrap().to_string();
        let mut deps = String::new();
        let mut depth = 0;
        for c in cols[3].chars() {
            match c {
                '(' => depth += 1,
                ')' => depth -= 1,
                _ if depth == 0 => deps.push(c),
                _ => {}
            }
        }
        let set = deps
            .split(',')
            .map(|d| d.trim().trim_matches('`').to_string())
            .filter(|d| !d.is_empty())
            .collect();
        out.insert(name, set);
    }
    out
}

/// Each workspace crate's `[dependencies]` (normal dependencies, optional
/// ones included), from its Cargo.toml.
fn declared() -> BTreeMap<String, BTreeSet<String>> {
    let ws: toml::Table = toml::from_str(&read(&root().join("Cargo.toml"))).unwrap();
    let members = ws["workspace"]["members"].as_array().unwrap();
    let mut out = BTreeMap::new();
    for m in members {
        let dir = root().join(m.as_str().unwrap());
        let t: toml::Table = toml::from_str(&read(&dir.join("Cargo.toml"))).unwrap();
        let name = t["package"]["name"].as_str().unwrap().to_string();
        let deps = t
            .get("dependencies")
            .and_then(|d| d.as_table())
            .map(|d| d.keys().cloned().collect())
            .unwrap_or_default();
        out.insert(name, deps);
    }
    out
}

#[test]
fn the_code_map_lists_every_crate_with_its_dependencies() {
    let (doc, code) = (documented(), declared());
    assert_eq!(
        doc.keys().collect::<Vec<_>>(),
        code.keys().collect::<Vec<_>>(),
        "crates in docs/architecture.md's table vs the workspace members"
    );
    for (name, deps) in &code {
        assert_eq!(
            &doc[name], deps,
            "{name}: docs/architecture.md's \"may depend on\" vs its Cargo.toml [dependencies]"
        );
    }
}

/// `cargo tree`'s packages with their features, one line each, for the
/// README's run command (the runner, no dev-dependencies) or its test
/// command (the workspace with dev-dependencies).
fn features(test_build: bool) -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(root())
        .args(["tree", "--offline", "--prefix", "none", "-f", "{p} [{f}]"]);
    if test_build {
        cmd.args(["--workspace", "-e", "normal,build,dev"]);
    } else {
        cmd.args(["-p", "ipp-runner", "-e", "normal,build"]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut map: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let line = line.trim_end_matches(" (*)");
        let Some((pkg, feats)) = line.split_once(" [") else {
            continue;
        };
        // Registry packages only: the workspace's own crates are rebuilt
        // for tests anyway.
        if pkg.contains(" (/") {
            continue;
        }
        map.entry(pkg.to_string())
            .or_default()
            .insert(feats.trim_end_matches(']').to_string());
    }
    map
}

/// The README's two commands share their build: every registry package
/// the run command builds, the test command builds with the same
/// features, so after the first only the workspace's crates and the
/// test-only dependencies compile (`crates/workspace-hack` turns on what
/// the dev-dependencies would add).
#[test]
fn the_run_and_test_commands_build_dependencies_with_the_same_features() {
    let (run, test) = (features(false), features(true));
    let differ: Vec<String> = run
        .iter()
        .filter(|(pkg, f)| test.get(*pkg) != Some(f))
        .map(|(pkg, f)| format!("{pkg}: run {f:?}, test {:?}", test.get(pkg)))
        .collect();
    assert!(
        differ.is_empty(),
        "add these features to crates/workspace-hack:\n{}",
        differ.join("\n")
    );
}

/// The modules of the crate whose sources are under `src` (`a::b` for
/// `src/a/b.rs` or `src/a/b/mod.rs`, `""` for the crate root), each with
/// its code before any `#[cfg(test)]` and without comments.
fn modules(src: &std::path::Path) -> BTreeMap<String, String> {
    fn walk(dir: &std::path::Path, base: &std::path::Path, out: &mut BTreeMap<String, String>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, base, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(base).unwrap().with_extension("");
                let mut segs: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(
                    segs.last().map(String::as_str),
                    Some("mod" | "lib" | "main")
                ) {
                    segs.pop();
                }
                let text = read(&p);
                let code: String = text
                    .split("#[cfg(test)]")
                    .next()
                    .unwrap_or("")
                    .lines()
                    .filter(|l| !l.trim_start().starts_with("//"))
                    .collect::<Vec<_>>()
                    .join("\n");
                out.insert(segs.join("::"), code);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(src, src, &mut out);
    out
}

/// The module paths `code` (in module `m`) names through `crate::` and
/// `super::`, braces expanded one level (`super::{a::X, b}`).
fn referenced(m: &str, code: &str) -> Vec<Vec<String>> {
    let ident = |s: &str| -> Vec<String> {
        s.split("::")
            .map(|seg| {
                seg.chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect::<String>()
            })
            .take_while(|seg| !seg.is_empty())
            .collect()
    };
    let mut out = Vec::new();
    for (prefix, base) in [
        ("crate::", Vec::new()),
        ("super::", {
            let mut p: Vec<String> = m
                .split("::")
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect();
            p.pop();
            p
        }),
    ] {
        for (at, _) in code.match_indices(prefix) {
            // Not part of a longer path (`ipp_geostat::crate::` never
            // occurs; `self::super::` is not used).
            let rest = &code[at + prefix.len()..];
            let items: Vec<&str> = if let Some(inner) = rest.strip_prefix('{') {
                inner.split('}').next().unwrap_or("").split(',').collect()
            } else {
                vec![rest]
            };
            for item in items {
                let mut path = base.clone();
                path.extend(ident(item.trim()));
                out.push(path);
            }
        }
    }
    out
}

/// The checked-configs issue: no module of a crate depends on another that
/// depends back on it (a parent declaring its children does not count, nor
/// does a reference through the crate root's re-exports).
#[test]
fn no_crate_has_a_module_cycle() {
    let ws: toml::Table = toml::from_str(&read(&root().join("Cargo.toml"))).unwrap();
    let mut cycles = Vec::new();
    for member in ws["workspace"]["members"].as_array().unwrap() {
        let src = root().join(member.as_str().unwrap()).join("src");
        let mods = modules(&src);
        let mut edges: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
        for (m, code) in &mods {
            for path in referenced(m, code) {
                // The longest prefix of the path that is a module.
                let target = (1..=path.len())
                    .rev()
                    .map(|k| path[..k].join("::"))
                    .find(|t| mods.contains_key(t));
                let Some(t) = target else { continue };
                let related = t == *m
                    || m.starts_with(&format!("{t}::"))
                    || t.starts_with(&format!("{m}::"))
                    || m.is_empty();
                if !related {
                    let t = mods.get_key_value(&t).unwrap().0.as_str();
                    edges.entry(m.as_str()).or_default().insert(t);
                }
            }
        }
        // A cycle: some module reaches itself.
        for start in edges.keys() {
            let mut stack = vec![(*start, vec![*start])];
            let mut seen = BTreeSet::new();
            while let Some((at, trail)) = stack.pop() {
                for &next in edges.get(at).into_iter().flatten() {
                    if next == *start {
                        cycles.push(format!("{member}: {} -> {start}", trail.join(" -> ")));
                    } else if seen.insert(next) {
                        let mut t = trail.clone();
                        t.push(next);
                        stack.push((next, t));
                    }
                }
            }
        }
    }
    assert!(cycles.is_empty(), "module cycles:\n{}", cycles.join("\n"));
}

/// The Rust sources of every workspace crate (`crates/*/src`), by path.
fn sources() -> Vec<std::path::PathBuf> {
    fn walk(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(root().join("crates")).unwrap().flatten() {
        let src = e.path().join("src");
        if src.is_dir() {
            walk(&src, &mut out);
        }
    }
    out.sort();
    out
}

/// The functions of `text` (before any `#[cfg(test)]`) longer than
/// `limit` lines, signature to closing brace: `(first line, name, lines,
/// whether a comment above it says why, "// Long: ...")`. Braces are
/// counted outside comments, strings and character literals.
fn long_functions(text: &str, limit: usize) -> Vec<(usize, String, usize, bool)> {
    let lines: Vec<&str> = text
        .split("#[cfg(test)]")
        .next()
        .unwrap_or("")
        .lines()
        .collect();
    let code = |l: &str| -> String {
        let l = l.split("//").next().unwrap_or("");
        let mut out = String::new();
        let mut chars = l.chars().peekable();
        let mut in_str = false;
        while let Some(c) = chars.next() {
            match c {
                '\\' if in_str => {
                    chars.next();
                }
                '"' => in_str = !in_str,
                '\'' if !in_str => {
                    // A character literal ('{', '\'') or a lifetime ('a).
                    let rest: String = chars.clone().take(3).collect();
                    if rest.starts_with('\\') {
                        chars.nth(2);
                    } else if rest.chars().nth(1) == Some('\'') {
                        chars.nth(1);
                    }
                }
                _ if !in_str => out.push(c),
                _ => {}
            }
        }
        out
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let t = lines[i].trim_start();
        let t = ["pub(crate) ", "pub(super) ", "pub "]
            .iter()
            .find_map(|p| t.strip_prefix(p))
            .unwrap_or(t);
        let t = t.strip_prefix("const ").unwrap_or(t);
        let t = t.strip_prefix("unsafe ").unwrap_or(t);
        let Some(rest) = t.strip_prefix("fn ") else {
            i += 1;
            continue;
        };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let (mut depth, mut opened, mut end) = (0i64, false, None);
        for (j, l) in lines.iter().enumerate().skip(i) {
            let c = code(l);
            for ch in c.chars() {
                match ch {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if opened && depth == 0 {
                end = Some(j);
                break;
            }
            if !opened && c.trim_end().ends_with(';') {
                break;
            }
        }
        if let Some(end) = end {
            let n = end - i + 1;
            if n > limit {
                let why = lines[..i]
                    .iter()
                    .rev()
                    .take_while(|l| {
                        let l = l.trim_start();
                        l.starts_with("//") || l.starts_with("#[")
                    })
                    .any(|l| l.trim_start().starts_with("// Long: "));
                out.push((i + 1, name, n, why));
            }
        }
        i += 1;
    }
    out
}

/// The checked-configs issue, item 6: a function over 80 lines only where
/// a match arm per kind or a numeric kernel needs it, and then with a
/// one-line `// Long: <reason>` comment above it.
#[test]
fn long_functions_say_why() {
    let fixture = "fn short() {\n    let s = \"}\";\n}\n// Long: a match arm per kind.\nfn long() {\n    a();\n    b();\n}\nfn unexplained() {\n    if x {\n        y();\n    }\n}\n";
    let found = long_functions(fixture, 3);
    assert_eq!(
        found,
        vec![
            (5, "long".to_string(), 4, true),
            (9, "unexplained".to_string(), 5, false)
        ]
    );
    let mut bare = Vec::new();
    for path in sources() {
        for (line, name, n, why) in long_functions(&read(&path), 80) {
            if !why {
                let rel = path
                    .strip_prefix(root())
                    .unwrap_or(&path)
                    .display()
                    .to_string();
                bare.push(format!("{rel}:{line} fn {name}: {n} lines"));
            }
        }
    }
    assert!(
        bare.is_empty(),
        "functions over 80 lines without a `// Long: <reason>` comment (split them, or say which match or kernel needs the length):\n{}",
        bare.join("\n")
    );
}

/// The checked-configs issue, item 5: docs/architecture.md's module table
/// lists every module of every crate (`a::b` for `src/a/b.rs`), and no
/// module that is not there.
#[test]
fn the_code_map_lists_every_module() {
    let text = read(&root().join("docs/architecture.md"));
    let section = text
        .split("\n## Modules\n")
        .nth(1)
        .expect("docs/architecture.md has a ## Modules section");
    let section = section.split("\n## ").next().unwrap_or(section);
    let mut documented: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in section.lines().filter(|l| l.starts_with("| `crates/")) {
        let cols: Vec<&str> = line.split('|').map(str::trim).collect();
        let krate = cols[1].trim_matches('`').to_string();
        let mods = cols[2]
            .split(',')
            .map(|m| m.trim().trim_matches('`').to_string())
            .filter(|m| !m.is_empty() && m != "-")
            .collect();
        documented.insert(krate, mods);
    }
    let ws: toml::Table = toml::from_str(&read(&root().join("Cargo.toml"))).unwrap();
    let mut missing = Vec::new();
    for member in ws["workspace"]["members"].as_array().unwrap() {
        let member = member.as_str().unwrap();
        let src = root().join(member).join("src");
        let code: BTreeSet<String> = modules(&src)
            .into_keys()
            .filter(|m| !m.is_empty())
            .collect();
        let key = format!("{member}/src");
        let doc = documented.remove(&key).unwrap_or_default();
        if doc != code {
            missing.push(format!(
                "{key}: the table lists {:?}, the tree has {:?}",
                doc.iter().collect::<Vec<_>>(),
                code.iter().collect::<Vec<_>>()
            ));
        }
    }
    missing.extend(
        documented
            .keys()
            .map(|k| format!("{k}: not a workspace crate")),
    );
    assert!(
        missing.is_empty(),
        "docs/architecture.md's ## Modules table:\n{}",
        missing.join("\n")
    );
}
