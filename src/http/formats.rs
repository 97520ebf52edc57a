//! Plans out as JSON, CSV or raw little-endian f32, chosen by `Accept`; every format states
//! the time step and the column names (headers `x-time-step`, `x-columns`).

use super::error::ApiError;
use crate::service::learning::{Plan, PlannedActivity, Selection};
use axum::extract::FromRequestParts;
use axum::http::{header, request::Parts, HeaderMap, HeaderValue};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Json,
    Csv,
    F32,
}

/// A plan route's format, read from the request's `Accept` header as [`negotiate`] says
/// (an extractor, so that the handler need not take a copy of every header).
impl<S: Send + Sync> FromRequestParts<S> for Format {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        negotiate(&parts.headers)
    }
}

/// One media range of an `Accept` header and its weight.
struct MediaRange {
    media: String,
    q: f32,
}

fn media_ranges(accept: &str) -> Result<Vec<MediaRange>, ApiError> {
    let mut out = Vec::new();
    for item in accept.split(',') {
        let mut parts = item.split(';');
        let media = parts.next().unwrap_or("").trim().to_ascii_lowercase();
        if media.is_empty() {
            continue;
        }
        let mut q = 1.0;
        for p in parts {
            let Some((k, v)) = p.split_once('=') else {
                continue;
            };
            if k.trim().eq_ignore_ascii_case("q") {
                q = v
                    .trim()
                    .parse::<f32>()
                    .ok()
                    .filter(|q| (0.0..=1.0).contains(q))
                    .ok_or_else(|| {
                        ApiError::NotAcceptable(format!(
                            "The Accept header's weight q={} for {media} is not a number from 0 to 1.",
                            v.trim()
                        ))
                    })?;
            }
        }
        out.push(MediaRange { media, q });
    }
    Ok(out)
}

impl Format {
    const ALL: [Format; 3] = [Format::Json, Format::Csv, Format::F32];

    /// How specifically `range` names this format (2 exactly, 1 by its type's wildcard, 0 by
    /// `*/*`), or `None` if it does not.
    fn matched_by(self, range: &str) -> Option<u8> {
        let (exact, family) = match self {
            Format::Json => ("application/json", "application/*"),
            Format::Csv => ("text/csv", "text/*"),
            Format::F32 => ("application/octet-stream", "application/*"),
        };
        match range {
            r if r == exact => Some(2),
            r if r == family => Some(1),
            "*/*" => Some(0),
            _ => None,
        }
    }
}

/// The format `Accept` weighs highest (RFC 9110, 12.5.1): each format takes the weight of the
/// most specific range that matches it, `q=0` means "not this", and among equal weights the
/// range named first wins, then JSON, CSV, f32 in that order. No `Accept` (or an empty one)
/// means JSON; nothing acceptable is 406.
fn negotiate(headers: &HeaderMap) -> Result<Format, ApiError> {
    let Some(accept) = headers.get(header::ACCEPT) else {
        return Ok(Format::Json);
    };
    let accept = accept
        .to_str()
        .map_err(|_| ApiError::NotAcceptable("The Accept header is not readable text.".into()))?;
    let ranges = media_ranges(accept)?;
    if ranges.is_empty() {
        return Ok(Format::Json);
    }
    let mut best: Option<(Format, f32, usize)> = None;
    for format in Format::ALL {
        let mut matched: Option<(u8, f32, usize)> = None;
        for (at, r) in ranges.iter().enumerate() {
            if let Some(s) = format.matched_by(&r.media) {
                if matched.is_none_or(|(m, _, _)| s > m) {
                    matched = Some((s, r.q, at));
                }
            }
        }
        if let Some((_, q, at)) = matched {
            if q > 0.0 && best.is_none_or(|(_, bq, bat)| q > bq || (q == bq && at < bat)) {
                best = Some((format, q, at));
            }
        }
    }
    best.map(|(f, _, _)| f).ok_or_else(|| {
        ApiError::NotAcceptable(
            "Plans are offered as application/json, text/csv or application/octet-stream (little-endian f32); the Accept header weighs all of them 0 or names none.".into(),
        )
    })
}

/// The tabular formats' columns, names and values side by side: time, positions,
/// velocities, accelerations, then a Cartesian plan's joint setpoints and their velocities.
struct Table<'a> {
    names: Vec<String>,
    data: Vec<&'a [f64]>,
}

impl<'a> Table<'a> {
    fn of(plan: &'a Plan) -> Table<'a> {
        let mut t = Table {
            names: vec!["t".to_string()],
            data: vec![&plan.times],
        };
        t.add(&plan.names, &plan.position);
        t.add(&plan.velocity_names, &plan.velocity);
        t.add(&plan.acceleration_names, &plan.acceleration);
        if let Some(s) = &plan.setpoints {
            t.add(&s.names, &s.position);
            let velocity_names: Vec<String> = s.names.iter().map(|n| format!("{n}_vel")).collect();
            t.add(&velocity_names, &s.velocity);
        }
        t
    }

    fn add(&mut self, names: &[String], columns: &'a [Vec<f64>]) {
        self.names.extend(names.iter().cloned());
        self.data.extend(columns.iter().map(Vec::as_slice));
    }
}

/// Row-major little-endian f32 of `data`'s `n` rows, written into place (this is the bridge's
/// format, on every plan request). Column by column: each column is read in order and its
/// cells are written a fixed stride apart, with no per-row walk over the columns.
fn f32_rows(data: &[&[f64]], n: usize) -> Vec<u8> {
    let row = data.len() * 4;
    let mut out = vec![0u8; n * row];
    for (j, column) in data.iter().enumerate() {
        for (cells, v) in out.chunks_exact_mut(row).zip(&column[..n]) {
            cells[j * 4..j * 4 + 4].copy_from_slice(&(*v as f32).to_le_bytes());
        }
    }
    out
}

#[derive(Serialize)]
struct PlanJson<'a> {
    space: crate::storage::Space,
    dt: f64,
    samples: usize,
    names: &'a [String],
    velocity_names: &'a [String],
    acceleration_names: &'a [String],
    subtask_starts: &'a [usize],
    times: &'a [f64],
    /// Row-major: one row of positions per sample.
    position: Vec<Vec<f64>>,
    velocity: Vec<Vec<f64>>,
    acceleration: Vec<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    setpoints: Option<SetpointsJson<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    activity: Option<&'a PlannedActivity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    selection: Option<&'a Selection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    path_bend_m: Option<f64>,
    /// Per subtask, how much slower than asked it was planned (1 as asked).
    time_scale: &'a [f64],
    /// The plan's duration, s.
    duration_s: f64,
    #[serde(skip_serializing_if = "<[usize]>::is_empty")]
    joint_space_subtasks: &'a [usize],
}

