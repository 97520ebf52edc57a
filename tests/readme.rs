//! The README's walkthrough is the script CI runs: every README code block marked
//! `<!-- examples/walkthrough.sh: NAME -->` is, line for line, the part `# >>> NAME` ...
//! `# <<< NAME` of `examples/walkthrough.sh`, and every part of the script is shown.

use std::collections::BTreeMap;

const README: &str = include_str!("../README.md");
const SCRIPT: &str = include_str!("../examples/walkthrough.sh");
const MARK: &str = "<!-- examples/walkthrough.sh: ";

/// The script's parts by name, each line without the indentation of its part.
fn script_parts() -> BTreeMap<String, Vec<String>> {
    let mut parts = BTreeMap::new();
    let mut current: Option<(String, Vec<String>)> = None;
    for line in SCRIPT.lines() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("# >>> ") {
            assert!(current.is_none(), "part {name} opens inside another");
            current = Some((name.to_string(), Vec::new()));
        } else if let Some(name) = t.strip_prefix("# <<< ") {
            let (open, lines) = current.take().expect("a part closes that was not opened");
            assert_eq!(open, name, "part {open} closed as {name}");
            parts.insert(open, lines);
        } else if let Some((_, lines)) = &mut current {
            lines.push(line.to_string());
        }
    }
    assert!(current.is_none(), "a part is not closed");
    parts
        .into_iter()
        .map(|(name, lines)| {
            let indent = lines
                .iter()
                .filter(|l| !l.trim().is_empty())
                .map(|l| l.len() - l.trim_start().len())
                .min()
                .unwrap_or(0);
            let lines = lines
                .iter()
                .map(|l| l.get(indent..).unwrap_or("").trim_end().to_string())
                .collect();
            (name, lines)
        })
        .collect()
}

/// The README's marked blocks by name.
fn readme_blocks() -> BTreeMap<String, Vec<String>> {
    let mut blocks = BTreeMap::new();
    let mut lines = README.lines();
    while let Some(line) = lines.next() {
        let Some(rest) = line.trim().strip_prefix(MARK) else {
            continue;
        };
        let name = rest.trim_end_matches("-->").trim().to_string();
        let fence = lines.next().unwrap_or_default();
        assert_eq!(
            fence.trim(),
            "```sh",
            "the block of {name} is not a sh block"
        );
        let body: Vec<String> = lines
            .by_ref()
            .take_while(|l| l.trim() != "```")
            .map(|l| l.trim_end().to_string())
            .collect();
        assert!(
            blocks.insert(name.clone(), body).is_none(),
            "{name} is shown twice"
        );
    }
    blocks
}

#[test]
fn the_readme_shows_the_walkthrough_script_as_it_runs() {
    let parts = script_parts();
    let blocks = readme_blocks();
    assert!(parts.len() >= 5, "the script has parts: {:?}", parts.keys());
    assert_eq!(
        parts.keys().collect::<Vec<_>>(),
        blocks.keys().collect::<Vec<_>>(),
        "every part of the script is shown in the README, and only those"
    );
    for (name, lines) in &parts {
        let shown = &blocks[name];
        for (k, (a, b)) in lines.iter().zip(shown).enumerate() {
            assert_eq!(
                a,
                b,
                "{name}, line {}: the README differs from the script",
                k + 1
            );
        }
        assert_eq!(
            lines.len(),
            shown.len(),
            "{name}: the README shows {} lines, the script runs {}",
            shown.len(),
            lines.len()
        );
    }
}
