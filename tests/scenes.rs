//! Every example scene in data/scenes parses, validates and is the configuration its name says.

#[test]
fn example_scenes_resolve_to_their_configuration() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        if path.extension().map(|x| x != "toml").unwrap_or(true) {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let scene = dem::scene::Scene::from_toml(&text).unwrap();
        let res = dem::resolve::Resolved::new(&scene).unwrap();
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let expected = match stem.as_str() {
            "base-rolling" | "p5-u40-locked" | "coarse-4-poly-isotropic" => "base",
            s => s,
        };
        assert_eq!(res.configuration, expected, "{}", path.display());
        n += 1;
    }
    assert!(n >= 9);
    for p in dem::scene::PRESETS {
        let s = dem::scene::Scene::preset(p).unwrap();
        let r = dem::resolve::Resolved::new(&s).unwrap();
        // ci-poly is a short damper, not the base geometry
        let expected = if p == "ci-poly" { "custom" } else { "base" };
        assert_eq!(r.configuration, expected, "preset {p}");
        // the TOML a preset prints reads back as the same scene
        assert_eq!(dem::scene::Scene::from_toml(&s.to_toml()).unwrap(), s);
    }
}

#[test]
fn base_preset_has_the_reference_grain_count() {
    let s = dem::scene::Scene::preset("base").unwrap();
    let r = dem::resolve::Resolved::new(&s).unwrap();
    let n = r.expected_grains();
    // reference: about 70,000 grains of 2-4 mm at porosity 0.40
    assert!(n > 60_000.0 && n < 90_000.0, "{n}");
    let c2 = dem::resolve::Resolved::new(&dem::scene::Scene::preset("coarse-2").unwrap()).unwrap();
    assert!((n / c2.expected_grains() - 8.0).abs() < 0.5);
}

/// `numerics.sum_chunk_grains`: a scene or checkpoint written without it (every one before
/// 2026-12-18) sums in the chunks it was made with, 256 grains, so it reproduces; a new scene
/// sums in 128; the field a scene gives is kept.
#[test]
fn sum_chunks_default_to_the_old_chunks_where_the_field_is_absent() {
    let absent = dem::scene::Scene::from_toml("[numerics]\ndt_safety = 0.2\n").unwrap();
    assert_eq!(absent.numerics.sum_chunk_grains, 256);
    let empty = dem::scene::Scene::from_toml("").unwrap();
    assert_eq!(empty.numerics.sum_chunk_grains, 256);
    assert_eq!(dem::scene::Scene::default().numerics.sum_chunk_grains, 128);
    let coarse = dem::scene::Scene::preset("coarse-2").unwrap();
    assert_eq!(coarse.numerics.sum_chunk_grains, 128);
    assert!(coarse.to_toml().contains("sum_chunk_grains = 128"));
    let given = dem::scene::Scene::from_toml("[numerics]\nsum_chunk_grains = 64\n").unwrap();
    assert_eq!(given.numerics.sum_chunk_grains, 64);
    let r = dem::resolve::Resolved::new(&given).unwrap();
    assert_eq!((r.chunks.grains, r.chunks.pairs), (64, 512));
    // the presets with committed references keep theirs
    for p in ["ci", "ci-poly"] {
        assert_eq!(
            dem::scene::Scene::preset(p)
                .unwrap()
                .numerics
                .sum_chunk_grains,
            256
        );
    }
}
