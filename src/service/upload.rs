//! Reading and validating an uploaded demonstration (JSON or CSV) before anything is learned
//! or written. Each check names the trial, sample and joint at fault, so the clinician can fix
//! the recording rather than guess.

use super::fields::{self, INVALID_FIELD};
use super::learning::LearnSettings;
use crate::service::error::{code, BodyFormat, ServiceError};
use crate::storage::{Boundaries, RawTrial};
use serde::Deserialize;

pub use crate::service::learning::learn::{subtask_ranges_at, MIN_SAMPLES};
/// Trials in one upload.
pub const MAX_TRIALS: usize = 50;
/// Accepted recording rates. The LWR 4+ records at 100-1000 Hz; a margin either side.
pub const MIN_RATE_HZ: f64 = 20.0;
pub const MAX_RATE_HZ: f64 = 2000.0;
pub const JOINTS: usize = 7;
/// Longest joint (column) name, characters.
pub const MAX_NAME_CHARS: usize = 64;

use crate::kinematics::limits::{JointLimits, LWR4_POSITION_LIMITS_DEG as LIMITS_DEG};

/// A validated upload.
#[derive(Debug)]
pub struct Upload {
    pub trials: Vec<RawTrial>,
    pub boundaries: Option<Boundaries>,
    pub objects: Option<serde_json::Value>,
    pub options: LearnSettings,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct UploadJson {
    trials: Vec<TrialJson>,
    /// Read as any JSON first, so that a malformed list gets its own problem.
    #[serde(default)]
    boundaries: Option<serde_json::Value>,
    #[serde(default)]
    objects: Option<serde_json::Map<String, serde_json::Value>>,
    #[serde(default)]
    options: LearnSettings,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrialJson {
    t: Vec<f64>,
    joints: Vec<Vec<f64>>,
    #[serde(default, deserialize_with = "crate::service::json::non_null")]
    pose: Option<Vec<Vec<f64>>>,
    #[serde(default, deserialize_with = "crate::service::json::non_null")]
    names: Option<Vec<String>>,
}

fn default_names() -> Vec<String> {
    (1..=JOINTS).map(|i| format!("j{i}")).collect()
}

/// Rows of exactly 7 values, or the right problem.
fn rows7(rows: Vec<Vec<f64>>, trial: usize, what: &str) -> Result<Vec<[f64; 7]>, ServiceError> {
    let first = rows.first().map(Vec::len).unwrap_or(JOINTS);
    let mut out = Vec::with_capacity(rows.len());
    for (k, row) in rows.into_iter().enumerate() {
        if row.len() != first {
            return Err(ServiceError::invalid(
                code::RAGGED_ARRAY,
                format!(
                    "Trial {trial}, sample {k}: {what} has {} values but sample 0 has {first}. Every sample needs the same number of values.",
                    row.len()
                ),
            ));
        }
        let arr: [f64; 7] = row.try_into().map_err(|row: Vec<f64>| {
            if what == "joints" {
                ServiceError::invalid(
                    code::WRONG_JOINT_COUNT,
                    format!(
                        "Trial {trial}: each sample has {} joint values; the LWR 4+ has 7 (j1..j7).",
                        row.len()
                    ),
                )
            } else {
                ServiceError::invalid(
                    code::INVALID_POSE,
                    format!(
                        "Trial {trial}: each pose has {} values; send 7 (x, y, z in m, then qw, qx, qy, qz).",
                        row.len()
                    ),
                )
            }
        })?;
        out.push(arr);
    }
    Ok(out)
}

/// Parse and validate a JSON upload.
pub fn from_json(bytes: &[u8]) -> Result<Upload, ServiceError> {
    let body: UploadJson = crate::service::json::parse_json(bytes)?;
    let mut trials = Vec::with_capacity(body.trials.len());
    for (i, t) in body.trials.into_iter().enumerate() {
        let joints = rows7(t.joints, i, "joints")?;
        let pose = t.pose.map(|p| rows7(p, i, "pose")).transpose()?;
        let names = t.names.unwrap_or_else(default_names);
        if names.len() != JOINTS {
            return Err(ServiceError::invalid(
                code::WRONG_JOINT_COUNT,
                format!(
                    "Trial {i}: {} joint names given; the LWR 4+ has 7.",
                    names.len()
                ),
            ));
        }
        trials.push(RawTrial {
            joint_names: names,
            times: t.t,
            joints,
            pose,
        });
    }
    let upload = Upload {
        trials,
        boundaries: body.boundaries.map(boundaries_from_json).transpose()?,
        objects: body.objects.map(serde_json::Value::Object),
        options: body.options,
    };
    validate(&upload)?;
    Ok(upload)
}

const POSE_COLUMNS: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];

/// Parse and validate a CSV upload: header `t,j1,...,j7`, optionally a leading `trial` column
/// (one upload, several trials) and the pose columns `x,y,z,qw,qx,qy,qz`.
pub fn from_csv(
    bytes: &[u8],
    boundaries: Option<Boundaries>,
    options: LearnSettings,
) -> Result<Upload, ServiceError> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(bytes);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| {
            ServiceError::malformed(
                BodyFormat::Csv,
                format!("The CSV header could not be read: {e}."),
            )
        })?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name);
    let t_col = col("t").ok_or_else(|| {
        ServiceError::malformed(
            BodyFormat::Csv,
            "The CSV header needs a time column 't' (seconds), e.g. 't,j1,j2,j3,j4,j5,j6,j7'.",
        )
    })?;
    let trial_col = col("trial");
    let pose_cols: Option<Vec<usize>> = POSE_COLUMNS.iter().map(|c| col(c)).collect();
    let joint_cols: Vec<usize> = (0..header.len())
        .filter(|&i| {
            i != t_col
                && Some(i) != trial_col
                && !pose_cols.as_ref().is_some_and(|p| p.contains(&i))
        })
        .collect();
    if joint_cols.len() != JOINTS {
        return Err(ServiceError::invalid(
            code::WRONG_JOINT_COUNT,
            format!(
                "The CSV has {} joint columns; the LWR 4+ has 7. Use the header 't,j1,j2,j3,j4,j5,j6,j7'.",
                joint_cols.len()
            ),
        ));
    }
    let names: Vec<String> = joint_cols.iter().map(|&i| header[i].clone()).collect();
    let mut trials: Vec<(String, RawTrial)> = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let line = line + 2;
        let record = record.map_err(|e| {
            ServiceError::malformed(BodyFormat::Csv, format!("CSV line {line}: {e}."))
        })?;
        if record.len() != header.len() {
            return Err(ServiceError::invalid(
                code::RAGGED_ARRAY,
                format!(
                    "CSV line {line} has {} fields but the header has {}.",
                    record.len(),
                    header.len()
                ),
            ));
        }
        let num = |i: usize| -> Result<f64, ServiceError> {
            record[i].parse::<f64>().map_err(|_| {
                ServiceError::malformed(
                    BodyFormat::Csv,
                    format!(
                        "CSV line {line}, column '{}': {:?} is not a number.",
                        header[i], &record[i]
                    ),
                )
            })
        };
        let trial_name = trial_col.map(|c| record[c].to_string()).unwrap_or_default();
        if trials.last().map(|(n, _)| n != &trial_name).unwrap_or(true) {
            if trials.iter().any(|(n, _)| n == &trial_name) {
                return Err(ServiceError::malformed(
                    BodyFormat::Csv,
                    format!(
                        "CSV line {line}: the rows of trial {trial_name:?} must be contiguous."
                    ),
                ));
            }
            trials.push((
                trial_name,
                RawTrial {
                    joint_names: names.clone(),
                    times: Vec::new(),
                    joints: Vec::new(),
                    pose: pose_cols.as_ref().map(|_| Vec::new()),
                },
            ));
        }
        let trial = &mut trials.last_mut().expect("pushed above").1;
        trial.times.push(num(t_col)?);
        let mut q = [0.0; 7];
        for (k, &c) in joint_cols.iter().enumerate() {
            q[k] = num(c)?;
        }
        trial.joints.push(q);
        if let (Some(cols), Some(pose)) = (&pose_cols, trial.pose.as_mut()) {
            let mut p = [0.0; 7];
            for (k, &c) in cols.iter().enumerate() {
                p[k] = num(c)?;
            }
            pose.push(p);
        }
    }
    let upload = Upload {
        trials: trials.into_iter().map(|(_, t)| t).collect(),
        boundaries,
        objects: None,
        options,
    };
    validate(&upload)?;
    Ok(upload)
}

