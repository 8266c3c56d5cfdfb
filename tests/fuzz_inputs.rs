//! Property-based tests of everything a user types: scene files, law files, loop CSVs and
//! command lines, built from hostile values (1e308, 1e-300, NaN, inf, negatives, text where a
//! number belongs, missing and repeated fields). The properties: a reader never panics; what it
//! accepts resolves to finite derived sizes and finite forces; the command line exits 0 with
//! finite outputs or 2 with a message, never 101 (panic) or 134 (abort), and leaves no output
//! behind when it refuses. Bounded (a few hundred cases in-process, a few dozen command lines)
//! so CI stays fast; proptest replays a failure from the seed it prints.

mod common;
use common::good_law;

use proptest::prelude::*;

/// Numbers a careless or hostile user types, as TOML/JSON/CSV text.
fn hostile_number() -> impl Strategy<Value = String> {
    prop_oneof![
        // any magnitude, either sign
        (-308i32..=308, any::<bool>())
            .prop_map(|(e, neg)| format!("{}1e{e}", if neg { "-" } else { "" })),
        // plausible values
        (0.0f64..100.0).prop_map(|v| format!("{v}")),
        Just("0".to_string()),
        Just("0.0".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("\"12\"".to_string()),
        Just("1e400".to_string()),
    ]
}

/// Scene fields with a number (section, key).
const SCENE_FIELDS: &[(&str, &str)] = &[
    ("housing", "diameter_mm"),
    ("housing", "length_mm"),
    ("rod", "diameter_mm"),
    ("grains", "radius_min_mm"),
    ("grains", "radius_max_mm"),
    ("grains", "density_kg_m3"),
    ("grains", "porosity"),
    ("contact.grain_grain", "kn_n_per_m"),
    ("contact.grain_grain", "friction"),
    ("contact.grain_housing", "damping_ratio"),
    ("pressure", "pressure_mpa"),
    ("pressure", "tolerance"),
    ("loading", "amplitude_mm"),
    ("loading", "frequency_hz"),
    ("loading", "cycles"),
    ("numerics", "dt_safety"),
    ("numerics", "dt_s"),
    ("numerics", "skin_fraction"),
    ("numerics", "sample_interval_s"),
    ("numerics", "sum_chunk_grains"),
    ("preparation", "growth_speed_m_s"),
    ("preparation", "max_servo_time_s"),
    ("preparation", "stress_tolerance"),
    ("measure", "radius_mm"),
];

fn scene_text() -> impl Strategy<Value = String> {
    proptest::collection::vec((0..SCENE_FIELDS.len(), hostile_number()), 1..4).prop_map(|edits| {
        // the coarse ci grains unless an edit sets them, so a scene that resolves is small
        let mut sections: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
        sections.entry("grains").or_default().extend([
            "radius_min_mm = 8.0".to_string(),
            "radius_max_mm = 16.0".to_string(),
        ]);
        for (i, v) in edits {
            let (sec, key) = SCENE_FIELDS[i];
            let lines = sections.entry(sec).or_default();
            lines.retain(|l| !l.starts_with(&format!("{key} =")));
            lines.push(format!("{key} = {v}"));
        }
        sections
            .iter()
            .map(|(s, l)| format!("[{s}]\n{}\n", l.join("\n")))
            .collect()
    })
}

/// Law fields with a number.
const LAW_FIELDS: &[&str] = &[
    "pi_sd",
    "uy_over_r",
    "n",
    "beta",
    "dnu",
    "viscous_c_ns_per_m",
    "alpha",
    "p_ref_pa",
    "virgin_gain",
    "virgin_travel_over_r",
    "virgin_pressure_exponent",
    "virgin_far_side_over_r",
];

fn law_text() -> impl Strategy<Value = String> {
    proptest::collection::vec((0..LAW_FIELDS.len(), hostile_number()), 1..4).prop_map(|edits| {
        let mut text = good_law().to_string();
        for (i, v) in edits {
            // splice the raw text in, so that 1e400, nan and strings reach the reader as typed
            let key = format!("\"{}\":", LAW_FIELDS[i]);
            text = match text.find(&key) {
                Some(at) => {
                    let start = at + key.len();
                    let end = start + text[start..].find([',', '}']).unwrap();
                    format!("{}{v}{}", &text[..start], &text[end..])
                }
                None => text
                    .replacen("\"law\": {", &format!("\"law\": {{{key}{v},"), 1)
                    .replacen("\"law\":{", &format!("\"law\":{{{key}{v},"), 1),
            };
        }
        text
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// A scene either fails to parse or resolve with a message, or resolves to finite sizes.
    #[test]
    fn scenes_resolve_or_refuse(text in scene_text()) {
        if let Ok(scene) = dem::scene::Scene::from_toml(&text) {
            match dem::resolve::Resolved::new(&scene) {
                Ok(r) => {
                    prop_assert!(r.dt.is_finite() && r.dt > 0.0, "dt {} for\n{text}", r.dt);
                    let n = r.expected_grains();
                    prop_assert!(n.is_finite() && n > 0.0, "grains {n} for\n{text}");
                    let g = r.planned_grain_steps(scene.loading.cycles);
                    prop_assert!(g.is_finite() && g > 0.0, "grain-steps {g} for\n{text}");
                }
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
        }
    }

    /// A law file is refused with a message, or its forces are finite for every design point
    /// inside the command line's ranges (the extremes of pressure and radius).
    #[test]
    fn laws_validate_or_refuse(text in law_text()) {
        if let Ok(file) = fit::calibrate::LawFile::from_json(&text, "law.json") {
            for (p, r) in [(1e3, 1e-4), (1e9, 10.0), (1e6, 0.03)] {
                let c = fit::law::Conditions { pressure: p, radius: r };
                let case = fit::data::Case::sinusoid("x", c, 2.0 * r, 1.0, 2, 64);
                let f = file.law.simulate(&c, &case.u, Some(&case.v));
                prop_assert!(
                    f.iter().all(|x| x.is_finite()),
                    "non-finite force at p {p} Pa, R {r} m for\n{text}"
                );
            }
        }
    }

    /// A loop CSV with hostile headers and rows is read or refused, never a panic.
    #[test]
    fn loop_csvs_read_or_refuse(
        pressure in hostile_number(),
        rows in proptest::collection::vec((hostile_number(), hostile_number()), 0..30),
        header in prop_oneof![Just("u_mm,force_kn"), Just("force_kn,u_mm,cycle"), Just("u_mm")],
    ) {
        let dir = std::env::temp_dir().join(format!("psd-fuzz-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("loop.csv");
        let body: String = rows.iter().map(|(a, b)| format!("{a},{b},1\n")).collect();
        std::fs::write(&path, format!("# pressure_mpa = {pressure}\n{header}\n{body}")).unwrap();
        if let Ok(case) = fit::data::read_loop_csv(&path) {
            prop_assert!(case.u.iter().chain(&case.f).all(|x| x.is_finite()));
            prop_assert!(case.conditions.pressure.is_finite() && case.conditions.pressure > 0.0);
        }
    }
}

/// Mostly plausible numbers with hostile ones among them, so that some command lines run.
fn mostly_plausible() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (0.5f64..60.0).prop_map(|v| format!("{v}")),
        1 => hostile_number(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// `predict` and `export` on hostile numbers: exit 0 with finite output, or exit 2 with a
    /// message and no output file; never a panic or an abort.
    #[test]
    fn command_lines_exit_0_or_2(
        p in mostly_plausible(),
        u0 in mostly_plausible(),
        r in mostly_plausible(),
        export in any::<bool>(),
    ) {
        let dir = common::tmp("fuzz-cli");
        let law = dir.join("law.json");
        std::fs::write(&law, good_law().to_string()).unwrap();
        let out = dir.join("out.txt");
        let (l, o) = (law.to_str().unwrap(), out.to_str().unwrap());
        let args: Vec<String> = if export {
            ["export", l, "--format", "opensees-py", "--p-mpa", &p, "--radius-mm", &r,
             "--amplitudes-mm", &u0, "--cycles", "1", "--out", o]
                .iter().map(|s| s.to_string()).collect()
        } else {
            ["predict", l, "--p-mpa", &p, "--radius-mm", &r, "--u0-mm", &u0, "--freq-hz", "1",
             "--cycles", "1", "--per-cycle", "64", "--out", o]
                .iter().map(|s| s.to_string()).collect()
        };
        // clap reads a leading '-' as a flag: pass every value as --flag=value
        let mut joined = Vec::new();
        let mut it = args.into_iter().peekable();
        while let Some(a) = it.next() {
            if a.starts_with("--") && a != "--out" {
                let v = it.next().unwrap();
                joined.push(format!("{a}={v}"));
            } else {
                joined.push(a);
            }
        }
        let run = common::bin().args(&joined).output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        match run.status.code() {
            Some(0) => {
                let text = std::fs::read_to_string(&out).unwrap();
                prop_assert!(
                    !text.split(|c: char| !c.is_alphanumeric()).any(|w| w == "inf" || w == "NaN"),
                    "non-finite output for {joined:?}"
                );
            }
            Some(2) => {
                prop_assert!(err.starts_with("error: "), "{joined:?}: {err}");
                prop_assert!(!out.exists(), "{joined:?}: refused but wrote {}", out.display());
            }
            code => prop_assert!(false, "{joined:?}: exit {code:?}: {err}"),
        }
        let _ = std::fs::remove_dir_all(dir);
    }
}
