//! `uwbnav info` and `uwbnav recover` on recordings as a user meets them: complete, cut
//! mid-chunk (the robot lost power), and not MCAP at all.

#![allow(clippy::unwrap_used)] // helpers of a test file: a failed unwrap is a failed test

use std::collections::BTreeMap;
use std::path::Path;

use uwbnav_recording::{RecordingWriter, read_file, ros2};
use uwbnav_system_tests::{run, scratch, stderr, stdout, uwbnav};

/// 300 messages at 100 Hz of log time, a chunk closed every simulated second.
fn write_sample(path: &Path) {
    let mut w = RecordingWriter::create(path, "uwbnav tests").unwrap();
    let mut meta = BTreeMap::new();
    meta.insert("seed".to_string(), "5".to_string());
    w.write_metadata("uwbnav", meta).unwrap();
    let (name, text) = ros2::pose_stamped_schema();
    w.add_topic("/uwbnav/truth/pose", name, &text).unwrap();
    for i in 0..300u64 {
        let t = i * 10_000_000;
        let m = ros2::PoseStamped {
            header: ros2::Header {
                stamp: ros2::Time::from_ns(t as i64),
                frame_id: "map".into(),
            },
            pose: ros2::Pose::default(),
        };
        w.write("/uwbnav/truth/pose", t, t, &ros2::encode(&m).unwrap())
            .unwrap();
        w.flush_if_due(t).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn info_describes_a_complete_recording() {
    let d = scratch("info");
    let f = d.join("a.mcap");
    write_sample(&f);
    let o = run(uwbnav().arg("info").arg(&f).arg("--json"));
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["complete"], true);
    assert_eq!(j["messages"], 300);
    assert_eq!(j["topics"][0]["topic"], "/uwbnav/truth/pose");
    assert_eq!(j["topics"][0]["schema"], "geometry_msgs/msg/PoseStamped");
    assert!((j["duration_s"].as_f64().unwrap() - 2.99).abs() < 1e-9);
    let text = stdout(&run(uwbnav().arg("info").arg(&f)));
    assert!(text.contains("complete") && text.contains("seed"), "{text}");
}

#[test]
fn a_cut_recording_is_reported_and_recovered_to_its_last_flush() {
    let d = scratch("recover");
    let f = d.join("a.mcap");
    write_sample(&f);
    let bytes = std::fs::read(&f).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = run(uwbnav().arg("info").arg(&cut));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("TRUNCATED at byte"), "{}", stdout(&o));
    let out = d.join("fixed.mcap");
    let o = run(uwbnav().arg("recover").arg(&cut).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("kept"), "{}", stdout(&o));
    let fixed = read_file(&out).unwrap();
    assert!(fixed.truncation.is_none());
    // what was kept is exactly the start of the original, and the file was cut at 2/3 of its
    // bytes with chunks closed every simulated second (100 messages): at most the chunk in
    // progress at the cut is lost beyond the cut itself
    let original = read_file(&f).unwrap();
    let n = fixed.messages.len();
    assert_eq!(fixed.messages[..], original.messages[..n]);
    assert!((100..300).contains(&n), "kept {n} of 300");
    assert_eq!(fixed.metadata("uwbnav").unwrap()["seed"], "5");
    // refuses to overwrite its input
    let o = run(uwbnav().arg("recover").arg(&cut).arg("-o").arg(&cut));
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn foreign_and_missing_files_get_clear_errors() {
    let d = scratch("foreign");
    let f = d.join("notes.mcap");
    std::fs::write(&f, "just some text\n").unwrap();
    for cmd in ["info", "recover"] {
        let mut c = uwbnav();
        c.arg(cmd).arg(&f);
        if cmd == "recover" {
            c.arg("-o").arg(d.join("o.mcap"));
        }
        let o = run(&mut c);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {e}");
        assert!(
            e.contains("not an MCAP file") && e.contains("notes.mcap"),
            "{cmd}: {e}"
        );
        assert!(!e.contains("panicked"));
    }
    let o = run(uwbnav().arg("info").arg(d.join("missing.mcap")));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.mcap"));
}
