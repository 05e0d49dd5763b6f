//! House rules that the compiler cannot check, checked on the repository's own files:
//! - every source file under `src/` appears in ARCHITECTURE.md's code map, and the code map
//!   names no file that does not exist;
//! - every document that a source file, test or doc cites by name exists, and every section
//!   (`§n`, `§n.m`) that a citation names is a heading of that document;
//!   bare section numbers in `src/` (`(§5.2)`) are sections of `docs/NUMERICS.md`;
//! - the physics (`src/model`) never names the FMI layer;
//! - every source file is under `#![forbid(unsafe_code)]` but the FMI exports and the
//!   benchmark (an importer of those exports, as the C-ABI tests are);
//! - no platform maths: clippy.toml denies f64's and f32's transcendental and fused methods,
//!   `scripts/test.sh` runs clippy with `-D warnings`, and `src/` allows them only in test
//!   modules.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file below `dir` whose name ends with one of `exts`, relative to the root, with `/`.
fn files(dir: &Path, exts: &[&str], out: &mut Vec<String>) {
    let mut entries: Vec<_> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if !matches!(
                name,
                "target" | ".git" | ".venv" | "out" | "__pycache__" | "build"
            ) {
                files(&path, exts, out);
            }
        } else if exts.iter().any(|x| name.ends_with(x)) {
            let rel = path.strip_prefix(root()).expect("below the root");
            out.push(rel.to_string_lossy().replace('\\', "/"));
        }
    }
}

/// The paths the code map of ARCHITECTURE.md names: a line that starts at the margin with a
/// path sets the folder when it ends with `/`; an indented line's first word is a file or a
/// folder inside the folder of the nearest less indented folder line.
fn code_map_paths(architecture: &str) -> BTreeSet<String> {
    let start = architecture
        .find("## Code map")
        .expect("ARCHITECTURE.md has a '## Code map' section");
    let block = &architecture[start..];
    let open = block.find("```").expect("the code map is a fenced block") + 3;
    let body = &block[open..];
    let body = &body[body.find('\n').unwrap_or(0) + 1..];
    let close = body.find("```").expect("the code map's block is closed");
    let mut named = BTreeSet::new();
    // (indent, folder) of the enclosing folder lines.
    let mut stack: Vec<(usize, String)> = Vec::new();
    for line in body[..close].lines() {
        let indent = line.len() - line.trim_start().len();
        let Some(word) = line.split_whitespace().next() else {
            continue;
        };
        while stack.last().is_some_and(|(i, _)| *i >= indent) {
            stack.pop();
        }
        let parent = stack.last().map(|(_, f)| f.clone()).unwrap_or_default();
        // "a.rs, b.rs" on one line names both.
        for item in line.trim().split("  ").next().unwrap_or("").split(", ") {
            let item = item.trim();
            if item.is_empty() || item.contains(' ') {
                continue;
            }
            named.insert(format!("{parent}{item}"));
        }
        if word.ends_with('/') {
            stack.push((indent, format!("{parent}{word}")));
        }
    }
    named
}

#[test]
fn every_source_file_is_in_the_code_map() {
    let architecture = fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let named = code_map_paths(&architecture);
    let mut sources = Vec::new();
    files(&root().join("src"), &[".rs"], &mut sources);
    let missing: Vec<_> = sources.iter().filter(|s| !named.contains(*s)).collect();
    assert!(
        missing.is_empty(),
        "ARCHITECTURE.md's code map does not name these source files: {missing:?}"
    );
    let stale: Vec<_> = named
        .iter()
        .filter(|n| n.contains('.') && !n.contains('*') && !root().join(n).exists())
        .collect();
    assert!(
        stale.is_empty(),
        "ARCHITECTURE.md's code map names files that do not exist: {stale:?}"
    );
}

/// The headings' section numbers of a Markdown document: "## 4. Title" gives "4",
/// "### 4.2 Title" and "### §4.2 Title" give "4.2".
fn sections(doc: &str) -> BTreeSet<String> {
    doc.lines()
        .filter(|l| l.starts_with('#'))
        .filter_map(|l| {
            let number = l.trim_start_matches('#').split_whitespace().next()?;
            let number = number.trim_start_matches('§').trim_end_matches('.');
            number
                .chars()
                .all(|c| c.is_ascii_digit() || c == '.')
                .then(|| number.to_string())
                .filter(|n| !n.is_empty())
        })
        .collect()
}

