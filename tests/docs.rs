//! The documentation of the core stays true to the code: every section of docs/NUMERICS.md cited in
//! the sources and tests names a section that exists, and every source file of the physics
//! (`src/model/`) is in ARCHITECTURE.md's code map.

use std::fs;
use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_cited_numerics_section_exists() {
    let doc = fs::read_to_string(root().join("docs/NUMERICS.md")).unwrap();
    let sections: Vec<String> = doc
        .lines()
        .filter(|l| l.starts_with('#'))
        .filter_map(|l| l.split('§').nth(1))
        .map(|s| s.split_whitespace().next().unwrap_or("").to_string())
        .collect();
    let mut sources = Vec::new();
    files(&root().join("src"), &mut sources);
    files(&root().join("tests"), &mut sources);
    // The citation's two forms, with and without the backticks (built here so that
    // this file does not match itself).
    let forms = [
        format!("NUMERICS.md{} §", '`'),
        format!("NUMERICS.md{}§", ' '),
    ];
    let mut cited = 0;
    for p in sources {
        let text = fs::read_to_string(&p).unwrap();
        for form in &forms {
            for (k, _) in text.match_indices(form.as_str()) {
                let rest = &text[k + form.len()..];
                // "§4.1", "§4.1–4.2", "§3–5", "§7, §8" …: the first number is the section cited.
                let id: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.')
                    .collect();
                let id = id.trim_end_matches('.');
                assert!(
                    sections.iter().any(|s| s == id),
                    "{}: cites §{id}, which docs/NUMERICS.md does not have ({sections:?})",
                    p.display()
                );
                cited += 1;
            }
        }
    }
    assert!(cited > 10, "{cited} citations found");
}

#[test]
fn every_physics_source_file_is_in_the_code_map() {
    let arch = fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let mut sources = Vec::new();
    files(&root().join("src/model"), &mut sources);
    for p in sources {
        let name = p.file_name().unwrap().to_str().unwrap();
        let dir = p.parent().unwrap().file_name().unwrap().to_str().unwrap();
        let listed = if name == "mod.rs" {
            dir == "model" || arch.contains(&format!("{dir}/"))
        } else {
            arch.contains(name)
        };
        assert!(
            listed,
            "{} is missing from ARCHITECTURE.md's code map",
            p.display()
        );
    }
}
