//! The system tests: each module runs the built `uwbnav` and the process binaries the way a
//! user does, and names what it covers in its own documentation. They are one test binary so
//! that the pipeline is linked once for all of them (`tests/Cargo.toml`); `load` and
//! `latency_bench`, which load both cores on purpose, and `realdata` are binaries of their own.
//! Run one module with `cargo test --release -p uwbnav-system-tests --test system -- pipeline::`.

mod bad_input;
mod diff_latency;
mod faults;
mod fence;
mod hardening;
mod live_view;
mod montecarlo;
mod operate;
mod pipeline;
mod real_sensors;
mod record_replay;
mod recording_tools;
mod restarts;
mod robot;
mod ros2;
mod simulate;
mod tdma_alignment;