/// Every `NAME.md` cited in `text` with the section numbers that follow it (`§4`, `§4.2`,
/// `§4–5`, `§9 and §11.2`), within the same sentence.
fn citations(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let bytes = text.as_bytes();
    let mut search = 0;
    while let Some(found) = text[search..].find(".md") {
        let end = search + found + 3;
        let mut begin = search + found;
        while begin > 0 {
            let c = bytes[begin - 1];
            if c.is_ascii_alphanumeric() || c == b'_' || c == b'/' || c == b'-' || c == b'.' {
                begin -= 1;
            } else {
                break;
            }
        }
        search = end;
        // A name in quotes is a file the code writes or reads, not a citation.
        if begin > 0 && matches!(bytes[begin - 1], b'"' | b'\'') {
            continue;
        }
        let name = &text[begin..end];
        let file = name.rsplit('/').next().unwrap_or(name);
        if file.len() <= 3
            || !file[..file.len() - 3]
                .chars()
                .all(|c| c.is_ascii_uppercase() || c == '_')
        {
            continue;
        }
        // The sections cited right after the name, up to the end of the sentence.
        let rest = &text[end..];
        let stop = rest.find(['.', ';', ')', '\n']).map_or(rest.len(), |i| {
            // "§4.2" has a dot inside the number: stop only at a dot not followed by a digit.
            let mut j = i;
            while j < rest.len() {
                let c = rest.as_bytes()[j];
                let next_digit = rest.as_bytes().get(j + 1).is_some_and(u8::is_ascii_digit);
                if (c == b'.' && !next_digit) || c == b';' || c == b')' || c == b'\n' {
                    break;
                }
                j += 1;
            }
            j
        });
        let cited = section_numbers(&rest[..stop]);
        out.push((name.to_string(), cited));
    }
    out
}

/// The section numbers in `text`: each `§n` or `§n.m`, and the end of a range `§4–5`.
fn section_numbers(text: &str) -> Vec<String> {
    let number = |part: &str| -> String {
        let n: String = part
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        n.trim_end_matches('.').to_string()
    };
    let mut cited = Vec::new();
    for part in text.split('§').skip(1) {
        let first = number(part);
        if first.is_empty() {
            continue;
        }
        let after = &part[first.len()..];
        cited.push(first);
        if let Some(end) = after.strip_prefix('–').map(number) {
            if !end.is_empty() {
                cited.push(end);
            }
        }
    }
    cited
}

