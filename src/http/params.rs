//! Parameters as a query string states them, read strictly: lists of numbers, of names and of
//! object positions, and the learn options of a CSV or raw f32 upload. Every list item must be
//! there and be what the contract says, or the request is refused with 400 `invalid_parameter`
//! naming the parameter and the item: `goal=0.1,,0.3` is not the list `[0.1, 0.3]`, and a
//! trailing comma is not an empty last item that disappears.
//!
//! **The grammar** (the `pattern`s of `openapi.yaml` say the same): a number is
//! `-?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?` (no sign `+`, no bare `.5`, no `NaN` or `inf`, no
//! spaces), and it must be finite as a 64-bit float; a list is one or more items separated by
//! one `,`. Objects are `name:x,y,z` items separated by `;`, each name once.
//!
//! The upload's options become the same [`LearnSettings`] a JSON body gives, and are then
//! checked by the one validation every format goes through ([`LearnSettings::validate`], called
//! by `upload::validate`): a query only differs in how it spells them (`cutoff_hz=0` disables
//! the filter where JSON says `null`; `spaces` is a list).

use super::error::ApiError;
use crate::service::learning::LearnSettings;
use crate::storage::{Boundaries, Space};
use serde::Deserialize;
use std::collections::BTreeMap;

fn invalid(m: String) -> ApiError {
    ApiError::InvalidParameter(m)
}

/// Does `s` follow the number grammar of the module documentation?
fn is_number(s: &str) -> bool {
    let b = s.as_bytes();
    let mut i = usize::from(b.first() == Some(&b'-'));
    let digits = |i: &mut usize| {
        let from = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        *i > from
    };
    if !digits(&mut i) {
        return false;
    }
    if b.get(i) == Some(&b'.') {
        i += 1;
        if !digits(&mut i) {
            return false;
        }
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        i += 1;
        if matches!(b.get(i), Some(b'+' | b'-')) {
            i += 1;
        }
        if !digits(&mut i) {
            return false;
        }
    }
    i == b.len()
}

/// The items of a `sep`-separated list, each of which must be non-empty.
fn items<'a>(s: &'a str, sep: char, what: &str, example: &str) -> Result<Vec<&'a str>, ApiError> {
    if s.is_empty() {
        return Err(invalid(format!(
            "{what} is empty; give it as {example}, or leave it out."
        )));
    }
    let items: Vec<&str> = s.split(sep).collect();
    if let Some(k) = items.iter().position(|i| i.is_empty()) {
        return Err(invalid(format!(
            "{what}: item {} of {s:?} is empty (two separators in a row, or one at an end); give it as {example}.",
            k + 1
        )));
    }
    Ok(items)
}

/// A comma-separated list of one or more finite numbers: `0.1,0.3,-1.2`.
pub fn number_list(s: &str, what: &str) -> Result<Vec<f64>, ApiError> {
    items(s, ',', what, "comma-separated numbers such as 0.1,0.3,-1.2")?
        .into_iter()
        .enumerate()
        .map(|(k, item)| {
            let v = is_number(item)
                .then(|| item.parse::<f64>().ok())
                .flatten()
                .filter(|v| v.is_finite());
            v.ok_or_else(|| {
                invalid(format!(
                    "{what}: item {} ({item:?}) is not a finite number; write numbers as 0.25, -1 or 2.5e-3, comma-separated without spaces.",
                    k + 1
                ))
            })
        })
        .collect()
}

/// `boundaries` of a CSV or raw f32 upload: comma-separated seconds for every trial, or one
/// such list per trial separated by `;`, in the order the trials first appear in the file
/// (`1.8,3.2;1.9,3.4`). Each list is read as strictly as any other number list.
pub fn boundary_lists(s: &str, what: &str) -> Result<Boundaries, ApiError> {
    if !s.contains(';') {
        return Ok(Boundaries::Shared(number_list(s, what)?));
    }
    let lists = items(s, ';', what, "one list per trial such as 1.8,3.2;1.9,3.4")?;
    Ok(Boundaries::PerTrial(
        lists
            .iter()
            .enumerate()
            .map(|(k, list)| {
                number_list(list, &format!("{what} (list {} of {})", k + 1, lists.len()))
            })
            .collect::<Result<_, _>>()?,
    ))
}

