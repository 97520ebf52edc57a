//! What one request of each role may ask the service to compute: a bound on the time and
//! memory any single key can take from a deployment that many clinics share.
//!
//! | limit | what it bounds | clinician | bridge |
//! |---|---|---|---|
//! | `plan_samples` | samples of a plan (`duration / dt`), 422 `plan_too_large` | 200,000 | 60,000 |
//! | `ik_plan_samples` | samples of a plan solved one by one by inverse kinematics (every Cartesian plan, slowed or not: its joint setpoints are checked against every limit; every plan of the generalisation check and the fan figure), 422 `plan_too_large` | 20,000 | 6,000 |
//! | `learn_samples` | samples learned per upload, over all subtasks: trials with more are averaged onto this many (each subtask its share); an explicit `samples` asking more is 422 `over_cost_limit` | 20,000 | 20,000 |
//!
//! The defaults are sized by measurement (README, "Cost limits"): on one core of the 2-core
//! machine a learn of 20,000 samples with the default options, and a plan of 20,000 samples
//! with inverse kinematics, each take well under the learn and plan latencies a clinician
//! waits for, where the unbounded 16 MiB upload took 20 s. The bridge streams at 100 Hz:
//! 60,000 samples are ten minutes, 6,000 solved ones one minute. Operators change them with
//! `--cost-limit role.limit=N` (repeatable; `DMP_COST_LIMITS`, comma-separated).

use crate::storage::Role;

/// The limits of one role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoleLimits {
    pub plan_samples: usize,
    pub ik_plan_samples: usize,
    pub learn_samples: usize,
}

/// The limits of every role that computes (operators plan and learn nothing).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CostLimits {
    pub clinician: RoleLimits,
    pub bridge: RoleLimits,
}

impl Default for CostLimits {
    fn default() -> Self {
        CostLimits {
            clinician: RoleLimits {
                plan_samples: 200_000,
                ik_plan_samples: 20_000,
                learn_samples: 20_000,
            },
            bridge: RoleLimits {
                plan_samples: 60_000,
                ik_plan_samples: 6_000,
                learn_samples: 20_000,
            },
        }
    }
}

impl RoleLimits {
    /// The most samples a plan may have: fewer when every sample is solved by inverse
    /// kinematics.
    pub fn plan(&self, ik_every_sample: bool) -> usize {
        if ik_every_sample {
            self.ik_plan_samples.min(self.plan_samples)
        } else {
            self.plan_samples
        }
    }
}

impl CostLimits {
    /// The limits of `role` (an operator's are the clinician's: it reaches no route that
    /// computes, so they never apply).
    pub fn of(&self, role: Role) -> RoleLimits {
        match role {
            Role::Bridge => self.bridge,
            Role::Clinician | Role::Admin => self.clinician,
        }
    }

    /// Apply one `role.limit=N` setting.
    pub fn set(&mut self, setting: &str) -> Result<(), String> {
        let usage = || {
            format!(
                "cost limit {setting:?} is not role.limit=N with role clinician or bridge and limit plan_samples, ik_plan_samples or learn_samples"
            )
        };
        let (name, value) = setting.split_once('=').ok_or_else(usage)?;
        let (role, limit) = name.trim().split_once('.').ok_or_else(usage)?;
        let value: usize = value
            .trim()
            .parse()
            .ok()
            .filter(|v| *v > 0)
            .ok_or_else(usage)?;
        let limits = match role {
            "clinician" => &mut self.clinician,
            "bridge" => &mut self.bridge,
            _ => return Err(usage()),
        };
        match limit {
            "plan_samples" => limits.plan_samples = value,
            "ik_plan_samples" => limits.ik_plan_samples = value,
            "learn_samples" => {
                limits.learn_samples = value.max(crate::service::upload::MIN_SAMPLES)
            }
            _ => return Err(usage()),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_change_one_limit_of_one_role() {
        let mut l = CostLimits::default();
        l.set("bridge.ik_plan_samples=100").unwrap();
        assert_eq!(l.of(Role::Bridge).ik_plan_samples, 100);
        assert_eq!(l.of(Role::Clinician), CostLimits::default().clinician);
        for bad in [
            "bridge.ik_plan_samples",
            "nurse.plan_samples=1",
            "bridge.speed=1",
            "bridge.plan_samples=-1",
            "bridge.plan_samples=0",
        ] {
            assert!(l.set(bad).is_err(), "{bad}");
        }
    }
}
