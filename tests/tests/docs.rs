//! The book in `docs/` (mdBook): every page `SUMMARY.md` lists exists, every page under
//! `docs/src` is listed (mdBook renders no other), and every relative link in the book's pages
//! and in the READMEs that point into it resolves to a file; a link with an anchor into a
//! markdown page must name one of its headings, as mdBook makes their ids (lowercase, spaces to
//! `-`, punctuation other than `-` and `_` dropped, a repeated heading's id suffixed `-1`, `-2`,
//! …). Only `std`, so that it runs without the network and before anything else is built.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn docs() -> PathBuf {
    root().join("docs")
}

/// `path` with `.` and `..` folded away (without touching the file system).
fn normalise(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            c => out.push(c),
        }
    }
    out
}

/// `path` relative to the repository root, for messages.
fn shown(path: &Path) -> String {
    let root = normalise(&root());
    let p = normalise(path);
    p.strip_prefix(&root)
        .map_or_else(|_| p.display().to_string(), |r| r.display().to_string())
}

/// A line with its inline code spans (`` `…` ``, ``` ``…`` ```) blanked out.
fn without_inline_code(line: &str) -> String {
    let chars: Vec<char> = line.chars().collect();
    let mut out = String::with_capacity(line.len());
    let mut i = 0;
    while i < chars.len() {
        if chars[i] != '`' {
            out.push(chars[i]);
            i += 1;
            continue;
        }
        let run = chars[i..].iter().take_while(|&&c| c == '`').count();
        // the closing run of the same length, if any
        let mut j = i + run;
        let mut close = None;
        while j < chars.len() {
            if chars[j] == '`' {
                let r = chars[j..].iter().take_while(|&&c| c == '`').count();
                if r == run {
                    close = Some(j);
                    break;
                }
                j += r;
            } else {
                j += 1;
            }
        }
        match close {
            Some(j) => {
                out.push(' ');
                i = j + run;
            }
            None => {
                out.extend(&chars[i..i + run]);
                i += run;
            }
        }
    }
    out
}

/// The lines of a markdown text outside fenced code blocks, numbered from 1.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut fence: Option<(char, usize)> = None;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let marker = t.chars().next().filter(|c| *c == '`' || *c == '~');
        if let Some(m) = marker {
            let run = t.chars().take_while(|c| *c == m).count();
            if run >= 3 {
                match fence {
                    None => {
                        fence = Some((m, run));
                        continue;
                    }
                    Some((fm, fr)) if fm == m && run >= fr && t[run..].trim().is_empty() => {
                        fence = None;
                        continue;
                    }
                    _ => {}
                }
            }
        }
        if fence.is_none() {
            out.push((n + 1, line));
        }
    }
    out
}

/// Link targets of a markdown text, with their line numbers: inline links `[text](target)`
/// (and images) and reference definitions `[name]: target`, outside code.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in prose_lines(text) {
        let line = without_inline_code(line);
        let t = line.trim_start();
        if t.starts_with('[')
            && let Some(p) = t.find("]: ")
        {
            let target = t[p + 3..].split_whitespace().next().unwrap_or("");
            out.push((n, target.trim_matches(['<', '>']).to_string()));
            continue;
        }
        let mut rest = line.as_str();
        while let Some(p) = rest.find("](") {
            let after = &rest[p + 2..];
            let target = if let Some(inner) = after.strip_prefix('<') {
                inner.split('>').next().unwrap_or("")
            } else {
                let end = after
                    .find(|c: char| c == ')' || c.is_whitespace())
                    .unwrap_or(after.len());
                &after[..end]
            };
            out.push((n, target.to_string()));
            rest = after;
        }
    }
    out
}

/// The mdBook id of a heading's text.
fn slug(heading: &str) -> String {
    heading
        .chars()
        .filter_map(|c| {
            if c.is_alphanumeric() || c == '_' || c == '-' {
                Some(c.to_lowercase().collect::<String>())
            } else if c.is_whitespace() {
                Some("-".to_string())
            } else {
                None
            }
        })
        .collect()
}

/// A heading's text as rendered: links reduced to their text, inline code to its content.
fn heading_text(raw: &str) -> String {
    let mut s = String::new();
    let mut rest = raw;
    // [text](target) -> text
    while let Some(open) = rest.find('[') {
        let Some(mid) = rest[open..].find("](") else {
            break;
        };
        let Some(close) = rest[open + mid..].find(')') else {
            break;
        };
        s.push_str(&rest[..open]);
        s.push_str(&rest[open + 1..open + mid]);
        rest = &rest[open + mid + close + 1..];
    }
    s.push_str(rest);
    s.replace('`', "")
}

/// The anchors mdBook gives the headings of a markdown text.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    for (_, line) in prose_lines(text) {
        let hashes = line.chars().take_while(|c| *c == '#').count();
        if hashes == 0 || hashes > 6 || !line[hashes..].starts_with(' ') {
            continue;
        }
        let h = line[hashes..].trim().trim_end_matches('#').trim();
        // an explicit id: `## Title {#id}`
        if let (Some(open), true) = (h.rfind("{#"), h.ends_with('}')) {
            out.insert(h[open + 2..h.len() - 1].to_string());
            continue;
        }
        let id = slug(&heading_text(h));
        let n = seen.entry(id.clone()).or_insert(0);
        out.insert(if *n == 0 {
            id.clone()
        } else {
            format!("{id}-{n}")
        });
        *n += 1;
    }
    out
}

