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
        "### Loop shape",
        "### Piston configurations against the base case",
    ] {
        assert!(md.contains(section), "report.md lacks {section}");
    }
    // the published 60 kN at p = 1 MPa, u0 = 60 mm is matched to the p1-u60 run
    assert!(md.contains("| coarse-3/p1-u60 | 60 |"), "{md}");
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
