//! The files an MJCF model names stay inside the models directory, like the model itself.
//!
//! Before a client's model is handed to MuJoCo, every file it would open is checked: the
//! `<include file=…>`s (recursively, through the included files), every asset attribute whose
//! name starts with `file` (`<mesh file>`, `<hfield file>`, `<skin file>`, `<texture file>` and
//! the six cube faces `fileright` … `fileback`) and the compiler's directories (`meshdir`,
//! `texturedir`, `assetdir`). MuJoCo 2.2.2 resolves them against the main model's directory (and
//! the compiler directories); to stay on the safe side each path is checked against every base it
//! could be resolved from — the main model's directory, the naming file's directory, each with
//! and without each compiler directory. A path must be relative, and both its lexical form and,
//! when it exists, its real path (symlinks resolved) must lie inside the models directory.
//!
//! The XML is scanned the way tinyxml2 (MuJoCo's parser) reads it — comments, CDATA, processing
//! instructions and declarations skipped, attribute values in either quote with the predefined
//! and numeric character references decoded — so that a value written as
//! `&#46;&#46;/secret.xml` is seen as `../secret.xml`.

use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

use crate::{Error, Result};

/// Most files one model may pull in through `<include>` (a guard against include cycles).
const MAX_INCLUDED_FILES: usize = 256;

/// One attribute of one element.
#[derive(Debug, PartialEq)]
struct Attribute {
    element: String,
    name: String,
    value: String,
}

/// Checks that `model` (a real path inside `root`, the real models directory) names no file
/// outside `root`.
///
/// # Errors
/// [`Error::ModelFileEscape`] naming the file, element, attribute and value; [`Error::LimitExceeded`]
/// past [`MAX_INCLUDED_FILES`] included files.
pub fn check_model_files(root: &Path, model: &Path) -> Result<()> {
    let main_dir = model.parent().unwrap_or(root).to_path_buf();
    let mut queue = vec![model.to_path_buf()];
    let mut seen: HashSet<PathBuf> = HashSet::new();
    // (naming file, its attribute) for every asset file, checked once the compiler dirs are known.
    let mut assets: Vec<(PathBuf, Attribute)> = Vec::new();
    let mut dirs: Vec<String> = Vec::new();
    while let Some(file) = queue.pop() {
        if !seen.insert(file.clone()) {
            continue;
        }
        if seen.len() > MAX_INCLUDED_FILES {
            return Err(Error::LimitExceeded(format!(
                "the model includes more than {MAX_INCLUDED_FILES} files (an include cycle?)"
            )));
        }
        // A file that cannot be read is left to MuJoCo, which reports it.
        let Ok(text) = std::fs::read_to_string(&file) else { continue };
        let file_dir = file.parent().unwrap_or(root).to_path_buf();
        for attr in attributes(&text) {
            let escape = || escape_error(root, &file, &attr);
            let name = attr.name.to_ascii_lowercase();
            if name.starts_with("file") {
                if attr.element.eq_ignore_ascii_case("include") {
                    for base in [&main_dir, &file_dir] {
                        let target = confined(root, base, &attr.value).ok_or_else(escape)?;
                        if target.is_file() {
                            queue.push(target);
                        }
                    }
                } else {
                    assets.push((file.clone(), attr));
                }
            } else if attr.element.eq_ignore_ascii_case("compiler") && name.ends_with("dir") {
                for base in [&main_dir, &file_dir] {
                    confined(root, base, &attr.value).ok_or_else(escape)?;
                }
                dirs.push(attr.value);
            }
        }
    }
    for (file, attr) in &assets {
        let file_dir = file.parent().unwrap_or(root).to_path_buf();
        for base in [&main_dir, &file_dir] {
            for dir in std::iter::once("").chain(dirs.iter().map(String::as_str)) {
                let value = Path::new(dir).join(&attr.value);
                if Path::new(&attr.value).is_absolute() || confined(root, base, &value.to_string_lossy()).is_none() {
                    return Err(escape_error(root, file, attr));
                }
            }
        }
    }
    Ok(())
}

fn escape_error(root: &Path, file: &Path, attr: &Attribute) -> Error {
    Error::ModelFileEscape {
        model: file.strip_prefix(root).unwrap_or(file).display().to_string(),
        element: attr.element.clone(),
        attribute: attr.name.clone(),
        value: attr.value.clone(),
    }
}