/// Whether `target` is a link this test checks: relative, into the file tree.
fn is_local(target: &str) -> bool {
    !(target.is_empty()
        || target.contains("://")
        || target.starts_with("mailto:")
        || target.starts_with('/'))
}

/// Checks every local link of the markdown file `page`; failures name the page, the line and
/// the link.
fn check_links(page: &Path, failures: &mut Vec<String>) {
    let text = match std::fs::read_to_string(page) {
        Ok(t) => t,
        Err(e) => {
            failures.push(format!("{}: cannot be read: {e}", shown(page)));
            return;
        }
    };
    let dir = page.parent().expect("a page has a folder");
    for (line, target) in links(&text) {
        if !is_local(&target) {
            continue;
        }
        let (path, anchor) = match target.split_once('#') {
            Some((p, a)) => (p, Some(a)),
            None => (target.as_str(), None),
        };
        let file = if path.is_empty() {
            page.to_path_buf()
        } else {
            normalise(&dir.join(path))
        };
        if !file.exists() {
            failures.push(format!(
                "{}:{line}: link `{target}`: {} does not exist",
                shown(page),
                shown(&file)
            ));
            continue;
        }
        let Some(anchor) = anchor else { continue };
        if file.extension().is_none_or(|e| e != "md") {
            continue; // an anchor into a source file (a line number): not a heading
        }
        let heads = anchors(&std::fs::read_to_string(&file).unwrap_or_default());
        if !heads.contains(anchor) {
            failures.push(format!(
                "{}:{line}: link `{target}`: {} has no heading with the anchor `#{anchor}`",
                shown(page),
                shown(&file)
            ));
        }
    }
}

/// Every `.md` file under `dir`.
fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", shown(dir)))
        .map(|e| e.expect("a readable folder entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            markdown_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "md") {
            out.push(p);
        }
    }
}

/// The pages `SUMMARY.md` lists, resolved under `docs/src`.
fn summary_pages() -> Vec<(usize, String, PathBuf)> {
    let src = docs().join("src");
    let summary = src.join("SUMMARY.md");
    let text = std::fs::read_to_string(&summary)
        .unwrap_or_else(|e| panic!("{}: {e} (the book's table of contents)", shown(&summary)));
    links(&text)
        .into_iter()
        .filter(|(_, t)| is_local(t))
        .map(|(n, t)| {
            let path = t.split('#').next().unwrap_or("").to_string();
            let file = normalise(&src.join(&path));
            (n, t, file)
        })
        .collect()
}

#[test]
fn every_page_in_the_summary_exists_and_every_page_is_in_the_summary() {
    let pages = summary_pages();
    assert!(
        !pages.is_empty(),
        "docs/src/SUMMARY.md lists no page: is it an mdBook summary?"
    );
    let mut failures = Vec::new();
    for (line, target, file) in &pages {
        if !file.is_file() {
            failures.push(format!(
                "docs/src/SUMMARY.md:{line}: page `{target}`: {} does not exist",
                shown(file)
            ));
        }
    }
    let listed: BTreeSet<PathBuf> = pages.iter().map(|(_, _, f)| f.clone()).collect();
    let mut all = Vec::new();
    markdown_files(&docs().join("src"), &mut all);
    for page in all {
        let page = normalise(&page);
        if page.file_name().is_some_and(|n| n == "SUMMARY.md") {
            continue;
        }
        if !listed.contains(&page) {
            failures.push(format!(
                "{}: not listed in docs/src/SUMMARY.md, so mdBook does not render it",
                shown(&page)
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn every_relative_link_in_the_book_resolves() {
    let mut pages = Vec::new();
    markdown_files(&docs().join("src"), &mut pages);
    assert!(!pages.is_empty(), "no page under docs/src");
    let mut failures = Vec::new();
    for page in &pages {
        check_links(page, &mut failures);
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn the_readmes_links_into_the_book_and_the_tree_resolve() {
    let mut failures = Vec::new();
    for readme in ["README.md", "deploy/README.md", "models/README.md"] {
        let path = root().join(readme);
        if path.is_file() {
            check_links(&path, &mut failures);
        } else if readme == "README.md" {
            failures.push("README.md does not exist".to_string());
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn anchors_are_made_as_mdbook_makes_them() {
    let text = "# Quick start\n\n## 4. Conventions (a promise to users)\n\n```sh\n# not a heading\n```\n\
                ## `poses.csv`\n## Shards and merge\n## Shards and merge\n### A [link](x.md) here\n\
                ## Custom {#mine}\n";
    let a = anchors(text);
    for want in [
        "quick-start",
        "4-conventions-a-promise-to-users",
        "posescsv",
        "shards-and-merge",
        "shards-and-merge-1",
        "a-link-here",
        "mine",
    ] {
        assert!(a.contains(want), "{want} not in {a:?}");
    }
    assert!(!a.contains("not-a-heading"), "{a:?}");
    let l = links("see [a](b.md#c) and `[x](not.md)` and [d](<e f.md>)\n[r]: ../g.toml\n");
    let targets: Vec<&str> = l.iter().map(|(_, t)| t.as_str()).collect();
    assert_eq!(targets, ["b.md#c", "e f.md", "../g.toml"]);
}
