//! Activity templates: an activity is an ordered list of subtasks, and each subtask's goal is
//! either a fixed place (the mouth, the rest posture) or attached to a named object (glass,
//! plate, bottle), so that it moves with the object.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Where a subtask ends.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum GoalAnchor {
    /// A place that does not move with the objects (the mouth, the rest posture).
    Fixed { place: String },
    /// The hand ends at the object, with the hand-object offset of the demonstration.
    Object { object: String },
}

/// One subtask of an activity.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubtaskTemplate {
    pub name: String,
    pub goal: GoalAnchor,
}

/// An activity: its name and its subtasks in order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActivityTemplate {
    pub name: String,
    pub subtasks: Vec<SubtaskTemplate>,
}

impl ActivityTemplate {
    /// The objects whose positions move goals of this activity.
    pub fn objects(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for s in &self.subtasks {
            if let GoalAnchor::Object { object } = &s.goal {
                if !out.contains(&object.as_str()) {
                    out.push(object);
                }
            }
        }
        out
    }
}

fn fixed(name: &str, place: &str) -> SubtaskTemplate {
    SubtaskTemplate {
        name: name.into(),
        goal: GoalAnchor::Fixed {
            place: place.into(),
        },
    }
}

fn object(name: &str, object: &str) -> SubtaskTemplate {
    SubtaskTemplate {
        name: name.into(),
        goal: GoalAnchor::Object {
            object: object.into(),
        },
    }
}

/// The built-in templates, after the paper's protocol (III.A): drinking in 4 subtasks, eating in
/// 5, pouring in 4. The cutlery and the glass to be filled stay where they were recorded (the
/// paper moved only the glass to drink from, the plate and the bottle), so their subtasks are
/// fixed places.
pub fn builtin(name: &str) -> Option<ActivityTemplate> {
    let subtasks = match name {
        "drinking" => vec![
            object("reach the glass", "glass"),
            fixed("reach the mouth", "mouth"),
            object("put the glass back", "glass"),
            fixed("return to rest", "rest"),
        ],
        "eating" => vec![
            fixed("reach the cutlery", "cutlery"),
            object("reach the plate", "plate"),
            fixed("take the food to the mouth", "mouth"),
            fixed("put the cutlery down", "cutlery"),
            fixed("return to rest", "rest"),
        ],
        "pouring" => vec![
            object("reach the bottle", "bottle"),
            fixed("pour into the glass", "glass to fill"),
            object("put the bottle back", "bottle"),
            fixed("return to rest", "rest"),
        ],
        _ => return None,
    };
    Some(ActivityTemplate {
        name: name.into(),
        subtasks,
    })
}

/// Names of the built-in templates.
pub const BUILTIN: [&str; 3] = ["drinking", "eating", "pouring"];

/// Most subtasks an activity may have.
pub const MAX_SUBTASKS: usize = 20;
/// Longest subtask, object or place name, characters.
pub const MAX_NAME_CHARS: usize = 100;

/// Why an activity definition cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum TemplateError {
    #[error("an activity needs between 1 and {MAX_SUBTASKS} subtasks, not {0}")]
    SubtaskCount(usize),
    #[error(
        "subtask {0}: names of subtasks, objects and places are 1 to {MAX_NAME_CHARS} printable characters"
    )]
    Name(usize),
    #[error("subtasks {0} and {1} have the same name; each subtask needs its own")]
    DuplicateName(usize, usize),
}

impl ActivityTemplate {
    /// Checks a definition (a clinic's own activity): counts and names.
    pub fn validate(&self) -> Result<(), TemplateError> {
        if self.subtasks.is_empty() || self.subtasks.len() > MAX_SUBTASKS {
            return Err(TemplateError::SubtaskCount(self.subtasks.len()));
        }
        let ok = |s: &str| {
            !s.trim().is_empty()
                && s.chars().count() <= MAX_NAME_CHARS
                && !s.chars().any(char::is_control)
        };
        for (i, s) in self.subtasks.iter().enumerate() {
            let anchor = match &s.goal {
                GoalAnchor::Fixed { place } => place,
                GoalAnchor::Object { object } => object,
            };
            if !ok(&s.name) || !ok(anchor) {
                return Err(TemplateError::Name(i));
            }
            if let Some(j) = self.subtasks[..i].iter().position(|o| o.name == s.name) {
                return Err(TemplateError::DuplicateName(j, i));
            }
        }
        Ok(())
    }
}

/// True for the names of the built-in templates, which clinics cannot redefine.
pub fn is_builtin(name: &str) -> bool {
    BUILTIN.contains(&name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_have_the_papers_subtask_counts() {
        assert_eq!(builtin("drinking").unwrap().subtasks.len(), 4);
        assert_eq!(builtin("eating").unwrap().subtasks.len(), 5);
        assert_eq!(builtin("pouring").unwrap().subtasks.len(), 4);
        assert_eq!(builtin("drinking").unwrap().objects(), vec!["glass"]);
        assert!(builtin("juggling").is_none());
        for name in BUILTIN {
            builtin(name).unwrap().validate().unwrap();
            assert!(is_builtin(name));
        }
    }

    #[test]
    fn definitions_are_checked() {
        let mut a = builtin("drinking").unwrap();
        a.subtasks[2].name = "reach the glass".into();
        assert_eq!(a.validate(), Err(TemplateError::DuplicateName(0, 2)));
        a.subtasks[2].name = " ".into();
        assert_eq!(a.validate(), Err(TemplateError::Name(2)));
        a.subtasks.clear();
        assert_eq!(a.validate(), Err(TemplateError::SubtaskCount(0)));
        let json = r#"{"name":"wiping","subtasks":[{"name":"reach the sponge","goal":{"kind":"object","object":"sponge"}},{"name":"back","goal":{"kind":"fixed","place":"rest"}}]}"#;
        let w: ActivityTemplate = serde_json::from_str(json).unwrap();
        w.validate().unwrap();
        assert_eq!(w.objects(), vec!["sponge"]);
    }
}
