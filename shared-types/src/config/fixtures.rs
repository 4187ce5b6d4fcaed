//! The launch files the tests of the launch-file modules share: a good file ([`GOOD`]), a
//! robot with real devices ([`ROBOT`]), the project's shipped files ([`shipped`]), and the
//! error a refused text gives ([`err`]).

use std::path::Path;

use super::{ConfigError, LaunchFile};

pub(super) const GOOD: &str = r#"
        name = "t"
        seed = 3
        anchors = [
          { id = 1, x = 0.0, y = 0.0 },
          { id = 2, x = 10.0, y = 0.0 },
          { id = 3, x = 0.0, y = 10.0 },
        ]
        start = { x = 1.0, y = 1.0, theta = 0.0 }
        goal = { x = 9.0, y = 9.0 }
        [planner]
        potential = "gm"
        alpha = { schedule = "exponential", phi = 0.1, tau = 0.15 }
    "#;

pub(super) fn err(text: &str) -> ConfigError {
    LaunchFile::from_toml_str(text, "x.toml").expect_err("should be rejected")
}

pub(super) const ROBOT: &str = r#"
        [uwb]
        source = "dwm1001"
        device = "/dev/ttyACM0"
        [encoder]
        source = "serial"
        device = "/dev/ttyUSB0"
        counter_bits = 16
        [robot]
        wheel_radius = 0.05
        wheel_base = 0.3
        ticks_per_rev = 1024
    "#;

/// ROBOT with the encoders on a motor board.
pub(super) fn with_base(extra: &str) -> String {
    format!(
        "{GOOD}{}\n[robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/ttyUSB1\"\n{extra}",
        ROBOT.replace("source = \"serial\"", "source = \"base\"")
    )
}

/// The launch files of the project: `launch/*.toml` but the crate's Cargo.toml.
pub(super) fn shipped(dir: &str) -> Vec<std::path::PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(dir);
    let mut v: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && !p.ends_with("Cargo.toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 5, "{v:?}");
    v
}