/// `text` without the citations that name a document (what is left holds the bare `§n`).
fn without_named_citations(text: &str) -> String {
    text.lines()
        .map(|line| match line.find(".md") {
            Some(i) => &line[..i],
            None => line,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Where a cited name is looked up: as written from the root, else in `docs/`, else by file
/// name anywhere in the repository's documents.
fn resolve(name: &str, docs: &[String]) -> Option<PathBuf> {
    let direct = root().join(name);
    if direct.exists() {
        return Some(direct);
    }
    let in_docs = root().join("docs").join(name);
    if in_docs.exists() {
        return Some(in_docs);
    }
    let file = name.rsplit('/').next().unwrap_or(name);
    docs.iter()
        .find(|d| d.rsplit('/').next() == Some(file))
        .map(|d| root().join(d))
}

#[test]
fn every_cited_document_and_section_exists() {
    let mut cited_in = Vec::new();
    for dir in ["src", "tests", "scripts", "examples", "docs"] {
        files(
            &root().join(dir),
            &[".rs", ".py", ".md", ".sh"],
            &mut cited_in,
        );
    }
    for top in ["README.md", "ARCHITECTURE.md", "build.rs"] {
        cited_in.push(top.to_string());
    }
    let mut docs = Vec::new();
    files(&root(), &[".md"], &mut docs);
    let numerics =
        sections(&fs::read_to_string(root().join("docs/NUMERICS.md")).expect("docs/NUMERICS.md"));
    let mut problems = Vec::new();
    for source in cited_in.iter().filter(|s| *s != "tests/tidy.rs") {
        let text = fs::read_to_string(root().join(source)).expect("readable");
        for (name, numbers) in citations(&text) {
            let Some(path) = resolve(&name, &docs) else {
                problems.push(format!("{source} cites {name}, which does not exist"));
                continue;
            };
            let headings = sections(&fs::read_to_string(&path).expect("readable"));
            for n in numbers {
                if !headings.contains(&n) {
                    problems.push(format!(
                        "{source} cites {name} §{n}, which has no such section"
                    ));
                }
            }
        }
        if source.starts_with("src/") {
            for n in section_numbers(&without_named_citations(&text)) {
                if !numerics.contains(&n) {
                    problems.push(format!(
                        "{source} cites §{n} (of docs/NUMERICS.md), which has no such section"
                    ));
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_physics_never_names_the_fmi_layer() {
    let mut physics = Vec::new();
    files(&root().join("src/model"), &[".rs"], &mut physics);
    let offenders: Vec<_> = physics
        .iter()
        .filter(|f| {
            fs::read_to_string(root().join(f))
                .expect("readable")
                .lines()
                .filter(|l| !l.trim_start().starts_with("//"))
                .any(|l| l.contains("fmi2::") || l.contains("mod fmi2"))
        })
        .collect();
    assert!(
        offenders.is_empty(),
        "src/model names the FMI layer in {offenders:?}"
    );
}

#[test]
fn unsafe_code_is_forbidden_outside_the_fmi_exports() {
    // The FMI exports hold all of the library's unsafe code; the crate root and the FMI
    // layer's module list hold no code; the benchmark calls the exports as a C importer does.
    let exempt = [
        "src/lib.rs",
        "src/fmi2/mod.rs",
        "src/fmi2/ffi.rs",
        "src/bin/towed-bench.rs",
    ];
    let mut sources = Vec::new();
    files(&root().join("src"), &[".rs"], &mut sources);
    let forbids = |f: &str| {
        fs::read_to_string(root().join(f))
            .map(|t| t.contains("#![forbid(unsafe_code)]"))
            .unwrap_or(false)
    };
    let mut unguarded = Vec::new();
    for f in &sources {
        if exempt.contains(&f.as_str()) {
            continue;
        }
        // A module's `forbid` covers the files below its folder.
        let mut guarded = forbids(f);
        let mut dir = Path::new(f).parent();
        while let Some(d) = dir.filter(|d| !guarded && d.as_os_str() != "src") {
            guarded = forbids(&format!("{}/mod.rs", d.display()));
            dir = d.parent();
        }
        if !guarded {
            unguarded.push(f.clone());
        }
    }
    assert!(
        unguarded.is_empty(),
        "these files are not under #![forbid(unsafe_code)]: {unguarded:?}"
    );
    for f in ["src/lib.rs", "src/fmi2/mod.rs"] {
        let text = fs::read_to_string(root().join(f)).expect("readable");
        assert!(
            !text
                .lines()
                .any(|l| l.contains("unsafe {") || l.contains("unsafe fn")),
            "{f} holds unsafe code"
        );
    }
}

/// The methods of f64 (and f32) that call the platform's maths library or fuse operations: their
/// last bits differ between hosts (C libraries, versions, FMA or not), so nothing that reaches
/// a state may call them (clippy.toml).
const PLATFORM_MATHS: [&str; 27] = [
    "sin", "cos", "tan", "sin_cos", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
    "asinh", "acosh", "atanh", "exp", "exp2", "exp_m1", "ln", "log", "log2", "log10", "ln_1p",
    "powf", "powi", "cbrt", "hypot", "mul_add",
];

#[test]
fn platform_maths_is_denied_by_clippy_in_the_library() {
    let config = fs::read_to_string(root().join("clippy.toml")).expect("clippy.toml");
    let denied: BTreeSet<String> = config
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| l.split("path = \"").nth(1))
        .filter_map(|r| r.split('"').next())
        .map(str::to_string)
        .collect();
    for ty in ["f64", "f32"] {
        for f in PLATFORM_MATHS {
            let path = format!("{ty}::{f}");
            assert!(denied.contains(&path), "clippy.toml does not deny {path}");
        }
    }
    let script = fs::read_to_string(root().join("scripts/test.sh")).expect("scripts/test.sh");
    assert!(
        script.lines().any(|l| !l.trim_start().starts_with('#')
            && l.contains("cargo clippy --release --all-targets -- -D warnings")),
        "scripts/test.sh does not run clippy with -D warnings"
    );
    // In the library, an exemption belongs to a test module (an oracle), never to the code.
    let mut sources = Vec::new();
    files(&root().join("src"), &[".rs"], &mut sources);
    let mut exempt = Vec::new();
    for f in &sources {
        let text = fs::read_to_string(root().join(f)).expect("readable");
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        if code.contains("disallowed_methods") {
            exempt.push(f.clone());
        }
    }
    assert!(
        exempt.is_empty(),
        "these files allow the platform's maths outside their tests: {exempt:?}"
    );
}

#[test]
fn the_citation_reader_finds_names_and_sections() {
    let text = "see `NUMERICS.md` §4.2 and §5; also docs/VALIDATION.md. Not a.md (lower case), \
                nor \"OUT.md\" (a file name in code).";
    let found = citations(text);
    assert_eq!(
        found,
        vec![
            (
                "NUMERICS.md".to_string(),
                vec!["4.2".to_string(), "5".to_string()]
            ),
            ("docs/VALIDATION.md".to_string(), vec![]),
        ]
    );
    let doc = "# Title\n## 4. Discrete scheme\n### 4.2 Interior\n## §5 Cells\ntext\n## Notes\n";
    assert_eq!(
        sections(doc),
        ["4", "4.2", "5"].iter().map(|s| s.to_string()).collect()
    );
    assert_eq!(
        section_numbers("(§7–9) and §4.1, §2."),
        ["7", "9", "4.1", "2"]
    );
    assert_eq!(
        section_numbers(&without_named_citations("x (§5.2)\n`A.md` §3")),
        ["5.2"]
    );
    let map = "## Code map\n\n```\nbuild.rs   packaging\nsrc/model/   physics\n  a.rs, b.rs   two\n  scheme/   sub\n    c.rs   deep\nsrc/lib.rs   docs\n```\n";
    let named = code_map_paths(map);
    for want in [
        "build.rs",
        "src/model/a.rs",
        "src/model/b.rs",
        "src/model/scheme/c.rs",
        "src/lib.rs",
    ] {
        assert!(named.contains(want), "{want} not read from {named:?}");
    }
}
