//! Every relative link and image of the repository's Markdown (README,
//! CONTRIBUTING, CHANGELOG and docs/) names a file or folder that exists in
//! the repository.

use std::path::{Path, PathBuf};

/// The Markdown files the check reads: the top-level pages and everything
/// below docs/.
fn pages(root: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> =
        ["README.md", "CONTRIBUTING.md", "CHANGELOG.md", "examples/README.md"].iter().map(|p| root.join(p)).collect();
    let mut dirs = vec![root.join("docs")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                out.push(path);
            }
        }
    }
    out.retain(|p| p.exists());
    out
}

/// The text of `page` without fenced code blocks and inline code spans
/// (their brackets are code, not links).
fn prose(page: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in page.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            let mut code = false;
            out.extend(line.chars().filter(|&c| {
                if c == '`' {
                    code = !code;
                }
                !code && c != '`'
            }));
            out.push('\n');
        }
    }
    out
}

/// The targets of the links and images `[text](target)` of `text`.
fn targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(k) = rest.find("](") {
        let after = &rest[k + 2..];
        let end = after.find(')').unwrap_or(after.len());
        let target = after[..end].split_whitespace().next().unwrap_or("");
        out.push(target.to_string());
        rest = &after[end..];
    }
    out
}

#[test]
fn every_relative_link_and_image_in_the_docs_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let inside = root.canonicalize().unwrap();
    let (mut checked, mut broken) = (0, Vec::new());
    for page in pages(root) {
        let text = std::fs::read_to_string(&page).unwrap();
        for target in targets(&prose(&text)) {
            let external = ["http://", "https://", "mailto:"].iter().any(|s| target.starts_with(s));
            let path = target.split('#').next().unwrap_or("");
            if external || path.is_empty() {
                continue;
            }
            checked += 1;
            let name = page.strip_prefix(root).unwrap().display();
            match page.parent().unwrap().join(path).canonicalize() {
                Err(_) => broken.push(format!("{name}: {target}")),
                Ok(p) if !p.starts_with(&inside) => broken.push(format!("{name}: {target} (outside the repository)")),
                Ok(_) => {}
            }
        }
    }
    println!("{checked} relative links and images checked");
    assert!(checked >= 10, "only {checked} links found: is the scan right?");
    assert!(broken.is_empty(), "links to nothing:\n{}", broken.join("\n"));
}

#[test]
fn the_link_scan_finds_links_and_skips_code() {
    let page = "See [the guide](docs/a.md#top) and ![a picture](b.png \"title\").\n\
                ```toml\nx = [1](not/a/link)\n```\nand `[c](not/either)` but [d](e.md).\n";
    assert_eq!(targets(&prose(page)), ["docs/a.md#top", "b.png", "e.md"]);
}
