//! `psd-fit report` and `psd-fit ladder` on committed runs: the files a user opens exist, the
//! plots are real PNG and SVG with text (the embedded font), and bad input is refused.

mod common;
use common::{bin, tmp};

#[test]
fn report_on_committed_runs() {
    let out = tmp("report");
    let o = bin()
        .args([
            "report",
            "data/dem/legacy/coarse-3/p1-u60",
            "data/dem/legacy/coarse-3/p2-u60",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for section in [
        "## Each run",
        "## The law against each run",
        "### DEM against the published peaks",
        "### The first stroke: where the cycle-1 peak is reached",
        "### Loop shape",
        "### Piston configurations against the base case",
    ] {
        assert!(md.contains(section), "report.md lacks {section}");
    }
    // the published 60 kN at p = 1 MPa, u0 = 60 mm is matched to the p1-u60 run
    assert!(md.contains("| coarse-3/p1-u60 | 60 |"), "{md}");
    // each run's first stroke, and the amplitude ratio the 60 mm stroke at 1 MPa can give
    let strokes = &md[md.find("### The first stroke").unwrap()..];
    for run in ["coarse-3/p1-u60", "coarse-3/p2-u60"] {
        assert!(strokes.contains(&format!("| {run} | 60 | ")), "{strokes}");
    }
    assert!(
        strokes.contains("- 1 MPa (coarse-3/p1-u60): the stroke peaks at u = "),
        "{strokes}"
    );
    for stem in [
        "coarse-3_p1-u60-loops",
        "coarse-3_p1-u60-energy",
        "coarse-3_p1-u60-zones",
        "coarse-3_p1-u60-classes",
        "coarse-3_p1-u60-shear",
        "phi_u",
        "peak_vs_p",
    ] {
        let png = std::fs::read(out.join("plots").join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{stem}.png is not a PNG");
        let svg = std::fs::read_to_string(out.join("plots").join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.contains("<text"),
            "{stem}.svg has no text"
        );
    }
}

#[test]
fn ladder_on_committed_runs() {
    let out = tmp("ladder");
    let o = bin()
        .args([
            "ladder",
            "--runs",
            "data/dem/ladder",
            "--only",
            "k4,k3,k2",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("ladder.md")).unwrap();
    assert!(
        md.contains("Reference: `k2`"),
        "the finest of k4, k3, k2 is the reference: {md}"
    );
    assert!(md.contains("| k2 | spheres, K = 2 |") && md.contains("+0.0% | +0.0% |"));
    assert!(md.contains("The fitted law"));
    // the coarse rung's peak error is the one its run.json and the reference's give
    let peak = |name: &str| -> f64 {
        let j: serde_json::Value = serde_json::from_slice(
            &std::fs::read(format!("data/dem/ladder/{name}/run.json")).unwrap(),
        )
        .unwrap();
        j["peak_force_kn"][0]["max_kn"].as_f64().unwrap()
    };
    let error = format!("{:+.1}%", 100.0 * (peak("k4") - peak("k2")) / peak("k2"));
    let row = md.lines().find(|l| l.starts_with("| k4 |")).unwrap();
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    assert_eq!(cells[cells.len() - 3], error, "k4 F+1 error in {row}");
    let png = std::fs::read(out.join("pareto.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn report_and_ladder_refuse_bad_input() {
    let out = tmp("report-bad");
    let o = bin()
        .args(["report", "data/published", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no finished runs"));
    let o = bin()
        .args(["ladder", "--only", "k7", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--only k7: no such variant"));
    assert!(!out.join("report.md").exists() && !out.join("ladder.md").exists());
}

/// Two runs whose scenes differ only in the seed are replicates: the report's "DEM scatter"
/// gives their per-cycle peak spread (max - min) / mean and the force NRMSE between them. The
/// second copy of a committed run has every force 10 % higher: spread 0.1 / 1.05 = 9.5 % in
/// every cycle (the input work is left as it was: energy spread 0); the law's noise floor is
/// max(0.03, 1.5 x their NRMSE). A third copy at 10 Hz is the rate check against the two. The
/// stress-state table reads the isotropic run's state.
#[test]
fn scatter_of_replicates_and_the_stress_state() {
    let dir = tmp("replicates");
    let src = std::path::Path::new("data/dem/ladder/k4");
    let (a, b) = (dir.join("replicates/seed1"), dir.join("replicates/seed2"));
    for d in [&a, &b] {
        std::fs::create_dir_all(d).unwrap();
        for f in [
            "trace.csv",
            "zones.csv",
            "measure.csv",
            "run.json",
            "scene.toml",
        ] {
            std::fs::copy(src.join(f), d.join(f)).unwrap();
        }
    }
    let mut run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.join("run.json")).unwrap()).unwrap();
    // a replicate's run.json: the scene's seed and the run's
    run["scene"]["seed"] = serde_json::json!(2);
    run["seed"] = serde_json::json!(2);
    for c in run["peak_force_kn"].as_array_mut().unwrap() {
        let m = c["max_kn"].as_f64().unwrap();
        c["max_kn"] = serde_json::json!(1.1 * m);
    }
    std::fs::write(b.join("run.json"), run.to_string()).unwrap();
    let trace = std::fs::read_to_string(b.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<usize> = ["force_kn", "force_avg_kn"]
        .iter()
        .map(|n| head.iter().position(|h| h == n).unwrap())
        .collect();
    let mut out = head.join(",") + "\n";
    for l in lines {
        let mut v: Vec<String> = l.split(',').map(String::from).collect();
        for &c in &cols {
            v[c] = (1.1 * v[c].parse::<f64>().unwrap()).to_string();
        }
        out += &(v.join(",") + "\n");
    }
    std::fs::write(b.join("trace.csv"), out).unwrap();
    // the same damper loaded at 10 Hz (run.json only: the rate table reads the peaks)
    let slow = dir.join("replicates/f10");
    std::fs::create_dir_all(&slow).unwrap();
    for f in ["trace.csv", "zones.csv", "measure.csv", "scene.toml"] {
        std::fs::copy(a.join(f), slow.join(f)).unwrap();
    }
    let mut run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("run.json")).unwrap()).unwrap();
    run["scene"]["loading"]["frequency_hz"] = serde_json::json!(10.0);
    run["freq_hz"] = serde_json::json!(10.0);
    for c in run["peak_force_kn"].as_array_mut().unwrap() {
        let m = c["max_kn"].as_f64().unwrap();
        c["max_kn"] = serde_json::json!(1.26 * m);
    }
    std::fs::write(slow.join("run.json"), run.to_string()).unwrap();
    let rep = dir.join("report");
    let o = bin()
        .arg("report")
        .args([&a, &b, &slow])
        .arg("--out")
        .arg(&rep)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    let row = md
        .lines()
        .find(|l| l.starts_with("| replicates/seed1, replicates/seed2 | 1, 2 |"))
        .unwrap_or_else(|| panic!("no replicate row: {md}"));
    assert!(
        row.contains("| 9.5% / 9.5% / 9.5% | 0.0% / 0.0% / 0.0% |"),
        "{row}"
    );
    let cells: Vec<f64> = row
        .trim_end_matches(" |")
        .rsplit("| ")
        .take(2)
        .map(|c| c.trim().parse().unwrap())
        .collect();
    let (floor, nrmse) = (cells[0], cells[1]);
    assert!(nrmse > 0.01 && nrmse < 0.2, "{row}");
    assert!((floor - (1.5 * nrmse).max(0.03)).abs() <= 0.0015, "{row}");
    // the rate check: the damper at 10 Hz with peaks 1.26 times seed 1's, against the mean of
    // the two seeds at 20 Hz (1.05 times seed 1's): +20.0 % in every cycle
    let rate = md
        .lines()
        .find(|l| {
            l.starts_with("| replicates/f10 | 10 | replicates/seed1, replicates/seed2 | 20 |")
        })
        .unwrap_or_else(|| panic!("no loading-rate row: {md}"));
    assert!(rate.contains("| +20.0% / +20.0% / +20.0% |"), "{rate}");
    assert!(rate.contains("| F+ 9.5% / 9.5% / 9.5%; energy "), "{rate}");
    assert!(
        md.contains("| replicates/seed1 | isotropic | 1.000 |"),
        "stress state: {md}"
    );
}
