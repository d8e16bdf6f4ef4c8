//! The emulator config as a scenario TOML embeds it: defaults, faults, and typos rejected.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use sim::emulator::{EmulatorConfig, FaultConfig, Model, TimedFault};

#[test]
fn parses_with_defaults_and_faults() {
    let config: EmulatorConfig = toml::from_str(
        r#"
        link_path = "/tmp/robot-lidar"
        start_in_scip11 = true
        model = "urg04lx"
        [faults]
        corrupt_line_fraction = 0.01
        seed = 5
        unplug = { after_scans = 100, duration_s = 2.0 }
        "#,
    )
    .unwrap();
    assert_eq!(config.scan_period_s, 0.1);
    assert_eq!(config.model, Model::Urg04lx);
    assert_eq!(config.serial, "H1510998");
    assert_eq!(
        config.faults,
        FaultConfig { corrupt_line_fraction: 0.01, seed: 5, unplug: Some(TimedFault { after_scans: 100, duration_s: 2.0 }), ..FaultConfig::default() }
    );
    assert!(config.check().is_ok());
}

#[test]
fn unknown_keys_and_bad_values_are_rejected() {
    let err = toml::from_str::<EmulatorConfig>("link_path = \"/tmp/x\"\n[faults]\ncorrupt_fraction = 0.1\n").unwrap_err();
    assert!(err.to_string().contains("corrupt_fraction"), "{err}");
    let mut c = EmulatorConfig::new("/tmp/x");
    c.faults.drop_line_fraction = 1.5;
    assert!(c.check().unwrap_err().contains("faults.drop_line_fraction"));
    c = EmulatorConfig::new("/tmp/x");
    c.scan_period_s = 0.0;
    assert!(c.check().unwrap_err().contains("scan_period_s"));
    assert!(matches!(
        sim::emulator::Emulator::start(c, Box::new(sim::emulator::FixedSource::uniform(1000))),
        Err(sim::emulator::EmulatorError::Config(_))
    ));
}
