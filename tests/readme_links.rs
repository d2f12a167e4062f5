//! Every relative link in `README.md` and `docs/*.md` must resolve in a fresh clone: the file
//! it names exists, lies inside the repository (a link through `../` to something beside the
//! clone resolves on a developer's machine and nowhere else), and an `#anchor` into a Markdown
//! file names one of its headings. Links to web addresses are not followed.

use std::fs;
use std::path::{Component, Path, PathBuf};

/// The Markdown files whose links are checked, relative to the repository root.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md")];
    let mut docs: Vec<PathBuf> = fs::read_dir(root.join("docs"))
        .map(|dir| {
            dir.filter_map(|e| e.ok())
                .map(|e| PathBuf::from("docs").join(e.file_name()))
                .filter(|p| p.extension().is_some_and(|x| x == "md"))
                .collect()
        })
        .unwrap_or_default();
    docs.sort();
    files.extend(docs);
    files
}

/// A line with its code spans (text between backticks) taken out, so that `](` inside code
/// is not read as a link.
fn without_code_spans(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut in_code = false;
    for c in line.chars() {
        if c == '`' {
            in_code = !in_code;
        } else if !in_code {
            out.push(c);
        }
    }
    out
}

/// Whether a line opens or closes a fenced code block.
fn is_fence(line: &str) -> bool {
    let t = line.trim_start();
    t.starts_with("```") || t.starts_with("~~~")
}

/// The link targets of a Markdown text with their line numbers: inline links and images
/// `[text](target)` and reference definitions `[name]: target`, outside code.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for (k, raw) in text.lines().enumerate() {
        if is_fence(raw) {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        let line = without_code_spans(raw);
        let mut rest = line.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            out.push((k + 1, after[..end].to_string()));
            rest = &after[end + 1..];
        }
        let t = line.trim_start();
        if t.starts_with('[')
            && let Some(at) = t.find("]: ")
        {
            out.push((k + 1, t[at + 3..].to_string()));
        }
    }
    out
}

/// The target's path and anchor: a title (`path "title"`) and angle brackets dropped.
fn split_target(target: &str) -> (String, Option<String>) {
    let t = target.trim();
    let t = t.split_once(" \"").map_or(t, |(path, _)| path);
    let t = t.trim_start_matches('<').trim_end_matches('>');
    match t.split_once('#') {
        Some((path, anchor)) => (path.to_string(), Some(anchor.to_string())),
        None => (t.to_string(), None),
    }
}

fn is_external(target: &str) -> bool {
    let t = target.trim();
    ["http://", "https://", "mailto:", "rerun+http://"]
        .iter()
        .any(|s| t.starts_with(*s))
}

/// `link` (relative to the directory `from`, both relative to the root) as a path relative to
/// the root, or `None` when it climbs out of the repository.
fn resolve(from: &Path, link: &str) -> Option<PathBuf> {
    let mut parts: Vec<String> = from
        .components()
        .filter_map(|c| match c {
            Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
            _ => None,
        })
        .collect();
    for c in Path::new(link).components() {
        match c {
            Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            Component::CurDir => {}
            Component::ParentDir => {
                parts.pop()?;
            }
            // An absolute path is not a link that works in a clone.
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    Some(parts.iter().collect())
}

/// GitHub's anchor for a heading: lower case, spaces to hyphens, other punctuation dropped.
fn slug(heading: &str) -> String {
    let mut s = String::new();
    for c in heading.trim().chars() {
        if c.is_alphanumeric() {
            s.extend(c.to_lowercase());
        } else if c == ' ' || c == '-' {
            s.push('-');
        } else if c == '_' {
            s.push('_');
        }
    }
    s
}

/// The anchors of a Markdown file's headings (outside code blocks).
fn anchors(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut fenced = false;
    for line in text.lines() {
        if is_fence(line) {
            fenced = !fenced;
            continue;
        }
        if !fenced && line.starts_with('#') {
            out.push(slug(line.trim_start_matches('#')));
        }
    }
    out
}

/// Every broken link of the document `doc` (relative to `root`), as messages.
fn broken_links(root: &Path, doc: &Path) -> Vec<String> {
    let text = match fs::read_to_string(root.join(doc)) {
        Ok(t) => t,
        Err(e) => return vec![format!("{}: cannot read: {e}", doc.display())],
    };
    let dir = doc.parent().unwrap_or(Path::new(""));
    let mut bad = Vec::new();
    for (line, target) in link_targets(&text) {
        if is_external(&target) {
            continue;
        }
        let (path, anchor) = split_target(&target);
        let at = format!("{}:{line}: `{target}`", doc.display());
        // A link to an anchor of this same file.
        let file = if path.is_empty() {
            Some(doc.to_path_buf())
        } else {
            resolve(dir, &path)
        };
        let Some(file) = file else {
            bad.push(format!("{at} leaves the repository"));
            continue;
        };
        let full = root.join(&file);
        if !full.exists() {
            bad.push(format!("{at}: {} does not exist", file.display()));
            continue;
        }
        if let Some(anchor) = anchor
            && full.extension().is_some_and(|x| x == "md")
        {
            let target_text = fs::read_to_string(&full).unwrap_or_default();
            if !anchors(&target_text).contains(&anchor) {
                bad.push(format!("{at}: no heading #{anchor} in {}", file.display()));
            }
        }
    }
    bad
}

#[test]
fn every_relative_link_in_the_readme_and_docs_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let docs = documents(root);
    assert!(
        docs.len() > 1,
        "expected README.md and docs/*.md, found {docs:?}"
    );
    let bad: Vec<String> = docs.iter().flat_map(|d| broken_links(root, d)).collect();
    assert!(
        bad.is_empty(),
        "{} broken link(s) in {} file(s):\n{}",
        bad.len(),
        docs.len(),
        bad.join("\n")
    );
}

/// The check itself can fail: a scratch tree with one good link and three broken ones.
#[test]
fn the_check_reports_missing_files_escapes_and_bad_anchors() {
    let root = std::env::temp_dir().join(format!("sphview-links-{}", std::process::id()));
    let _ = fs::remove_dir_all(&root);
    fs::create_dir_all(root.join("docs")).expect("scratch dir");
    fs::write(root.join("docs/a.md"), "# A page\n\n## Some section\n").expect("write");
    fs::write(
        root.join("README.md"),
        "See [a](docs/a.md#some-section), [gone](docs/missing.md), \
         [outside](../shared/docs/scheme.md) and [anchor](docs/a.md#nowhere).\n\
         `[not a link](nowhere.md)` and [web](https://example.org/x.md).\n\
         ```\n[in a fence](nowhere.md)\n```\n",
    )
    .expect("write");
    let bad = broken_links(&root, Path::new("README.md"));
    let _ = fs::remove_dir_all(&root);
    assert_eq!(bad.len(), 3, "{bad:#?}");
    assert!(
        bad[0].contains("docs/missing.md does not exist"),
        "{}",
        bad[0]
    );
    assert!(bad[1].contains("leaves the repository"), "{}", bad[1]);
    assert!(bad[2].contains("no heading #nowhere"), "{}", bad[2]);
}

#[test]
fn anchors_follow_github_slugs() {
    assert_eq!(slug(" Options at a glance"), "options-at-a-glance");
    assert_eq!(slug(" The study, rerun"), "the-study-rerun");
    assert_eq!(
        slug(" Validation (measured here)"),
        "validation-measured-here"
    );
    assert_eq!(
        slug(" Another SPH code on Toro's test 3"),
        "another-sph-code-on-toros-test-3"
    );
}