/// A Cartesian plan's joint setpoints, row-major like the plan.
#[derive(Serialize)]
struct SetpointsJson<'a> {
    names: &'a [String],
    position: Vec<Vec<f64>>,
    velocity: Vec<Vec<f64>>,
}

fn rows(cols: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|k| cols.iter().map(|c| c[k]).collect())
        .collect()
}

/// The plan as `format`, with the headers every format carries (written into the response
/// itself, not into a map merged into it afterwards).
pub fn render(plan: &Plan, format: Format) -> Response {
    let n = plan.times.len();
    let table = Table::of(plan);
    let mut res = match format {
        Format::Json => axum::Json(PlanJson {
            space: plan.space,
            dt: plan.dt,
            samples: n,
            names: &plan.names,
            velocity_names: &plan.velocity_names,
            acceleration_names: &plan.acceleration_names,
            subtask_starts: &plan.subtask_starts,
            times: &plan.times,
            position: rows(&plan.position, n),
            velocity: rows(&plan.velocity, n),
            acceleration: rows(&plan.acceleration, n),
            setpoints: plan.setpoints.as_ref().map(|s| SetpointsJson {
                names: &s.names,
                position: rows(&s.position, n),
                velocity: rows(&s.velocity, n),
            }),
            activity: plan.activity.as_ref(),
            selection: plan.selection.as_ref(),
            path_bend_m: plan.path_bend_m,
            time_scale: &plan.time_scale,
            duration_s: plan.duration(),
            joint_space_subtasks: &plan.joint_space_subtasks,
        })
        .into_response(),
        Format::Csv => (
            [(header::CONTENT_TYPE, "text/csv")],
            crate::csv_table::write_columns(&table.names[1..], &plan.times, &table.data[1..]),
        )
            .into_response(),
        Format::F32 => (
            [(header::CONTENT_TYPE, "application/octet-stream")],
            f32_rows(&table.data, n),
        )
            .into_response(),
    };
    let headers = res.headers_mut();
    let mut put = |k: &'static str, v: String| {
        if let Ok(v) = HeaderValue::from_str(&v) {
            headers.insert(k, v);
        }
    };
    put("x-time-step", format!("{}", plan.dt));
    put("x-columns", table.names.join(","));
    put("x-rows", n.to_string());
    put("x-space", plan.space.as_str().to_string());
    put(
        "x-time-scale",
        plan.time_scale
            .iter()
            .map(|s| format!("{s}"))
            .collect::<Vec<_>>()
            .join(","),
    );
    put(
        "x-subtask-starts",
        plan.subtask_starts
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(","),
    );
    if let Some(sel) = &plan.selection {
        put("x-demonstration-id", sel.demonstration_id.to_string());
        put("x-primitive-id", sel.primitive_id.to_string());
        if let Some(d) = sel.distance_m {
            put("x-object-distance", format!("{d}"));
        }
    }
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pick(accept: &str) -> Result<Format, &'static str> {
        let mut h = HeaderMap::new();
        h.insert(header::ACCEPT, HeaderValue::from_str(accept).unwrap());
        negotiate(&h).map_err(|e| e.parts().1)
    }

    #[test]
    fn weights_decide_and_zero_refuses() {
        assert_eq!(pick("text/csv"), Ok(Format::Csv));
        assert_eq!(pick("application/octet-stream"), Ok(Format::F32));
        assert_eq!(pick("*/*"), Ok(Format::Json));
        assert_eq!(pick("text/csv, application/json"), Ok(Format::Csv));
        assert_eq!(pick("text/csv;q=0.5, application/json"), Ok(Format::Json));
        assert_eq!(pick("application/json;q=0, */*"), Ok(Format::Csv));
        assert_eq!(
            pick("application/*;q=0.2, application/octet-stream"),
            Ok(Format::F32)
        );
        assert_eq!(pick("text/*, application/json;q=0.9"), Ok(Format::Csv));
        assert_eq!(
            pick("application/json;q=0, text/csv;q=0, application/octet-stream;q=0"),
            Err("not_acceptable")
        );
        assert_eq!(pick("*/*;q=0"), Err("not_acceptable"));
        assert_eq!(pick("image/png"), Err("not_acceptable"));
        assert_eq!(pick("text/csv;q=2"), Err("not_acceptable"));
        assert_eq!(pick("text/csv;q=high"), Err("not_acceptable"));
    }
}