/// `base/relative` when it stays inside `root`: `relative` is not absolute, its lexical form
/// (`..` applied) is inside, and so is its real path when it exists. `None` otherwise.
fn confined(root: &Path, base: &Path, relative: &str) -> Option<PathBuf> {
    let rel = Path::new(relative);
    if rel.is_absolute() || rel.components().any(|c| matches!(c, Component::Prefix(_) | Component::RootDir)) {
        return None;
    }
    let joined = base.join(rel);
    let mut lexical = PathBuf::new();
    for c in joined.components() {
        match c {
            Component::ParentDir => {
                lexical.pop();
            }
            Component::CurDir => {}
            other => lexical.push(other),
        }
    }
    if !lexical.starts_with(root) {
        return None;
    }
    match joined.canonicalize() {
        Ok(real) if !real.starts_with(root) => None,
        Ok(real) => Some(real),
        Err(_) => Some(lexical),
    }
}

/// Every attribute of every element of an XML text, in document order, values decoded.
fn attributes(text: &str) -> Vec<Attribute> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find('<') {
        rest = &rest[at..];
        // Comments, CDATA, processing instructions, declarations and end tags hold no attributes
        // tinyxml2 would read (longest opener first: "<!--" and "<![CDATA[" before "<!").
        const SKIPPED: [(&str, &str); 5] =
            [("<!--", "-->"), ("<![CDATA[", "]]>"), ("<?", "?>"), ("<!", ">"), ("</", ">")];
        if let Some((open, close)) = SKIPPED.iter().find(|(open, _)| rest.starts_with(open)) {
            match rest[open.len()..].find(close) {
                Some(i) => rest = &rest[open.len() + i + close.len()..],
                None => break,
            }
            continue;
        }
        rest = element(&rest[1..], &mut out);
    }
    out
}

/// Reads one start tag (after its `<`) into `out`; returns the text after it.
fn element<'a>(tag: &'a str, out: &mut Vec<Attribute>) -> &'a str {
    let is_end = |c: char| c.is_whitespace() || c == '/' || c == '>';
    let name_len = tag.find(is_end).unwrap_or(tag.len());
    let element = tag[..name_len].to_string();
    let mut rest = &tag[name_len..];
    loop {
        rest = rest.trim_start();
        if rest.is_empty() || rest.starts_with('>') || rest.starts_with("/>") || rest.starts_with('<') {
            return rest;
        }
        let attr_len = rest.find(|c: char| c.is_whitespace() || c == '=' || c == '>' || c == '/').unwrap_or(rest.len());
        if attr_len == 0 {
            return &rest[1..]; // a stray '/' or '=': malformed, tinyxml2 refuses it
        }
        let name = rest[..attr_len].to_string();
        rest = rest[attr_len..].trim_start();
        let Some(after_eq) = rest.strip_prefix('=') else { continue };
        rest = after_eq.trim_start();
        let Some(quote) = rest.chars().next().filter(|&q| q == '"' || q == '\'') else { return rest };
        let Some(end) = rest[1..].find(quote) else { return "" };
        out.push(Attribute { element: element.clone(), name, value: decode(&rest[1..1 + end]) });
        rest = &rest[1 + end + 1..];
    }
}

