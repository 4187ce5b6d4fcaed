//! `uwbnav info` and `uwbnav recover` on recordings as a user meets them: complete, cut
//! mid-chunk (the robot lost power), damaged (a bit flipped by a disk or a copy), and not
//! MCAP at all; and every other reader of a recording (`diff`, `latency`, `evaluate`) on a
//! damaged one.

#![allow(clippy::unwrap_used)] // helpers of a test file: a failed unwrap is a failed test

use std::collections::BTreeMap;
use std::path::Path;

use uwbnav_recording::{RecordedMessage, RecordingWriter, read_file, ros2};
use uwbnav_system_tests::damage::{ChunkAt, chunks, flip_in_chunk, write_flipped};
use uwbnav_system_tests::{project_root, run, scratch, stderr, stdout, uwbnav};

/// 300 messages at 100 Hz of log time, a chunk closed every simulated second.
fn write_sample(path: &Path) {
    write_sample_n(path, 300);
}

/// `n` messages at 100 Hz of log time, a chunk closed every simulated second (100 messages).
fn write_sample_n(path: &Path, n: u64) {
    let mut w = RecordingWriter::create(path, "uwbnav tests").unwrap();
    let mut meta = BTreeMap::new();
    meta.insert("seed".to_string(), "5".to_string());
    w.write_metadata("uwbnav", meta).unwrap();
    let (name, text) = ros2::pose_stamped_schema();
    w.add_topic("/uwbnav/truth/pose", name, &text).unwrap();
    for i in 0..n {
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
    // the integrity check fails: the file is not whole
    let o = run(uwbnav().arg("info").arg(&cut));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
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

/// What a message is, whatever its channel index and MCAP sequence in the file.
fn content(m: &[RecordedMessage]) -> Vec<(u64, Vec<u8>)> {
    m.iter().map(|m| (m.log_time, m.data.clone())).collect()
}

/// The content of the messages that are not in chunk `c`.
fn without(m: &[RecordedMessage], c: ChunkAt) -> Vec<(u64, Vec<u8>)> {
    content(m)
        .into_iter()
        .filter(|(t, _)| !c.holds(*t))
        .collect()
}

#[test]
fn a_flipped_bit_in_a_chunk_fails_info_and_recover_keeps_every_other_chunk() {
    let d = scratch("flipbit");
    let f = d.join("a.mcap");
    write_sample_n(&f, 1000);
    let bad = d.join("bad.mcap");
    let c = flip_in_chunk(&f, &bad, 4);
    assert_eq!(chunks(&std::fs::read(&f).unwrap()).len(), 10);
    let named = format!("chunk at byte {}", c.start);
    let original = read_file(&f).unwrap();
    let expect = without(&original.messages, c);
    let kept = expect.len();
    assert!(
        (90..=110).contains(&(1000 - kept)),
        "the chunk holds about a second"
    );
    // info: the integrity check fails, naming the chunk and what failed
    let o = run(uwbnav().arg("info").arg(&bad));
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{out}{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    assert!(out.contains("DAMAGED") && out.contains(&named), "{out}");
    assert!(
        out.contains("CRC mismatch") || out.contains("does not decompress"),
        "{out}"
    );
    assert!(
        out.contains(&format!("messages   {kept} in 9 chunks")),
        "{out}"
    );
    let o = run(uwbnav().arg("info").arg(&bad).arg("--json"));
    assert_eq!(o.status.code(), Some(1));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["complete"], false);
    assert_eq!(j["messages"], kept);
    assert_eq!(j["damage"][0]["offset"], c.start as u64, "{j}");
    assert!(j["damage"][0]["dropped_bytes"].as_u64().unwrap() > 0, "{j}");
    // recover: every other chunk, into an intact file
    let out = d.join("fixed.mcap");
    let o = run(uwbnav().arg("recover").arg(&bad).arg("-o").arg(&out));
    let text = stdout(&o);
    assert!(o.status.success(), "{text}{}", stderr(&o));
    assert!(!text.contains("already complete"), "{text}");
    assert!(text.contains(&named) && text.contains("dropped"), "{text}");
    assert!(
        text.contains(&format!("kept {kept} messages in 9 chunks")),
        "{text}"
    );
    let fixed = read_file(&out).unwrap();
    assert!(fixed.is_intact(), "{:?}", fixed.problems());
    assert!(
        content(&fixed.messages) == expect,
        "recover kept other messages"
    );
    assert!(run(uwbnav().arg("info").arg(&out)).status.success());
    // and the intact original passes
    let o = run(uwbnav().arg("info").arg(&f));
    assert!(o.status.success(), "{}", stdout(&o));
    assert!(stdout(&o).contains("complete, every check holds"));
}

#[test]
fn a_flipped_byte_in_a_chunks_length_field_loses_no_chunk() {
    let d = scratch("fliplen");
    let f = d.join("a.mcap");
    write_sample_n(&f, 1000);
    let c = chunks(&std::fs::read(&f).unwrap())[2];
    let all = read_file(&f).unwrap().messages;
    let original = content(&all);
    // the length alone: the chunk's records match its CRC, so it is kept; the damage is named
    let bad = d.join("len.mcap");
    write_flipped(&f, &bad, &[(c.start + 3, 0xff)]);
    let o = run(uwbnav().arg("info").arg(&bad));
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(
        stdout(&o).contains(&format!(
            "chunk at byte {}: its record length says",
            c.start
        )),
        "{}",
        stdout(&o)
    );
    let out = d.join("fixed-len.mcap");
    let o = run(uwbnav().arg("recover").arg(&bad).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("kept 1000 messages in 10 chunks"),
        "{}",
        stdout(&o)
    );
    assert!(content(&read_file(&out).unwrap().messages) == original);
    // the length and the records: that chunk is lost, the seven after it are found again
    // (a reader that stops at the first bad chunk keeps 2 of the 10)
    let bad = d.join("len-and-records.mcap");
    write_flipped(
        &f,
        &bad,
        &[(c.start + 3, 0xff), (c.records + c.compressed / 2, 0x01)],
    );
    let out = d.join("fixed-both.mcap");
    let o = run(uwbnav().arg("recover").arg(&bad).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let expect = without(&all, c);
    let kept = format!("kept {} messages in 9 chunks", expect.len());
    assert!(stdout(&o).contains(&kept), "{}", stdout(&o));
    assert!(content(&read_file(&out).unwrap().messages) == expect);
}

/// A committed recording with one bit flipped in the middle of its first chunk's records,
/// which no reader may take for intact.
fn damaged_fig4(dir: &Path) -> (std::path::PathBuf, String) {
    let src = project_root().join("recordings/fig4-tm.mcap");
    let bad = dir.join("fig4-damaged.mcap");
    let c = flip_in_chunk(&src, &bad, 0);
    (bad, format!("chunk at byte {}", c.start))
}

#[test]
fn every_reader_refuses_a_damaged_recording_naming_the_chunk_unless_allowed() {
    let d = scratch("readers");
    let (bad, named) = damaged_fig4(&d);
    let good = project_root().join("recordings/fig4-tm.mcap");
    let cases: [(&str, Vec<&std::ffi::OsStr>); 3] = [
        ("diff", vec![good.as_os_str(), bad.as_os_str()]),
        ("latency", vec![bad.as_os_str()]),
        ("evaluate", vec![bad.as_os_str(), "--json".as_ref()]),
    ];
    for (cmd, args) in &cases {
        let o = run(uwbnav().arg(cmd).args(args));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {e}");
        assert!(!e.contains("panicked"), "{cmd}: {e}");
        assert!(
            e.contains("fig4-damaged.mcap is damaged")
                && e.contains(&named)
                && e.contains("--allow-damaged"),
            "{cmd}: {e}"
        );
        // allowed: it runs on every record that checks, and says what was dropped
        let o = run(uwbnav().arg(cmd).args(args).arg("--allow-damaged"));
        let e = stderr(&o);
        if *cmd == "diff" {
            // identical or not, depending on whether the chunk held messages: no error
            assert_ne!(o.status.code(), Some(2), "{cmd} --allow-damaged: {e}");
        } else {
            assert!(
                o.status.success(),
                "{cmd} --allow-damaged: {}{e}",
                stdout(&o)
            );
            assert!(e.contains(&named), "{cmd}: {e}");
        }
    }
}
