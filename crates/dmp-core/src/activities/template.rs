//! Activity templates: an activity is an ordered list of subtasks, and each subtask's goal is
//! either a fixed place (the mouth, the rest posture) or attached to a named object (glass,
//! plate, bottle), so that it moves with the object.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Where a subtask ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum GoalAnchor {
    /// A place that does not move with the objects (the mouth, the rest posture).
    Fixed { place: String },
    /// The hand ends at the object, with the hand-object offset of the demonstration, or
    /// another grasp of the object within `grasp`.
    Object {
        object: String,
        #[serde(default)]
        grasp: GraspFreedom,
    },
}

/// What the task needs of the hand's grasp of an object, and so what the planner may change
/// when the demonstrated grasp cannot reach the object where it stands now.
///
/// Objects stand on the table, so each has a vertical axis through its centre (a glass's, a
/// bottle's; the plate's, for the spoon that reaches into it). Turning the hand and what it
/// holds about that axis keeps the object upright; tilting it about a horizontal axis through
/// the centre leans the object. A glass must stay upright within a few degrees, but it may be
/// grasped from another side.
///
/// **Choice of the defaults** (every built-in activity, and a clinic's own that does not say):
/// tilted at most [`DEFAULT_TILT_DEG`] (a full glass spills little at 10 deg) and turned at most
/// [`DEFAULT_TURN_DEG`] either way from the demonstrated grasp as seen from the robot (the hand
/// stays on the arm's side of the object).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspFreedom {
    /// How far the object's axis may lean from upright while the hand holds it, deg.
    pub tilt_deg: f64,
    /// How far the hand may turn about the object's vertical axis from the demonstrated grasp,
    /// either way, deg.
    pub turn_deg: f64,
}

/// Default [`GraspFreedom::tilt_deg`].
pub const DEFAULT_TILT_DEG: f64 = 10.0;
/// Default [`GraspFreedom::turn_deg`].
pub const DEFAULT_TURN_DEG: f64 = 60.0;
/// Largest tilt an activity may allow, deg.
pub const MAX_TILT_DEG: f64 = 45.0;

impl Default for GraspFreedom {
    fn default() -> Self {
        GraspFreedom {
            tilt_deg: DEFAULT_TILT_DEG,
            turn_deg: DEFAULT_TURN_DEG,
        }
    }
}

impl GraspFreedom {
    /// The demonstrated grasp only.
    pub const EXACT: GraspFreedom = GraspFreedom {
        tilt_deg: 0.0,
        turn_deg: 0.0,
    };

    fn is_valid(&self) -> bool {
        (0.0..=MAX_TILT_DEG).contains(&self.tilt_deg) && (0.0..=180.0).contains(&self.turn_deg)
    }
}

/// One subtask of an activity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubtaskTemplate {
    pub name: String,
    pub goal: GoalAnchor,
}

/// An activity: its name and its subtasks in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActivityTemplate {
    pub name: String,
    pub subtasks: Vec<SubtaskTemplate>,
}

impl ActivityTemplate {
    /// The objects whose positions move goals of this activity.
    pub fn objects(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for s in &self.subtasks {
            if let GoalAnchor::Object { object, .. } = &s.goal {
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
            grasp: GraspFreedom::default(),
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
    #[error("subtask {0}: grasp.tilt_deg must be between 0 and {MAX_TILT_DEG} and grasp.turn_deg between 0 and 180")]
    Grasp(usize),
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
                GoalAnchor::Object { object, grasp } => {
                    if !grasp.is_valid() {
                        return Err(TemplateError::Grasp(i));
                    }
                    object
                }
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
        // A definition that does not say how the object may be grasped gets the defaults; one
        // that does is checked.
        assert!(matches!(
            &w.subtasks[0].goal,
            GoalAnchor::Object { grasp, .. } if *grasp == GraspFreedom::default()
        ));
        let strict = json.replace(
            r#""object":"sponge""#,
            r#""object":"sponge","grasp":{"tilt_deg":0,"turn_deg":0}"#,
        );
        let s: ActivityTemplate = serde_json::from_str(&strict).unwrap();
        s.validate().unwrap();
        assert!(matches!(
            &s.subtasks[0].goal,
            GoalAnchor::Object { grasp, .. } if *grasp == GraspFreedom::EXACT
        ));
        let lax = json.replace(
            r#""object":"sponge""#,
            r#""object":"sponge","grasp":{"tilt_deg":60,"turn_deg":0}"#,
        );
        let l: ActivityTemplate = serde_json::from_str(&lax).unwrap();
        assert_eq!(l.validate(), Err(TemplateError::Grasp(0)));
    }
}
