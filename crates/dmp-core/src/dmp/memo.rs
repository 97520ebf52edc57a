//! Caches of rollouts, kept beside a primitive by whoever plans from it many times (a service
//! planning one patient's activity for many object positions). The costly parts of a rollout
//! that depend only on the primitive and the time grid are computed once per grid.

use std::sync::{Arc, Mutex};

use super::primitive::ForcingProfile;
use super::superposition::UnitResponses;

/// What a rollout of one primitive on one grid computes that depends only on the primitive
/// and the grid: the last [`ForcingProfile`]s and [`UnitResponses`] (up to
/// [`REMEMBERED_GRIDS`] each). A cache beside the primitive, not part of it: whoever plans
/// from a primitive many times keeps one memo for it and hands it to
/// [`Primitive::rollout_in`](super::Primitive::rollout_in); a primitive itself stays plain
/// data (cloned, compared and serialised whole). A memo handed another primitive's rollouts
/// would serve them: keep one per primitive.
#[derive(Debug, Default)]
pub struct RolloutMemo {
    pub(super) profile: Mutex<Vec<Arc<ForcingProfile>>>,
    pub(super) responses: Mutex<Vec<Arc<UnitResponses>>>,
}

/// Grids a memo keeps, the most recently used first: four, so that a plan slowed subtask by
/// subtask finds every timing it rolls a subtask out at when it is asked for again (the asked
/// one and one per round of slowing: a subtask slowed twice is rolled out at three).
///
/// **Measured** (`cargo bench --bench activities`, the drinking plan asked to last 60 % of the
/// demonstration, which slows its second subtask twice): with two grids each repetition of the
/// request integrated that subtask's three timings afresh, 9.9 ms a plan; with four, 6.8 ms
/// (the same run, the same plan). The price is memory: per grid, a handful of numbers per
/// sample and dimension of the primitive, twice as many grids as before.
pub const REMEMBERED_GRIDS: usize = 4;

/// The entry of `slot` that `fits`, else the one `make` gives, remembered (the oldest beyond
/// [`REMEMBERED_GRIDS`] forgotten).
pub(super) fn remembered<T>(
    slot: &Mutex<Vec<Arc<T>>>,
    fits: impl Fn(&T) -> bool,
    make: impl FnOnce() -> T,
) -> Arc<T> {
    let lock = || slot.lock().unwrap_or_else(|e| e.into_inner());
    {
        let mut entries = lock();
        if let Some(i) = entries.iter().position(|t| fits(t)) {
            let hit = entries.remove(i);
            entries.insert(0, hit.clone());
            return hit;
        }
    }
    // Computed outside the lock: other rollouts of the primitive keep going meanwhile.
    let made = Arc::new(make());
    let mut entries = lock();
    entries.insert(0, made.clone());
    entries.truncate(REMEMBERED_GRIDS);
    made
}
