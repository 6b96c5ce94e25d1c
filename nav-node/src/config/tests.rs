use super::*;

fn default_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/config/nav-node.toml"
    ))
    .unwrap()
}

#[test]
fn the_default_config_is_valid_and_points_at_the_flight_model() {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/config/nav-node.toml"
    ));
    let c = Config::load(path).unwrap();
    assert!(c.manifest_path().ends_with("models/flight/manifest.toml"));
    assert!(
        c.manifest_path().exists(),
        "{}",
        c.manifest_path().display()
    );
    assert_eq!((c.camera.rgb_width, c.camera.depth_height), (405, 141));
}

#[test]
fn errors_name_the_file_key_and_value() {
    let p = Path::new("/etc/nav/x.toml");
    let t = default_text().replace("tau_orth = 0.25", "tau_orth = -1.0");
    let e = Config::parse(&t, p).unwrap_err().to_string();
    assert_eq!(
        e,
        "config /etc/nav/x.toml: `gate.tau_orth` = -1 must be a positive number"
    );
    let t = default_text().replace("backbones = 1", "backbones = 3");
    assert!(
        Config::parse(&t, p)
            .unwrap_err()
            .to_string()
            .contains("`threads.backbones` = 3")
    );
    for bad in ["0", "17"] {
        let t = default_text().replace("matmul = 1 ", &format!("matmul = {bad} "));
        assert_eq!(
            Config::parse(&t, p).unwrap_err().to_string(),
            format!("config /etc/nav/x.toml: `threads.matmul` = {bad} must be 1..=16")
        );
    }
    // one pinned core for two threads: they would share it
    for threads in ["backbones = 2", "matmul = 2 "] {
        let key = threads.split(' ').next().unwrap();
        let t = default_text()
            .replace("pin_cores = []", "pin_cores = [2]")
            .replace(&format!("{key} = 1"), threads);
        let e = Config::parse(&t, p).unwrap_err().to_string();
        assert!(
            e.starts_with("config /etc/nav/x.toml: `threads.pin_cores` = [2] lists one core")
                && e.contains("list a second core"),
            "{threads}: {e}"
        );
        // with a second core, or none, it is taken
        let two = t.replace("pin_cores = [2]", "pin_cores = [2, 3]");
        assert!(Config::parse(&two, p).is_ok(), "{threads}");
    }
    let one = default_text().replace("pin_cores = []", "pin_cores = [2]");
    assert!(Config::parse(&one, p).is_ok());
    // a core id past a CPU set's size (it panicked inside CPU_SET when the node pinned itself),
    // as the first core or the second
    for cores in ["[1024]", "[0, 1024]", "[5000, 1]"] {
        let t = default_text()
            .replace("pin_cores = []", &format!("pin_cores = {cores}"))
            .replace("backbones = 1", "backbones = 2");
        assert_eq!(
            Config::parse(&t, p).unwrap_err().to_string(),
            format!(
                "config /etc/nav/x.toml: `threads.pin_cores` = {cores} names a core id of 1024 or \
                 more: core ids must be below 1024 (a CPU set's size)"
            ),
            "{cores}"
        );
    }
    let t = default_text()
        .replace("pin_cores = []", "pin_cores = [1023, 0]")
        .replace("backbones = 1", "backbones = 2");
    assert!(Config::parse(&t, p).is_ok());
    let t = default_text().replace("contour_iterations = 3 ", "contour_iterations = 1000 ");
    assert_eq!(
        Config::parse(&t, p).unwrap_err().to_string(),
        "config /etc/nav/x.toml: `refine.contour_iterations` = 1000 must be 0..=20"
    );
    let t = default_text().replace("contour_gate_px = 3.0 ", "contour_gate_px = 0.0 ");
    assert!(
        Config::parse(&t, p)
            .unwrap_err()
            .to_string()
            .contains("`refine.contour_gate_px` = 0 must be a positive number")
    );
    let t = default_text().replace("[gate]", "[gate]\ntau_orthh = 1.0");
    let e = Config::parse(&t, p).unwrap_err().to_string();
    assert!(e.contains("x.toml") && e.contains("tau_orthh"), "{e}");
    let e = Config::load(Path::new("/nonexistent/nav.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/nav.toml"), "{e}");
}

#[test]
fn a_log_level_tracing_would_read_as_a_target_and_endless_durations_are_refused() {
    let p = Path::new("x.toml");
    let level = |l: &str| {
        let t = default_text().replace("level = \"info\"", &format!("level = {l:?}"));
        Config::parse(&t, p).map(drop).map_err(|e| e.to_string())
    };
    for good in [
        "info",
        "DEBUG",
        "warn,nav_pipeline=debug",
        "nav_node=trace,off",
    ] {
        assert_eq!(level(good), Ok(()), "{good}");
    }
    for bad in ["verbose", "", "info,", "nav_node", "nav_node=loud", "=info"] {
        let e = level(bad).unwrap_err();
        assert!(
            e.contains("`logging.level`") && e.contains("must be off, error"),
            "{bad}: {e}"
        );
    }
    let t = default_text().replace("deadline_ms = 20.0", "deadline_ms = 1e308");
    let e = Config::parse(&t, p).unwrap_err().to_string();
    assert!(
        e.contains("`timing.deadline_ms`") && e.contains("at most 60000"),
        "{e}"
    );
    let t = default_text().replace("health_period_ms = 1000.0", "health_period_ms = inf");
    let e = Config::parse(&t, p).unwrap_err().to_string();
    assert!(e.contains("`timing.health_period_ms` = inf"), "{e}");
}

#[test]
fn the_spin_is_off_by_default_and_bounded() {
    let p = Path::new("x.toml");
    assert_eq!(
        Config::parse(&default_text(), p).unwrap().timing.spin_us,
        0.0
    );
    // a config from before the key has no spin
    let old = default_text().replace("spin_us = 0.0", "");
    assert_eq!(Config::parse(&old, p).unwrap().timing.spin_us, 0.0);
    let spin = |v: &str| {
        let t = default_text().replace("spin_us = 0.0", &format!("spin_us = {v}"));
        Config::parse(&t, p)
            .map(|c| c.timing.spin_us)
            .map_err(|e| e.to_string())
    };
    assert_eq!(spin("150.0"), Ok(150.0));
    for bad in ["-1.0", "2e6", "nan"] {
        let e = spin(bad).unwrap_err();
        assert!(
            e.contains("`timing.spin_us`") && e.contains("up to 1000000"),
            "{bad}: {e}"
        );
    }
}