/// Parse and validate one trial as raw little-endian f32 rows of 7 joints; the time step (s)
/// and, optionally, the column names come in headers (`x-time-step`, `x-columns`).
pub fn from_f32(
    bytes: &[u8],
    time_step: Option<&str>,
    columns: Option<&str>,
    boundaries: Option<Boundaries>,
    options: LearnSettings,
) -> Result<Upload, ServiceError> {
    let dt: f64 = time_step
        .ok_or_else(|| {
            ServiceError::malformed(
                BodyFormat::Other,
                "A raw f32 upload needs the header x-time-step (seconds between samples).",
            )
        })?
        .trim()
        .parse()
        .ok()
        .filter(|dt: &f64| dt.is_finite() && *dt > 0.0)
        .ok_or_else(|| {
            ServiceError::malformed(
                BodyFormat::Other,
                "x-time-step must be a positive number of seconds.",
            )
        })?;
    let names: Vec<String> = match columns {
        Some(c) => c.split(',').map(|n| n.trim().to_string()).collect(),
        None => default_names(),
    };
    if names.len() != JOINTS {
        return Err(ServiceError::invalid(
            code::WRONG_JOINT_COUNT,
            format!(
                "x-columns names {} columns; the LWR 4+ has 7 joints (j1..j7).",
                names.len()
            ),
        ));
    }
    let row = 4 * JOINTS;
    if bytes.len() % row != 0 {
        return Err(ServiceError::invalid(
            code::RAGGED_ARRAY,
            format!(
                "The body is {} bytes, not a whole number of rows of 7 little-endian f32 ({row} bytes each).",
                bytes.len()
            ),
        ));
    }
    let joints: Vec<[f64; 7]> = bytes
        .chunks_exact(row)
        .map(|r| {
            std::array::from_fn(|j| {
                f32::from_le_bytes(r[4 * j..4 * j + 4].try_into().expect("4 bytes")) as f64
            })
        })
        .collect();
    let upload = Upload {
        trials: vec![RawTrial {
            joint_names: names,
            times: (0..joints.len()).map(|k| k as f64 * dt).collect(),
            joints,
            pose: None,
        }],
        boundaries,
        objects: None,
        options,
    };
    validate(&upload)?;
    Ok(upload)
}