/// A comma-separated list of spaces, each once: `joint`, `cartesian` or both.
pub fn space_list(s: &str, what: &str) -> Result<Vec<Space>, ApiError> {
    let mut out = Vec::new();
    for item in items(s, ',', what, "joint, cartesian or joint,cartesian")? {
        let space = Space::parse(item).ok_or_else(|| {
            invalid(format!(
                "{what}: {item:?} is unknown; use joint, cartesian or joint,cartesian."
            ))
        })?;
        if out.contains(&space) {
            return Err(invalid(format!("{what} names {item} twice.")));
        }
        out.push(space);
    }
    Ok(out)
}

/// `glass:0.5,0,-0.24;plate:0.4,0.1,-0.28` as a map from each name to its numbers (how many
/// numbers a position needs is the plan request's check).
pub fn object_list(s: &str) -> Result<BTreeMap<String, Vec<f64>>, ApiError> {
    let example = "name:x,y,z, several separated by ';' (objects=glass:0.5,0,-0.24)";
    let mut out = BTreeMap::new();
    for item in items(s, ';', "objects", example)? {
        let (name, xyz) = item
            .split_once(':')
            .ok_or_else(|| invalid(format!("objects: {item:?} is not {example}.")))?;
        if name.is_empty() || name.trim() != name {
            return Err(invalid(format!(
                "objects: {item:?} needs a name before ':' with no spaces around it."
            )));
        }
        let position = number_list(xyz, &format!("objects ({name})"))?;
        if out.insert(name.to_string(), position).is_some() {
            return Err(invalid(format!("objects names {name} twice.")));
        }
    }
    Ok(out)
}

/// Query parameters of a CSV or raw f32 upload (a JSON upload carries these in its body).
#[derive(Deserialize, Default, PartialEq, Clone)]
#[serde(deny_unknown_fields)]
pub struct UploadQuery {
    /// Subtask boundaries, seconds from each trial's first sample, comma-separated; one list
    /// per trial separated by `;` (see [`boundary_lists`]).
    boundaries: Option<String>,
    layout: Option<String>,
    regression: Option<String>,
    kernels: Option<usize>,
    max_nde: Option<f64>,
    max_kernels: Option<usize>,
    /// 0 disables the filter (JSON's `null`).
    cutoff_hz: Option<f64>,
    /// Comma-separated: joint, cartesian.
    spaces: Option<String>,
    samples: Option<usize>,
    keep_poor_fit: Option<bool>,
}

