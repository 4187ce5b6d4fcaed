//! The lane loop against the scalar loop, bit for bit, on random conditions.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_sim::rng::run_rng;
use robot_sim::{ClosedLoop, NoiseTape};
use uwbnav_types::LaunchFile;

use super::{LaneLoop, Width, simulate};
use crate::engine::simulate_with;
use crate::run::RunResult;

/// A random condition the lane loop takes: 3 to 6 anchors (some above the tag plane, some
/// biased), any start, goal and noise (up to ranges so poor that the fix degenerates or the
/// planner holds), either TM reading or no potential, constant or eq. (27) α, either heading
/// mode, with or without odometry, short and long runs.
fn random_condition(rng: &mut ChaCha8Rng) -> String {
    let m = rng.random_range(3..=6usize);
    let size: f64 = rng.random_range(3.0..20.0);
    let tall = rng.random_bool(0.3);
    let mut anchors = Vec::new();
    for i in 0..m {
        let z = if tall {
            rng.random_range(0.0..3.0)
        } else {
            0.0
        };
        let bias = if rng.random_bool(0.2) {
            rng.random_range(-0.2..0.2)
        } else {
            0.0
        };
        anchors.push(format!(
            "{{ id = {}, x = {}, y = {}, z = {z}, bias = {bias} }}",
            i + 1,
            rng.random_range(-1.0..size + 1.0),
            rng.random_range(-1.0..size + 1.0),
        ));
    }
    let potential = ["tm", "none"][rng.random_range(0..2)];
    let kept = if potential == "tm" && rng.random_bool(0.5) {
        "kept"
    } else {
        "dropped"
    };
    let alpha = if rng.random_bool(0.5) {
        format!(
            "{{ schedule = \"exponential\", phi = {}, tau = {} }}",
            rng.random_range(0.01..0.5),
            rng.random_range(0.01..0.5)
        )
    } else {
        format!(
            "{{ schedule = \"constant\", value = {} }}",
            10f64.powf(rng.random_range(-2.0..2.0))
        )
    };
    let range_std = 10f64.powf(rng.random_range(-2.5..0.3));
    let v_max = rng.random_range(0.3..3.0);
    let gamma_min = rng.random_range(0.0..0.5) * v_max * 0.1;
    format!(
        r#"
        name = "random"
        anchors = [ {anchors} ]
        start = {{ x = {sx}, y = {sy}, theta = {st} }}
        goal = {{ x = {gx}, y = {gy}, tolerance = {tol} }}
        [rates]
        uwb_slot = 0.015
        [robot]
        tag_height = {tag}
        [noise]
        range_std = {range_std}
        v_std = {v_std}
        omega_std = {omega_std}
        [estimator]
        heading = "{heading}"
        odometry = "{odometry}"
        [planner]
        potential = "{potential}"
        tm_range_variance = "{kept}"
        alpha = {alpha}
        gamma_min = {gamma_min}
        v_max = {v_max}
        omega_max = {omega_max}
        max_steps = {max_steps}
        stop_at_goal = {stop}
        [fence]
        enabled = {fenced}
        margin = {margin}
        window = {window}
        significance = {significance}
        "#,
        anchors = anchors.join(", "),
        sx = rng.random_range(0.0..size),
        sy = rng.random_range(0.0..size),
        st = rng.random_range(-4.0..4.0),
        gx = rng.random_range(0.0..size),
        gy = rng.random_range(0.0..size),
        tol = rng.random_range(0.05..0.5),
        tag = if tall {
            rng.random_range(0.0..0.5)
        } else {
            0.0
        },
        v_std = 10f64.powf(rng.random_range(-3.0..-0.5)),
        omega_std = 10f64.powf(rng.random_range(-3.0..-0.5)),
        heading = ["fused", "chord"][rng.random_range(0..2)],
        odometry = if rng.random_bool(0.8) {
            "wheel"
        } else {
            "none"
        },
        omega_max = rng.random_range(0.5..6.0),
        max_steps = rng.random_range(1..160),
        stop = rng.random_bool(0.85),
        // the guard's holds: a fence from tight to the default, a χ² test from the default
        // to one that fails every few epochs
        fenced = rng.random_bool(0.9),
        margin = rng.random_range(0.0..3.0),
        window = rng.random_range(1..=16),
        significance = 10f64.powf(rng.random_range(-7.0..-1.0)),
    )
}