/// Decodes the character references tinyxml2 decodes: `&lt; &gt; &amp; &quot; &apos;` and
/// `&#N;` / `&#xH;`. Anything else stays as written.
fn decode(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    let mut rest = value;
    while let Some(at) = rest.find('&') {
        out.push_str(&rest[..at]);
        rest = &rest[at..];
        let decoded = rest.find(';').and_then(|end| {
            let entity = &rest[1..end];
            let c = match entity {
                "lt" => Some('<'),
                "gt" => Some('>'),
                "amp" => Some('&'),
                "quot" => Some('"'),
                "apos" => Some('\''),
                _ => entity.strip_prefix('#').and_then(|num| {
                    let code = match num.strip_prefix(['x', 'X']) {
                        Some(hex) => u32::from_str_radix(hex, 16).ok(),
                        None => num.parse().ok(),
                    };
                    code.and_then(char::from_u32)
                }),
            };
            c.map(|c| (c, end + 1))
        });
        match decoded {
            Some((c, len)) => {
                out.push(c);
                rest = &rest[len..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn attr(element: &str, name: &str, value: &str) -> Attribute {
        Attribute { element: element.into(), name: name.into(), value: value.into() }
    }

    #[test]
    fn the_scanner_reads_attributes_as_tinyxml2_does() {
        let xml = r#"<?xml version="1.0"?>
            <!-- <include file="/commented/out.xml"/> -->
            <!DOCTYPE mujoco>
            <mujoco model='m'>
              <compiler meshdir = "meshes" />
              <![CDATA[ <include file="/in/cdata.xml"/> ]]>
              <include file="&#46;&#x2E;/up.xml"/>
              <asset><texture name="t" fileup='a&amp;b.png' type="cube"/></asset>
            </mujoco>"#;
        assert_eq!(
            attributes(xml),
            vec![
                attr("mujoco", "model", "m"),
                attr("compiler", "meshdir", "meshes"),
                attr("include", "file", "../up.xml"),
                attr("texture", "name", "t"),
                attr("texture", "fileup", "a&b.png"),
                attr("texture", "type", "cube"),
            ]
        );
        assert_eq!(decode("&bogus; &#xZZ; &lt;"), "&bogus; &#xZZ; <");
    }

    #[test]
    fn files_outside_the_models_directory_are_refused_and_inside_ones_pass() {
        let tmp = tempfile::tempdir().unwrap();
        let outside = tmp.path().join("outside.xml");
        std::fs::write(&outside, "<mujoco/>").unwrap();
        let root = tmp.path().join("models");
        std::fs::create_dir_all(root.join("robot/parts")).unwrap();
        let root = root.canonicalize().unwrap();
        std::fs::write(root.join("robot/parts/arm.xml"), r#"<mujoco><include file="robot/parts/hand.xml"/></mujoco>"#)
            .unwrap();
        std::fs::write(root.join("robot/parts/hand.xml"), "<mujoco/>").unwrap();
        std::fs::write(root.join("shared.xml"), "<mujoco/>").unwrap();
        std::os::unix::fs::symlink(&outside, root.join("link.xml")).unwrap();
        let check = |name: &str, body: &str| {
            let path = root.join(name);
            std::fs::write(&path, body).unwrap();
            check_model_files(&root, &path)
        };
        // Inside: relative includes (also up and back into the models directory) and assets.
        check(
            "robot/ok.xml",
            r#"<mujoco><compiler meshdir="parts"/><include file="parts/arm.xml"/><include file="../shared.xml"/>
               <asset><mesh file="arm.stl"/></asset></mujoco>"#,
        )
        .unwrap();
        for (body, attribute) in [
            (r#"<mujoco><include file="../outside.xml"/></mujoco>"#, "file"),
            (r#"<mujoco><include file="/etc/passwd"/></mujoco>"#, "file"),
            (r#"<mujoco><include file="link.xml"/></mujoco>"#, "file"),
            (r#"<mujoco><include file="&#46;&#46;/outside.xml"/></mujoco>"#, "file"),
            (r#"<mujoco><asset><mesh file="../../etc/x.stl"/></asset></mujoco>"#, "file"),
            (r#"<mujoco><asset><texture type="cube" fileback="/tmp/x.png"/></asset></mujoco>"#, "fileback"),
            (r#"<mujoco><compiler meshdir="/usr/share"/></mujoco>"#, "meshdir"),
            (r#"<mujoco><compiler texturedir="../.."/></mujoco>"#, "texturedir"),
        ] {
            match check("bad.xml", body) {
                Err(Error::ModelFileEscape { model, attribute: a, .. }) => {
                    assert_eq!((model.as_str(), a.as_str()), ("bad.xml", attribute), "{body}")
                }
                other => panic!("{body}: {other:?}"),
            }
        }
        // Through an include: the included file's own include is checked too.
        std::fs::write(root.join("robot/parts/evil.xml"), r#"<mujoco><include file="../outside.xml"/></mujoco>"#)
            .unwrap();
        let err = check("nested.xml", r#"<mujoco><include file="robot/parts/evil.xml"/></mujoco>"#).unwrap_err();
        assert!(err.to_string().starts_with("robot/parts/evil.xml: <include file=\"../outside.xml\">"), "{err}");
        // A cycle ends (each file is read once).
        check("cycle.xml", r#"<mujoco><include file="cycle.xml"/></mujoco>"#).unwrap();
    }
}
