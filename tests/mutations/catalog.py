"""The mutations of ``check.py``: for each kind of check in the test suite, a way to break the code it guards.

A `Mutation` is one or more replacements ``(file, text, replacement)`` (each text found exactly once) and the
tests that must then fail. Keep the tests named here cheap (seconds), so the whole catalog runs in minutes.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mutation:
    id: str
    kind: str  # the kind of check the tests make
    what: str  # what the mutation breaks
    edits: tuple  # ((file, text, replacement), ...)
    tests: tuple  # pytest node ids

    @property
    def needs_build(self) -> bool:
        return any(f.startswith("cpp/") for f, _, _ in self.edits)


M = Mutation
WALK_TICK = "tests/test_walking_tick.py"
CLI_CHECKS = ("tests/test_cli_checks.py",)
RUN_CHECKS = "tests/test_run_checks.py"
SCENARIO_PRESETS = "tests/test_scenarios.py::test_stairs_and_rough_presets_walk_to_their_goal"

MUTATIONS = [
    # ---------------------------------------------------------------- torque limits
    M("torque-excess-uncounted", "torque limits", "the metric ignores the QP's torque excess before the clamp",
      (("python/locoqp/reports/metrics.py", '(a["torque_excess_Nm"] > torque_excess_tolerance_Nm)',
        '(a["torque_excess_Nm"] > 1e9)'),),
      (f"{WALK_TICK}::test_torque_limit_violations_count_the_qp_excess_before_the_clamp",)),
    M("torque-commanded-uncounted", "torque limits", "the metric ignores commanded torques outside the limits",
      (("python/locoqp/reports/metrics.py", "violations = int(np.sum(commanded_out | (", "violations = int(np.sum(("),),
      (f"{RUN_CHECKS}::test_torque_limit_violations_count_commanded_torques_outside_the_limits_too",)),
    M("cpp-torque-limit-accepted", "torque limits", "the controller accepts a QP torque beyond the limits (C++)",
      (("cpp/src/control/whole_body_controller.cpp", "if (violation <= params_.torque_limit_tolerance_Nm) {",
        "if (true) {"),),
      (f"{WALK_TICK}::test_the_tick_report_carries_the_qp_torque_excess_before_the_clamp",)),
    # ---------------------------------------------------------------- falls
    M("fall-height-ignored", "falls", "a base sunk below the fall height is not a fall",
      (("python/locoqp/scenarios/runner.py", "return (base_height_m < robot.fall_height_m(nominal_base_height_m)",
        "return (base_height_m < -1e9"),),
      (f"{RUN_CHECKS}::test_fall_detection_reads_the_base_height_and_the_non_foot_contacts",)),
    M("fall-contact-ignored", "falls", "a body other than the feet on the ground is not a fall",
      (("python/locoqp/scenarios/runner.py", "or contacts.non_foot_force_N > FALL_CONTACT_FORCE_N)",
        "or contacts.non_foot_force_N > 1e9)"),),
      (f"{RUN_CHECKS}::test_fall_detection_reads_the_base_height_and_the_non_foot_contacts",)),
    M("fall-never", "falls", "the loop never detects a fall",
      (("python/locoqp/scenarios/runner.py", "            if fall_detected(robot, base_height, nominal_base_height, contacts):",
        "            if False:"),),  # the Python loop's check (the pushed stand of test_cli runs in C++)
      ("tests/test_scenarios.py::test_a_fall_ends_the_run_in_either_loop[False-Python]",)),
    # ---------------------------------------------------------------- solver status, KKT
    M("safe-fallback-unlogged", "solver status", "a tick whose QP failed is logged as a solved one",
      (("python/locoqp/scenarios/runner.py", 'if info.status != "Optimal":', "if False:"),),
      (f"{RUN_CHECKS}::test_a_failed_tick_is_logged_as_the_safe_fallback",)),
    M("cpp-kkt-unchecked", "solver status / KKT", "the solver reports Optimal without checking its KKT residuals (C++)",
      (("cpp/src/solver/kkt_residuals.cpp",
        "  return *finite && res.primal_residual <= st.primal_tolerance && res.dual_residual <= st.dual_tolerance &&\n"
        "         res.complementarity <= st.primal_tolerance;", "  return *finite;"),),
      ("tests/test_solver.py", "tests/test_solver_api.py")),
    M("kkt-primal-inequalities", "KKT (benchmark rule)", "the KKT rule ignores violated inequality rows",
      (("python/locoqp/bench/kkt.py", "viol = np.where(is_eq, np.abs(Rz - c), np.maximum(Rz - c, 0.0))",
        "viol = np.where(is_eq, np.abs(Rz - c), 0.0 * Rz)"),),
      ("tests/test_bench_tooling.py",)),
    M("kkt-dual-dropped", "KKT (benchmark rule)", "the KKT rule never measures stationarity",
      (("python/locoqp/bench/kkt.py", "dual = float((np.abs(stat) / dden).max(initial=0.0))", "dual = 0.0"),),
      ("tests/test_bench_tooling.py",)),
    # ---------------------------------------------------------------- allocation
    M("cpp-tick-allocates", "allocation", "the control tick allocates a scratch vector (C++)",
      (("cpp/src/control/whole_body_controller.cpp", "    info_.objective = res->objective;\n",
        "    info_.objective = res->objective;\n    { std::vector<double> scratch(16, 0.0); info_.objective += scratch[3]; }\n"),),
      ("tests/test_control_allocation.py::test_control_tick_does_not_allocate",)),
    # ---------------------------------------------------------------- friction cone
    M("cpp-friction-cone-widened", "friction cone", "the friction pyramid's +x edge is twice as wide (C++)",
      (("cpp/src/control/whole_body_controller.cpp", "  V_ << mu, -mu, 0, 0,  //", "  V_ << 2 * mu, -mu, 0, 0,  //"),),
      (f"{RUN_CHECKS}::test_saturated_contact_forces_stay_in_the_friction_cone",)),
    # ---------------------------------------------------------------- pushes and the settle criterion
    M("push-reversed", "pushes", "a push's force points away from its direction",
      (("python/locoqp/scenarios/pushes.py", "force = self.u_W * (self.impulse_Ns / PUSH_DURATION_S)",
        "force = -self.u_W * (self.impulse_Ns / PUSH_DURATION_S)"),),
      ("tests/test_scenarios.py::test_a_push_moves_the_com_in_its_direction_and_the_robot_recovers",)),
    M("settle-always-still", "push recovery", "a moving robot counts as settled",
      (("python/locoqp/scenarios/standing.py", "        if not (np.linalg.norm(v[0:3]) <= SETTLE_BASE_SPEED_MPS",
        "        if False and not (np.linalg.norm(v[0:3]) <= SETTLE_BASE_SPEED_MPS"),),
      (f"{RUN_CHECKS}::test_settled_means_both_feet_loaded_and_base_and_joints_still",)),
    # ---------------------------------------------------------------- CLI: one line, exit code 2
    M("cli-exit-1", "CLI exit code 2", "a bad invocation exits with 1",
      (("python/locoqp/cli.py", "        return 2\n", "        return 1\n"),), CLI_CHECKS),
    M("cli-infinite-accepted", "CLI value checks", "--duration inf and --impulse inf are accepted",
      (("python/locoqp/cli_args.py", "    if not math.isfinite(value):\n        raise argparse.ArgumentTypeError",
        "    if False:\n        raise argparse.ArgumentTypeError"),), CLI_CHECKS),
    M("cli-output-unchecked", "CLI output checks", "an unwritable --json/--video/--record-qps passes the up-front check",
      (("python/locoqp/cli_args.py", 'with open(p, "ab"):', 'with open("/dev/null", "ab"):'),), CLI_CHECKS),
    M("cli-push-unbounded", "CLI value checks", "--push accepts any impulse (front:1e300@1 diverges the simulation)",
      (("python/locoqp/cli.py", "    if push.impulse_Ns > MAX_IMPULSE_NS:", "    if False:"),), CLI_CHECKS),
    M("robot-srdf-folder-accepted", "CLI input checks", "a folder as a robot config's nominal.srdf passes the config check",
      (("python/locoqp/robots/config.py", "        if not srdf_path.is_file():", "        if False:"),), CLI_CHECKS),
    # ---------------------------------------------------------------- planning and geometry against oracles
    M("hull-clockwise", "convex hull (monotone-chain oracle)", "the support hull comes back clockwise",
      (("python/locoqp/robots/robot.py", "    return P[np.roll(v, -k)]\n", "    return P[np.roll(v, -k)][::-1]\n"),),
      ("tests/test_convex_hull.py",)),
    M("zmp-reference-held", "ZMP reference", "the ZMP reference holds each knot instead of interpolating",
      (("python/locoqp/planning/zmp_reference.py",
        "out = np.stack([np.interp(t, self.times, self.knots[:, i]) for i in range(2)], axis=-1)",
        "out = self.knots[np.clip(np.searchsorted(self.times, t, side=\"right\") - 1, 0, len(self.times) - 1)]"),),
      ("tests/test_zmp_reference.py::test_reference_rests_on_stance_foot_in_single_support_and_interpolates_in_double_support",)),
    M("footstep-length-unchecked", "footstep limits", "an explicit step twice the longest step is accepted",
      (("python/locoqp/planning/footsteps.py", "        if fwd > L.max_step_length_m + tol:",
        "        if fwd > 2 * L.max_step_length_m + tol:"),),
      ("tests/test_footsteps.py::test_explicit_steps_are_checked_and_bad_step_named",)),
    M("swing-chain-rule", "swing trajectory (finite-difference oracle)", "the per-tick swing velocity drops d(u)/d(t)'s 1/span",
      (("python/locoqp/planning/swing.py",
        "        u = min(1.0, max(0.0, (tau - self.lead_a) / span))\n        k = 1.0 / (span * self.T)",
        "        u = min(1.0, max(0.0, (tau - self.lead_a) / span))\n        k = 1.0 / self.T"),),
      ("tests/test_swing.py::test_swing_is_C2_with_zero_velocity_and_acceleration_at_both_ends",)),
    M("terrain-box-yaw", "terrain height (MuJoCo ray oracle)", "a yawed box's height query rotates the wrong way",
      (("python/locoqp/simulation/terrain.py",
        "        lx, ly = c * dx + s * dy, -s * dx + c * dy\n        inside = (np.abs(lx) <= 0.5 * self.size[0])",
        "        lx, ly = c * dx - s * dy, s * dx + c * dy\n        inside = (np.abs(lx) <= 0.5 * self.size[0])"),),
      ("tests/test_plant_terrain.py::test_yawed_box_height_matches_mujoco",)),
    M("record-qps-gradient", "QP recording (quadprog oracle)", "--record-qps stores another gradient than the QP solved",
      (("python/locoqp/scenarios/qp_recorder.py", "core.qp_structured_hessian(), core.qp_gradient(), A, b",
        "core.qp_structured_hessian(), 1.01 * core.qp_gradient(), A, b"),),
      ("tests/test_record_qps.py::test_recorded_and_replayed_solutions_equal_an_independent_solver",)),
    # ---------------------------------------------------------------- CLI input checks (session 8)
    M("cli-seed-anywhere", "CLI input checks", "--seed is accepted where nothing is random (stand, walk)",
      (("python/locoqp/cli.py", "    if args.seed is not None and not spec.uses_seed:", "    if False:"),), CLI_CHECKS),
    M("cli-qps-npy-accepted", "CLI input checks", "a single .npy array passes as a --qps archive",
      (("python/locoqp/cli_args.py", "    if not isinstance(data, np.lib.npyio.NpzFile):  # a plain .npy array",
        "    if False:"),), CLI_CHECKS),
    M("push-after-end-accepted", "CLI input checks", "a push after the run's end is accepted (it never acts)",
      (("python/locoqp/scenarios/scenario.py", "            if p.time_s >= self.duration_s:", "            if False:"),),
      CLI_CHECKS),
    M("robot-toml-binary", "CLI input checks", "a robot config that is not UTF-8 text raises UnicodeDecodeError",
      (("python/locoqp/robots/config.py",
        "    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:  # TOML is UTF-8 text",
        "    except tomllib.TOMLDecodeError as e:"),), CLI_CHECKS),
    # ---------------------------------------------------------------- state conversion
    M("state-base-rotation-transposed", "state conversion (Pinocchio oracle)",
      "the per-tick base velocity is rotated by R_WB instead of R_WB' (one term)",
      (("python/locoqp/simulation/state.py", "out[0] = (1.0 - t * (yy + zz)) * u0 + t * (xy + wz) * u1",
        "out[0] = (1.0 - t * (yy + zz)) * u0 + t * (xy - wz) * u1"),),
      ("tests/test_so3_pinocchio.py::test_state_map_rotations_are_pinocchios",)),
    # ---------------------------------------------------------------- whole presets (stairs, rough)
    M("walk-cut-short", "whole presets", "a walking preset ends at half its plan (as the 2.5 s short-form tests do)",
      (("python/locoqp/scenarios/walking.py", "plan.t_end_s - plan.t_start_s + SETTLE_S + extra,",
        "0.5 * (plan.t_end_s - plan.t_start_s),"),),
      (f"{SCENARIO_PRESETS}[atlas-rough]",)),
    M("walk-terrain-unseen", "whole presets", "the walking plan ignores the terrain (plans the stairs as flat ground)",
      (("python/locoqp/scenarios/walking.py", "height_fn = plant.terrain.height if spec.terrain is not None else None",
        "height_fn = None"),),
      (f"{SCENARIO_PRESETS}[talos-stairs]",)),
    # ---------------------------------------------------------------- JSON schema
    M("schema-field-dropped", "JSON schema", "the run JSON loses its ended_by field",
      (("python/locoqp/reports/metrics.py", "        return asdict(self)",
        '        return {k: v for k, v in asdict(self).items() if k != "ended_by"}'),),
      ("tests/test_cli.py::test_a_fall_still_writes_the_json_of_the_ticks_done",)),
    M("schema-version", "JSON schema", "the run JSON carries another schema version",
      (("python/locoqp/reports/metrics.py", 'SCHEMA_VERSION = "locoqp.run/1"', 'SCHEMA_VERSION = "locoqp.run/2"'),),
      ("tests/test_cli.py::test_a_fall_still_writes_the_json_of_the_ticks_done",)),
    # ---------------------------------------------------------------- sweeps
    M("sweep-range-unchecked", "sweep spec checks", "values above a key's range are accepted",
      (("python/locoqp/sweeps/spec.py", "above = v >= key.hi if key.hi_open else v > key.hi", "above = False"),),
      ("tests/test_sweep_spec.py",)),
    M("sweep-success-ignores-steps", "sweep success", "a walk that did not finish its footsteps counts as a success",
      (("python/locoqp/sweeps/adapter.py",
        'return (not metrics["fell"]) and metrics["steps_completed"] >= metrics["steps_planned"]',
        'return not metrics["fell"]'),),
      ("tests/test_sweep_plant_params.py::test_trial_success_needs_no_fall_and_every_footstep",)),
    M("sweep-trial-lost", "sweep bookkeeping", "a trial of a killed worker is not run again",
      (("python/locoqp/sweeps/engine.py", "                        queue.appendleft(trial)\n",
        "                        pass\n"),),
      ("tests/test_sweep_run.py::test_worker_killed_mid_sweep_is_replaced_and_each_trial_recorded_once",)),
    M("sweep-worker-not-replaced", "sweep bookkeeping", "a killed worker is not replaced (the other one runs the rest)",
      (("python/locoqp/sweeps/engine.py", "                        ray.kill(actor)\n                        add_actor()\n",
        "                        ray.kill(actor)\n"),),
      ("tests/test_sweep_run.py::test_worker_killed_mid_sweep_is_replaced_and_each_trial_recorded_once",)),
    M("sweep-drake-params-accepted", "sweep spec checks", "model_error is accepted for a Drake sweep (where it does nothing)",
      (("python/locoqp/sweeps/spec.py", 'MUJOCO_ONLY_SECTIONS = ("friction", "model_error")',
        'MUJOCO_ONLY_SECTIONS = ("friction",)'),),
      ("tests/test_sweep_spec.py",)),
    M("sweep-latency-dropped", "sweep parameters", "the trial's state latency never reaches the controller",
      (("python/locoqp/sweeps/adapter.py", "            scenario.observed_plant = _DelayedStatePlant(plant, delay)",
        "            pass"),),
      ("tests/test_sweep_plant_params.py::test_latency_reaches_what_the_controller_sees",)),
    # ---------------------------------------------------------------- build reuse, imports
    M("mirror-key-ignored", "build reuse", "the header mirror is rebuilt by every install, whatever its key",
      (("cmake/mirror_build_deps.py", "    if stamp.is_file() and stamp.read_text() == key:", "    if False:"),),
      ("tests/test_build_mirror.py::test_same_key_keeps_the_mirror_and_its_file_times",)),
    M("stash-overwrites-newer", "build reuse", "the object stash puts an old object back over one built since",
      (("cmake/object_stash.py", "        if not dst.exists():\n            link_or_copy(obj, dst)",
        "        if True:\n            dst.unlink(missing_ok=True)\n            link_or_copy(obj, dst)"),),
      ("tests/test_build_mirror.py::test_objects_wiped_by_a_new_environment_come_back_with_their_times",)),
    M("local-import-added", "module-level imports", "a bench script imports a required module inside a function",
      (("bench/bench_sweep.py", "def serial_rate(trials, options) -> tuple:\n",
        "def serial_rate(trials, options) -> tuple:\n    import json  # noqa: F401\n"),),
      ("tests/test_imports.py::test_no_function_local_import_except_of_optional_dependencies",)),
    # ---------------------------------------------------------------- oracles of the plant, the plan, the statics
    M("contact-read-normal-scaled", "contact read (mj_contactForce oracle)",
      "the compiled bulk contact read sums 1 % too much normal force per foot",
      (("python/locoqp/simulation/contacts.py", "        fn_feet_N[code] += f_n\n", "        fn_feet_N[code] += 1.01 * f_n\n"),),
      ("tests/test_plant_contacts.py::test_bulk_contact_read_equals_mj_contact_force_per_contact[pyramidal-talos]",)),
    M("plan-velocity-scaled", "walking plan (finite-difference oracle)", "the plan's v_des is 10 % off the derivative of q_des",
      (("python/locoqp/planning/walking_plan.py", "self._va_table = np.hstack([v, a])", "self._va_table = np.hstack([1.1 * v, a])"),),
      ("tests/test_walking_plan.py::test_v_des_and_a_des_match_differences_of_q_des",)),
    M("knee-ratio-scaled", "robot statics (Pinocchio oracle)", "the static knee torque is 10 % low",
      (("python/locoqp/robots/statics.py", "tau = -mg * float(n @ (np.asarray(foot.sole_center_F)[:2] - o))",
        "tau = -0.9 * mg * float(n @ (np.asarray(foot.sole_center_F)[:2] - o))"),),
      ("tests/test_robots_statics.py::test_the_knee_ratio_is_pinocchios_static_knee_torque",)),
    M("sweep-robot-unchecked", "sweep spec checks", "an unknown robot in a sweep spec is found only when Ray runs a trial",
      (("python/locoqp/sweeps/spec.py", "    for r in robots:\n        _check_robot(r)\n", ""),),
      ("tests/test_sweep_spec.py::test_bad_spec_names_the_field",)),
]