fn bits(r: &RunResult) -> Vec<u64> {
    // every field by name, no `..`: a field added to RunResult does not compile here until
    // it is compared too
    let RunResult {
        reached,
        steps,
        final_error,
        rmse_xy,
        rmse_theta,
        max_std_xy,
        max_std_x,
        max_std_y,
        max_std_theta,
        final_std_xy,
        final_std_theta,
        path_length,
        path_cost,
    } = *r;
    [
        final_error,
        rmse_xy,
        rmse_theta,
        max_std_xy,
        max_std_x,
        max_std_y,
        max_std_theta,
        final_std_xy,
        final_std_theta,
        path_length,
        path_cost,
    ]
    .iter()
    .map(|x| x.to_bits())
    .chain([reached as u64, steps as u64])
    .collect()
}

/// The scalar loop's results of runs `0..runs` with seed `seed`, and their tapes.
fn scalar(cl: &ClosedLoop, seed: u64, runs: u64) -> (Vec<RunResult>, Vec<Vec<f64>>) {
    let len = cl.max_normals();
    let mut tapes = Vec::new();
    let mut results = Vec::new();
    for r in 0..runs {
        let mut tape = vec![0.0; len];
        let rest = NoiseTape::record(run_rng(seed, r), &mut tape);
        results.push(simulate_with(
            cl,
            &mut NoiseTape::new(&tape, rest),
            None,
            None,
        ));
        // and the stream itself gives the same run
        let direct = simulate_with(cl, &mut run_rng(seed, r), None, None);
        assert_eq!(bits(&direct), bits(results.last().unwrap()));
        tapes.push(tape);
    }
    (results, tapes)
}

#[test]
fn lanes_give_the_scalar_loops_bits_on_random_conditions() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut checked = 0;
    let mut runs_checked = 0;
    let mut outcomes = [0usize; 2];
    // runs in which the planner held (fence, implausible), and runs it did not
    let mut held = [0usize; 2];
    for case in 0..300 {
        let text = random_condition(&mut rng);
        let lf = LaunchFile::from_toml_str(&text, "random.toml")
            .unwrap_or_else(|e| panic!("case {case}: {e}\n{text}"));
        let cl = ClosedLoop::new(&lf);
        let Some(ll) = LaneLoop::new(&cl) else {
            panic!("case {case}: the lane loop should take this condition\n{text}");
        };
        // an odd count: the last batch has idle lanes
        let runs = rng.random_range(1..20u64);
        let (want, tapes) = scalar(&cl, case, runs);
        let tapes: Vec<&[f64]> = tapes.iter().map(Vec::as_slice).collect();
        for width in [Width::X2, Width::X4, Width::X8] {
            let mut got = Vec::new();
            simulate(&ll, width, &tapes, &mut got);
            assert_eq!(got.len(), want.len());
            for (r, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_eq!(
                    bits(g),
                    bits(w),
                    "case {case} run {r} width {width:?}:\n lanes  {g:?}\n scalar {w:?}\n{text}"
                );
            }
        }
        checked += 1;
        runs_checked += want.len();
        for w in &want {
            outcomes[w.reached as usize] += 1;
        }
        for r in 0..runs {
            let mut holds = false;
            cl.run(&mut run_rng(case, r), |rec| {
                holds |= rec.hold != uwbnav_types::samples::hold_reason::NONE
            });
            held[holds as usize] += 1;
        }
    }
    assert_eq!(checked, 300);
    // the conditions exercise both endings
    assert!(
        outcomes[0] > 50 && outcomes[1] > 50,
        "{outcomes:?} of {runs_checked}"
    );
    // and both the runs the guard holds (the scalar loop's, in the lanes) and those it
    // does not
    assert!(held[0] > 200 && held[1] > 100, "{held:?} of {runs_checked}");
}

