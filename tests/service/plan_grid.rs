//! A plan's samples are on the grid its `x-time-step` states: sample `k` at `k * dt`, in
//! every space and format, whatever the duration.

use crate::support::spawn_app;
use serde_json::Value;

#[tokio::test]
async fn every_sample_is_on_the_stated_grid() {
    let app = spawn_app().await;
    let s = app.learned_setup("Grid").await;
    let task = s.task("drinking");
    for query in [
        "dt=0.01",
        "dt=0.01&duration=4.567",
        "dt=0.004&duration=3.3333",
        "dt=0.03&duration=2",
        "space=cartesian&dt=0.01&duration=4.567",
    ] {
        let res = app
            .get(&format!("{task}/plan?{query}"), &s.bridge)
            .send()
            .await
            .unwrap();
        assert_eq!(res.status(), 200, "{query}");
        let stated: f64 = res.headers()["x-time-step"]
            .to_str()
            .unwrap()
            .parse()
            .unwrap();
        let plan: Value = res.json().await.unwrap();
        let dt = plan["dt"].as_f64().unwrap();
        assert_eq!(stated, dt, "{query}");
        let times = crate::support::floats(&plan["times"]);
        for (k, t) in times.iter().enumerate() {
            assert_eq!(*t, k as f64 * dt, "{query}: sample {k}");
        }
        if let Some(d) = query.split('&').find_map(|p| p.strip_prefix("duration=")) {
            let d: f64 = d.parse().unwrap();
            let last = times[times.len() - 1];
            assert!(
                (last - d).abs() <= dt / 2.0 + 1e-9,
                "{query}: ends at {last}"
            );
        }
        // Subtask boundaries are samples of the grid too.
        for start in plan["subtask_starts"].as_array().unwrap() {
            assert!(start.as_u64().unwrap() < times.len() as u64);
        }
    }
}
