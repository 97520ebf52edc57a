//! The `fit` and `rollout` commands, run as a user runs them.

mod support;

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dmp-planner"))
}

/// Runs `command` and returns what it printed, failing with its stderr where it did not succeed.
fn stdout_of_success(command: &mut Command) -> String {
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn fit_then_rollout_to_a_new_goal() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("p.json");
    let out = dir.path().join("r.csv");
    let demos: Vec<_> = (1..=3)
        .map(|k| support::lasa_dir().join(format!("Angle/demo{k}.csv")))
        .collect();
    let summary = stdout_of_success(
        bin()
            .arg("fit")
            .args(&demos)
            .args([
                "--layout",
                "optimized",
                "--regression",
                "lwr",
                "--kernels",
                "30",
                "-o",
            ])
            .arg(&params),
    );
    assert!(
        summary.contains("memory size (eq. 14): 240 bytes for 60 parameters"),
        "{summary}"
    );
    stdout_of_success(
        bin()
            .arg("rollout")
            .arg(&params)
            .args(["--goal", "-5,3", "--duration", "2", "--dt", "0.01", "-o"])
            .arg(&out),
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,y"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 201);
    let last = rows.last().unwrap();
    assert!((last[0] - 2.0).abs() < 1e-9);
    assert!(
        (last[1] + 5.0).abs() < 1.0 && (last[2] - 3.0).abs() < 1.0,
        "{last:?}"
    );
}

#[test]
fn bad_input_is_one_clear_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("t,x\n0,1\n0.1,2\n", "2 data rows, at least 10 are needed"),
        (
            "t,x\n0,1\n0.1,abc\n",
            "line 3, column 'x': 'abc' is not a number",
        ),
        (
            "t,x\n0,1\n0.1,2,3\n",
            "line 3 has 3 cells, the header has 2",
        ),
        (
            "t,x\n0,1\n0.1,NaN\n",
            "line 3, column 'x': NaN is not a finite number",
        ),
        (
            "t,x\n0,1\n0.2,2\n0.1,3\n",
            "line 4: time 0.1 s does not increase after 0.2 s",
        ),
    ];
    for (i, (content, message)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.csv"));
        std::fs::write(&path, content).unwrap();
        let out = bin()
            .arg("fit")
            .arg(&path)
            .arg("-o")
            .arg(dir.path().join("o.json"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(message), "{stderr}");
        assert!(!dir.path().join("o.json").exists());
    }
    let missing = bin()
        .args(["fit", "/no/such/file.csv", "-o", "x.json"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
}