fn not_finite(trial: usize, sample: usize, what: &str) -> ServiceError {
    ServiceError::invalid(
        code::NOT_FINITE,
        format!("Trial {trial}, sample {sample}: {what} is NaN or infinite. Remove or repair that sample."),
    )
}

fn boundaries_problem(detail: String) -> ServiceError {
    ServiceError::invalid(code::INVALID_BOUNDARIES, detail)
}

/// `boundaries` of a JSON upload: a list of seconds (every trial), or one list per trial.
pub fn boundaries_from_json(v: serde_json::Value) -> Result<Boundaries, ServiceError> {
    serde_json::from_value(v).map_err(|_| {
        boundaries_problem(
            "boundaries must be a list of seconds, e.g. [1.8, 3.2, 4.9] for every trial, or one such list per trial, e.g. [[1.8, 3.2, 4.9], [1.9, 3.4, 5.1]].".into(),
        )
    })
}

/// Boundaries that every trial can be cut at: one list per trial (when lists are given per
/// trial), each strictly increasing inside its trial, every trial with as many, and every
/// subtask with enough samples to be learned.
fn validate_boundaries(trials: &[RawTrial], b: &Boundaries) -> Result<(), ServiceError> {
    if let Boundaries::PerTrial(lists) = b {
        if lists.len() != trials.len() {
            return Err(boundaries_problem(format!(
                "boundaries has {} lists but the upload has {} trials; give one list per trial, in the order of the trials, or one list for all of them.",
                lists.len(),
                trials.len()
            )));
        }
        if let Some((i, l)) = lists
            .iter()
            .enumerate()
            .find(|(_, l)| l.len() != lists[0].len())
        {
            return Err(boundaries_problem(format!(
                "Trial {i} has {} boundaries but trial 0 has {}; every trial shows the same subtasks, so every list needs as many.",
                l.len(),
                lists[0].len()
            )));
        }
    }
    let whose = |i: usize| match b {
        Boundaries::Shared(_) => format!("Boundary list (used for trial {i})"),
        Boundaries::PerTrial(_) => format!("Trial {i}"),
    };
    for (i, t) in trials.iter().enumerate() {
        let list = b.of_trial(i);
        let duration = t.times[t.times.len() - 1] - t.times[0];
        let mut prev = 0.0;
        for (k, &x) in list.iter().enumerate() {
            if !x.is_finite() || x <= prev {
                return Err(boundaries_problem(format!(
                    "{}: boundary {k} ({x} s) must come after {} ({prev} s); boundaries are seconds from the trial's first sample, in increasing order.",
                    whose(i),
                    if k == 0 { "the trial's start".to_string() } else { format!("boundary {}", k - 1) }
                )));
            }
            if x >= duration {
                return Err(boundaries_problem(format!(
                    "{}: boundary {k} ({x} s) is outside the trial, which lasts {duration:.3} s (seconds from its first sample).",
                    whose(i)
                )));
            }
            prev = x;
        }
        for (s, r) in subtask_ranges_at(&t.times, list).into_iter().enumerate() {
            if r.len() < MIN_SAMPLES {
                return Err(boundaries_problem(format!(
                    "{}: subtask {s} ({:.3} s to {:.3} s) has {} samples; a subtask needs at least {MIN_SAMPLES}. Move its boundaries apart.",
                    whose(i),
                    t.times[r.start] - t.times[0],
                    t.times[r.end - 1] - t.times[0],
                    r.len()
                )));
            }
        }
    }
    Ok(())
}