impl UploadQuery {
    /// The boundaries and the learn settings the query states (defaults for what it leaves
    /// out), not yet validated: every format's settings are validated in one place.
    pub fn into_parts(self) -> Result<(Option<Boundaries>, LearnSettings), ApiError> {
        let d = LearnSettings::default();
        let settings = LearnSettings {
            layout: self.layout.unwrap_or(d.layout),
            regression: self.regression.unwrap_or(d.regression),
            kernels: self.kernels.or(d.kernels),
            max_nde: self.max_nde.unwrap_or(d.max_nde),
            max_kernels: self.max_kernels.unwrap_or(d.max_kernels),
            cutoff_hz: match self.cutoff_hz {
                Some(0.0) => None,
                Some(c) => Some(c),
                None => d.cutoff_hz,
            },
            spaces: match self.spaces {
                Some(s) => space_list(&s, "spaces")?,
                None => d.spaces,
            },
            samples: self.samples.or(d.samples),
            keep_poor_fit: self.keep_poor_fit.unwrap_or(d.keep_poor_fit),
            // The coupling constants are a JSON body's (`options.coupling`, or a relearn).
            coupling: d.coupling,
        };
        let boundaries = self
            .boundaries
            .map(|b| boundary_lists(&b, "boundaries"))
            .transpose()?;
        Ok((boundaries, settings))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused<T: std::fmt::Debug>(r: Result<T, ApiError>) -> String {
        let e = r.unwrap_err();
        assert_eq!(e.parts().1, "invalid_parameter");
        e.to_string()
    }

    #[test]
    fn numbers_follow_the_grammar() {
        for ok in ["0", "-1", "0.25", "12.5e-3", "1E4", "-0.0", "3e+2"] {
            assert!(is_number(ok), "{ok}");
        }
        for bad in [
            "", "-", "+1", ".5", "1.", "1e", "1e+", "NaN", "inf", "-inf", " 1", "1 ", "0x10",
            "1,2", "1..2", "--1",
        ] {
            assert!(!is_number(bad), "{bad:?}");
        }
    }

    #[test]
    fn a_list_keeps_every_item_or_is_refused() {
        assert_eq!(
            number_list("0.1,0.3,-1.2,0", "goal").unwrap(),
            vec![0.1, 0.3, -1.2, 0.0]
        );
        let m = refused(number_list("0.1,0.3,,-1.2", "goal"));
        assert!(m.contains("item 3"), "{m}");
        for bad in ["0.1,0.3,", ",0.1", ",", "", "1e999", "0.1, 0.3", "NaN,1"] {
            refused(number_list(bad, "goal"));
        }
    }

    #[test]
    fn spaces_and_objects_are_strict_too() {
        assert_eq!(
            space_list("cartesian,joint", "spaces").unwrap(),
            vec![Space::Cartesian, Space::Joint]
        );
        for bad in ["", ",", "joint,", "joint,joint", "hand"] {
            refused(space_list(bad, "spaces"));
        }
        let o = object_list("glass:0.5,0,-0.24;plate:0.4,0.1,-0.28").unwrap();
        assert_eq!(o["glass"], vec![0.5, 0.0, -0.24]);
        for bad in [
            "glass:0.5,0,-0.24;",
            ";glass:1,2,3",
            "glass",
            ":1,2,3",
            " glass:1,2,3",
            "glass:1,,3",
            "glass:1,2,3;glass:1,2,3",
        ] {
            refused(object_list(bad));
        }
    }

    #[test]
    fn upload_options_are_the_settings_a_json_body_states() {
        let q: UploadQuery =
            serde_urlencoded::from_str("cutoff_hz=0&spaces=joint&boundaries=1.5,2").unwrap();
        let (b, s) = q.into_parts().unwrap();
        assert_eq!(b, Some(Boundaries::Shared(vec![1.5, 2.0])));
        assert_eq!(s.cutoff_hz, None);
        assert_eq!(s.spaces, vec![Space::Joint]);
        let q: UploadQuery = serde_urlencoded::from_str("boundaries=1.5,2;1.6,2.1").unwrap();
        assert_eq!(
            q.into_parts().unwrap().0,
            Some(Boundaries::PerTrial(vec![vec![1.5, 2.0], vec![1.6, 2.1]]))
        );
        for bad in ["cutoff_hz=-1", "cutoff_hz=NaN", "max_nde=NaN"] {
            let q: UploadQuery = serde_urlencoded::from_str(bad).unwrap();
            let (_, s) = q.into_parts().unwrap();
            assert_eq!(
                ApiError::from(s.validate().unwrap_err()).parts().1,
                "invalid_options",
                "{bad}"
            );
        }
        for bad in [
            "boundaries=",
            "boundaries=,",
            "boundaries=1,,2",
            "boundaries=1,2;",
            "boundaries=;1,2",
            "boundaries=1,2;;1,3",
            "boundaries=1,2;1,,3",
            "spaces=joint,",
        ] {
            let q: UploadQuery = serde_urlencoded::from_str(bad).unwrap();
            refused(q.into_parts());
        }
    }
}