#[test]
fn conditions_the_lanes_do_not_take_are_left_to_the_scalar_loop() {
    let base = r#"
        anchors = [ { id = 1, x = 0.0, y = 0.0 }, { id = 2, x = 10.0, y = 0.0 },
                    { id = 3, x = 10.0, y = 10.0 } ]
        start = { x = 1.0, y = 1.0 }
        goal = { x = 9.0, y = 8.0 }
    "#;
    let lf = |extra: &str| LaunchFile::from_toml_str(&format!("{base}{extra}"), "t.toml").unwrap();
    assert!(LaneLoop::new(&ClosedLoop::new(&lf(""))).is_some());
    for extra in [
        "[estimator]\nkind = \"ekf\"\n",
        "[rates]\nranging = \"tdma\"\n",
        "[noise]\nnlos_probability = 0.1\n",
        "[estimator]\ngate_sigma = 4.0\n",
        "[planner]\npotential = \"gm\"\n",
        "[planner]\npotential = \"trace\"\n",
        "[planner]\nalpha = { schedule = \"information\", zeta = 0.05 }\n",
        "[noise]\nrange_outage = { start = 1.0, duration = 0.5 }\n",
        "[fence]\npolygon = [{ x = -1.0, y = -1.0 }, { x = 11.0, y = -1.0 }, \
         { x = 11.0, y = 11.0 }]\n",
        // the lanes keep the inputs of at most 16 epoch residuals
        "[fence]\nwindow = 17\n",
    ] {
        assert!(
            LaneLoop::new(&ClosedLoop::new(&lf(extra))).is_none(),
            "{extra}"
        );
    }
}

/// Outside the anchors' hull the bound at the linearised fix is loose, and the lanes take the
/// scalar estimator's epoch residuals (`fix_residual`) for a lane whose window reaches the
/// threshold on bounds: the runs of alpha-exp's asymmetric layout, target 2, at medium noise,
/// some of which also leave the fence.
#[test]
fn lanes_give_the_scalar_loops_bits_where_the_fix_is_poor() {
    let text = r#"
        anchors = [ { id = 1, x = -0.5, y = -0.5 }, { id = 2, x = 6.0, y = -0.5 },
                    { id = 3, x = 10.5, y = 7.0 }, { id = 4, x = -0.5, y = 4.0 } ]
        start = { x = 1.0, y = 1.0, theta = 0.0 }
        goal = { x = 10.0, y = 10.0, tolerance = 0.3 }
        [noise]
        range_std = 0.3
        v_std = 0.1
        omega_std = 0.06
        [planner]
        alpha = { schedule = "exponential", phi = 0.3, tau = 0.3 }
        gamma_min = 0.01
        v_max = 2.5
        omega_max = 3.0
        max_steps = 70
    "#;
    let lf = LaunchFile::from_toml_str(text, "poor.toml").unwrap();
    let cl = ClosedLoop::new(&lf);
    let ll = LaneLoop::new(&cl).expect("the lanes take this condition");
    let runs = 203;
    let (want, tapes) = scalar(&cl, 7, runs);
    let tapes: Vec<&[f64]> = tapes.iter().map(Vec::as_slice).collect();
    for width in [Width::X2, Width::X4, Width::X8] {
        let mut got = Vec::new();
        simulate(&ll, width, &tapes, &mut got);
        for (r, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(bits(g), bits(w), "run {r} width {width:?}");
        }
    }
    // the scalar loop holds some of these runs at the fence, and none as implausible
    let mut holds = [0usize; 2];
    for r in 0..runs {
        let mut reasons = (false, false);
        cl.run(&mut run_rng(7, r), |rec| {
            reasons.0 |= rec.hold == uwbnav_types::samples::hold_reason::FENCE;
            reasons.1 |= rec.hold == uwbnav_types::samples::hold_reason::IMPLAUSIBLE;
        });
        holds[0] += reasons.0 as usize;
        holds[1] += reasons.1 as usize;
    }
    assert!(holds[0] > 0 && holds[1] == 0, "{holds:?} of {runs}");
}