/// Every check that needs no learning: counts, finiteness, time, rate, limits, boundaries.
pub fn validate(u: &Upload) -> Result<(), ServiceError> {
    if u.trials.is_empty() {
        return Err(ServiceError::invalid(
            code::NO_TRIALS,
            "The upload has no trials. Send at least one recorded trial.",
        ));
    }
    if u.trials.len() > MAX_TRIALS {
        return Err(ServiceError::invalid(
            code::NO_TRIALS,
            format!(
                "{} trials in one upload; at most {MAX_TRIALS} are accepted.",
                u.trials.len()
            ),
        ));
    }
    for (i, t) in u.trials.iter().enumerate() {
        for name in &t.joint_names {
            if name.trim().is_empty() {
                return Err(ServiceError::invalid(
                    INVALID_FIELD,
                    format!(
                        "Trial {i}: a joint column has no name; name the 7 joints (e.g. j1..j7)."
                    ),
                ));
            }
            fields::line(
                name,
                &format!("Trial {i}: the column name {name:?}"),
                MAX_NAME_CHARS,
            )?;
        }
        if t.times.len() != t.joints.len() {
            return Err(ServiceError::invalid(
                code::RAGGED_ARRAY,
                format!(
                    "Trial {i}: {} time stamps but {} joint samples; they must pair up.",
                    t.times.len(),
                    t.joints.len()
                ),
            ));
        }
        if let Some(p) = &t.pose {
            if p.len() != t.times.len() {
                return Err(ServiceError::invalid(
                    code::RAGGED_ARRAY,
                    format!(
                        "Trial {i}: {} poses but {} time stamps.",
                        p.len(),
                        t.times.len()
                    ),
                ));
            }
        }
        if t.times.len() < MIN_SAMPLES {
            return Err(ServiceError::invalid(
                code::TOO_FEW_SAMPLES,
                format!(
                    "Trial {i} has {} samples; at least {MIN_SAMPLES} are needed to learn a movement.",
                    t.times.len()
                ),
            ));
        }
        for (k, &time) in t.times.iter().enumerate() {
            if !time.is_finite() {
                return Err(not_finite(i, k, "the time stamp"));
            }
            if k > 0 && time <= t.times[k - 1] {
                return Err(ServiceError::invalid(
                    code::TIME_NOT_INCREASING,
                    format!(
                        "Trial {i}, sample {k}: time {time} s does not come after {} s. Time stamps must strictly increase.",
                        t.times[k - 1]
                    ),
                ));
            }
        }
        let duration = t.times[t.times.len() - 1] - t.times[0];
        let rate = (t.times.len() - 1) as f64 / duration;
        if !(MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate) {
            return Err(ServiceError::invalid(
                code::SAMPLE_RATE,
                format!(
                    "Trial {i} is sampled at {rate:.1} Hz; recordings between {MIN_RATE_HZ} and {MAX_RATE_HZ} Hz are accepted (the LWR 4+ records at 100-1000 Hz). Are the times in seconds?"
                ),
            ));
        }
        let limits = JointLimits::default();
        for (k, q) in t.joints.iter().enumerate() {
            for (j, &v) in q.iter().enumerate() {
                if !v.is_finite() {
                    return Err(not_finite(i, k, &format!("joint {}", t.joint_names[j])));
                }
                if v.abs() > limits.position_rad[j] {
                    return Err(ServiceError::invalid(
                        code::JOINT_LIMIT_EXCEEDED,
                        format!(
                            "Trial {i}, sample {k}: joint {} is at {:.1} deg, outside the LWR 4+ limit of +-{} deg. Joint angles are in radians.",
                            t.joint_names[j],
                            v.to_degrees(),
                            LIMITS_DEG[j]
                        ),
                    ));
                }
            }
        }
        if let Some(p) = &t.pose {
            for (k, row) in p.iter().enumerate() {
                if row.iter().any(|v| !v.is_finite()) {
                    return Err(not_finite(i, k, "the pose"));
                }
                let qn =
                    (row[3] * row[3] + row[4] * row[4] + row[5] * row[5] + row[6] * row[6]).sqrt();
                if (qn - 1.0).abs() > 0.01 {
                    return Err(ServiceError::invalid(
                        code::INVALID_POSE,
                        format!("Trial {i}, sample {k}: the orientation quaternion has norm {qn:.3}; it must be a unit quaternion (qw, qx, qy, qz)."),
                    ));
                }
            }
        }
    }
    if let Some(b) = &u.boundaries {
        validate_boundaries(&u.trials, b)?;
    }
    u.options.validate()?;
    if let Some(s) = u.options.samples {
        let longest = u.trials.iter().map(|t| t.times.len()).max().unwrap_or(0);
        if s > longest {
            return Err(ServiceError::invalid(
                code::INVALID_OPTIONS,
                format!("samples ({s}) is more than the longest trial has ({longest}); averaging cannot add detail. Leave it out or choose fewer."),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv(header: &str, rows: impl Fn(usize, f64) -> String) -> String {
        let mut s = format!("{header}\n");
        for trial in 0..2 {
            for k in 0..50 {
                s.push_str(&rows(trial, k as f64 / 100.0));
                s.push('\n');
            }
        }
        s
    }

    #[test]
    fn csv_with_trials_and_pose_columns() {
        let text = csv(
            "trial,t,j1,j2,j3,j4,j5,j6,j7,x,y,z,qw,qx,qy,qz",
            |trial, t| format!("{trial},{t},{t},0,0,0,0,0,0,0.1,0.2,{t},1,0,0,0"),
        );
        let u = from_csv(
            text.as_bytes(),
            Some(Boundaries::Shared(vec![0.2])),
            LearnSettings::default(),
        )
        .unwrap();
        assert_eq!(u.trials.len(), 2);
        assert_eq!(u.trials[1].times.len(), 50);
        assert_eq!(u.trials[0].joint_names[0], "j1");
        let pose = u.trials[0].pose.as_ref().unwrap();
        assert_eq!(pose[10], [0.1, 0.2, 0.1, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(u.boundaries, Some(Boundaries::Shared(vec![0.2])));
    }

    #[test]
    fn a_pose_that_is_not_a_unit_quaternion_is_refused() {
        let text = csv(
            "trial,t,j1,j2,j3,j4,j5,j6,j7,x,y,z,qw,qx,qy,qz",
            |trial, t| format!("{trial},{t},{t},0,0,0,0,0,0,0.1,0.2,{t},2,0,0,0"),
        );
        let e = from_csv(text.as_bytes(), None, LearnSettings::default()).unwrap_err();
        assert_eq!(e.code(), code::INVALID_POSE);
    }

    #[test]
    fn interleaved_trials_are_refused() {
        let text = "trial,t,j1,j2,j3,j4,j5,j6,j7\na,0,0,0,0,0,0,0,0\nb,0,0,0,0,0,0,0,0\na,0.01,0,0,0,0,0,0,0\n";
        let e = from_csv(text.as_bytes(), None, LearnSettings::default()).unwrap_err();
        assert_eq!(e.code(), "malformed_csv");
    }

    #[test]
    fn more_averaged_samples_than_recorded_is_refused() {
        let text = csv("trial,t,j1,j2,j3,j4,j5,j6,j7", |trial, t| {
            format!("{trial},{t},{t},0,0,0,0,0,0")
        });
        let settings = LearnSettings {
            samples: Some(5000),
            ..LearnSettings::default()
        };
        let e = from_csv(text.as_bytes(), None, settings).unwrap_err();
        assert_eq!(e.code(), code::INVALID_OPTIONS);
    }
}
