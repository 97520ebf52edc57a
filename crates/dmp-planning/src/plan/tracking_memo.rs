//! The joint setpoints of the last round of slowing, kept so that the next round tracks only
//! from the first subtask whose inputs changed.
//!
//! **Why:** a plan that is too fast is slowed subtask by subtask and tracked again (see
//! `Planner::plan_paced`), and tracking (inverse kinematics at every sample) is most of a
//! plan's cost. The subtasks before the first one slowed start from the same joints, follow
//! the same hand path toward the same reference posture on the same clock: tracking them again
//! gives the same setpoints bit for bit, so they are taken from the round before.
//!
//! **Choice: a prefix, not the subtasks after a slowed one.** Those have unchanged inputs too,
//! but they start from where the slowed subtask's tracking ended, which moves with its timing
//! (on the bench's too-fast drinking plan by up to 0.1 mrad: the null-space pull stops at
//! millimetre-radian steps); taking their old setpoints would leave that step as a seam.
//!
//! What must match for the subtasks before subtask `j` (everything [`super::setpoints::solve`]
//! reads there): the seed, the sample times, the subtask boundaries up to `j`'s start, the
//! hand's poses and the reference posture up to and with `j`'s first sample (a subtask
//! followed in joint space ends on it), bit for bit; the later boundaries and the plan's end
//! that lie within [`WINDOW_S`] of `j`'s start (the tracking eases toward them); and which of
//! those subtasks are followed in joint space or tracked tight.

use super::Plan;
use dmp_core::dmp::landing::WINDOW_S;

/// Which subtasks a round's tracking followed in joint space or tracked tight (the
/// [`super::setpoints::InJoints`] it was asked for, owned).
#[derive(Debug, Clone, PartialEq)]
pub struct Asked {
    pub where_unreachable: bool,
    pub subtasks: Vec<usize>,
    pub tight: Vec<usize>,
}

impl Asked {
    fn same_before(&self, other: &Asked, j: usize) -> bool {
        self.where_unreachable == other.where_unreachable
            && (0..j).all(|i| {
                self.subtasks.contains(&i) == other.subtasks.contains(&i)
                    && self.tight.contains(&i) == other.tight.contains(&i)
            })
    }
}

/// One round's tracking: what it was given and what it gave.
#[derive(Debug, Clone)]
struct Round {
    seed: [f64; 7],
    times: Vec<f64>,
    starts: Vec<usize>,
    hand: Vec<Vec<f64>>,
    posture: Option<Vec<Vec<f64>>>,
    asked: Asked,
    joints: Vec<Vec<f64>>,
    joint_space_subtasks: Vec<usize>,
}

/// The last round's tracking of one plan (empty before the first).
#[derive(Debug, Clone, Default)]
pub struct TrackingMemo {
    last: Option<Round>,
    reused: usize,
}

/// The setpoints of a plan's first subtasks, taken from the round before.
pub struct Reused<'a> {
    /// Column-major joints of the samples before the one tracking goes on from.
    pub joints: Vec<&'a [f64]>,
    /// The subtasks among them that were followed in joint space.
    pub joint_space_subtasks: Vec<usize>,
}

impl Reused<'_> {
    /// The sample tracking goes on from.
    pub fn next_sample(&self) -> usize {
        self.joints.first().map_or(0, |c| c.len())
    }
}

impl TrackingMemo {
    /// Subtasks taken from a round before, over every round this memo has served.
    pub fn reused(&self) -> usize {
        self.reused
    }

    /// Keeps a round's inputs and its setpoints for the next.
    pub fn remember(
        &mut self,
        plan: &Plan,
        seed: &[f64; 7],
        posture: Option<&[Vec<f64>]>,
        asked: Asked,
        joints: &[Vec<f64>],
        joint_space_subtasks: &[usize],
    ) {
        self.last = Some(Round {
            seed: *seed,
            times: plan.times.clone(),
            starts: plan.subtask_starts.clone(),
            hand: plan.position.clone(),
            posture: posture.map(<[Vec<f64>]>::to_vec),
            asked,
            joints: joints.to_vec(),
            joint_space_subtasks: joint_space_subtasks.to_vec(),
        });
    }

    /// The last round's setpoints of the longest run of first subtasks whose tracking would
    /// read exactly what it read then (see the module's doc).
    pub fn prefix(
        &mut self,
        plan: &Plan,
        seed: &[f64; 7],
        posture: Option<&[Vec<f64>]>,
        asked: &Asked,
    ) -> Option<Reused<'_>> {
        let last = self.last.as_ref()?;
        let count = plan.subtask_starts.len();
        if last.starts.len() != count || last.seed != *seed || last.joints.len() != 7 {
            return None;
        }
        let j = (1..count)
            .rev()
            .find(|&j| last.same_before(plan, posture, asked, j))?;
        let a = plan.subtask_starts[j];
        // Nothing before a first sample to go on from.
        if a == 0 {
            return None;
        }
        self.reused += j;
        let last = self.last.as_ref()?;
        // A subtask followed in joint space ends on the next one's first sample.
        let end = if last.joint_space_subtasks.contains(&(j - 1)) {
            a + 1
        } else {
            a
        };
        Some(Reused {
            joints: last.joints.iter().map(|c| &c[..end]).collect(),
            joint_space_subtasks: last
                .joint_space_subtasks
                .iter()
                .copied()
                .filter(|&s| s < j)
                .collect(),
        })
    }
}

impl Round {
    /// Whether tracking the subtasks before `j` of `plan` reads what this round read.
    fn same_before(
        &self,
        plan: &Plan,
        posture: Option<&[Vec<f64>]>,
        asked: &Asked,
        j: usize,
    ) -> bool {
        let a = plan.subtask_starts[j];
        let upto = |c: &[Vec<f64>], d: &[Vec<f64>]| {
            c.len() == d.len()
                && c.iter()
                    .zip(d)
                    .all(|(x, y)| x.len() > a && x[..=a] == y[..=a])
        };
        let n = plan.times.len();
        // The boundaries after `j`'s start and the plan's end, as seen from its start, where
        // they are near enough to change how the samples before it are tracked.
        let ahead = |times: &[f64], starts: &[usize]| -> Vec<f64> {
            starts[j + 1..]
                .iter()
                .map(|&s| times[s])
                .chain(times.last().copied())
                .map(|e| e - times[starts[j]])
                .filter(|d| *d < WINDOW_S)
                .collect()
        };
        self.starts[..=j] == plan.subtask_starts[..=j]
            && self.times.len() > a
            && n > a
            && self.times[..=a] == plan.times[..=a]
            && ahead(&self.times, &self.starts) == ahead(&plan.times, &plan.subtask_starts)
            && self.asked.same_before(asked, j)
            && upto(&self.hand, &plan.position)
            && match (posture, &self.posture) {
                (None, None) => true,
                (Some(p), Some(p0)) => upto(p, p0),
                _ => false,
            }
    }
}
