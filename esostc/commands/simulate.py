"""``esostc simulate``: one controller's generated C on the simulated muscle."""
from __future__ import annotations

from codegen import output
from codegen.discretize import discretize
from codegen.errors import DivergedError
from esostc import api
from esostc import args as check
from esostc.progress import stages
from host_sim.identify.log import BenchLog, write_log
from host_sim.studies import comparison as experiments

LOAD_MAX = 1000.0   # kg


def run(args) -> int:
    plot = check.new_file("--plot", args.plot, (".png",)) if args.plot is not None else None
    csv = check.new_file("--csv", args.csv) if args.csv is not None else None
    log = check.new_file("--log", args.log) if args.log is not None else None
    check.output_files((("--plot", plot), ("--csv", csv), ("--log", log)), args.force, args.config)
    plots = check.plots_module("--plot") if plot is not None else None
    cfg = api.load_config(args.config)
    check.real("--load", args.load, 0.0, LOAD_MAX)
    check.duration("--duration", args.duration, cfg)
    discretize(cfg, args.controller)   # an unstable observer is refused before any stage line
    stage = stages(args)
    stage(f"building the {args.controller} controller's generated C with the C plant (cffi) and running it")
    sim = api.simulate(cfg, args.controller, load=args.load, duration=args.duration)
    run_cfg, m = sim.config, sim.metrics
    label = experiments.LABELS[args.controller]
    if sim.run.diverged:
        _diverged(args, plots, plot, csv, sim, label, stage)
    print(f"simulate {label}: load {run_cfg.plant.load:g} kg, "
          f"{sim.run.t[-1] + run_cfg.controller.sample_time:g} s at T = {run_cfg.controller.sample_time:g} s "
          f"({len(sim.run.t)} steps, generated C in the C loop)")
    print(f"Error_a = {m.error_a:.4e} m   Error_b = {m.error_b:.4e} m   (whole run)")
    period = 1.0 / run_cfg.reference.frequency
    if sim.run.t[-1] < period:   # no sample after the first period: the settled metrics are undefined
        print(f"settled Error_a, Error_b (after the first period of the reference, {period:g} s): not "
              f"measured, the run is too short; they need --duration {period + run_cfg.controller.sample_time:g} "
              "s or more")
    else:
        print(f"Error_a = {experiments.fmt_metric(m.error_a_settled)} m   "
              f"Error_b = {experiments.fmt_metric(m.error_b_settled)} m   (after the first period of the reference)")
    _write(args, plots, plot, csv, sim, label, stage)
    return 0


def _diverged(args, plots, plot, csv, sim, label, stage) -> None:
    """The plant went non-finite: the figure and CSV up to then (when asked for), then one line, exit 1."""
    run, T = sim.run, sim.config.controller.sample_time
    _write(args, plots, plot, csv, sim, label, stage)
    raise DivergedError(f"simulate {label}: the plant diverged at t = {run.diverged_at:g} s (step "
                        f"{int(round(run.diverged_at / T))} of {len(run.t)}: its state went non-finite), so no "
                        f"tracking error is defined for this plant (mass {sim.config.plant.mass:g} kg, load "
                        f"{sim.config.plant.load:g} kg)")


def _write(args, plots, plot, csv, sim, label, stage) -> None:
    run_cfg = sim.config
    if plot is not None:
        stage(f"drawing {args.plot}")
        with output.staged_file(plot, force=args.force, option="--plot", protect=(args.config,)) as tmp:
            plots.save(plots.single(run_cfg, sim.run, f"{label}, load {run_cfg.plant.load:g} kg"), tmp)
        print(f"wrote {args.plot}")
    if csv is not None:
        with output.staged_file(csv, force=args.force, option="--csv", protect=(args.config,)) as tmp:
            experiments.write_csv(tmp, run_cfg, sim.run)
        print(f"wrote {args.csv}")
    if args.log is not None:
        with output.staged_file(args.log, force=args.force, option="--log", protect=(args.config,),
                                purpose="log") as tmp:
            write_log(tmp, _bench_log(sim), _log_comments(args, sim, label))
        print(f"wrote {args.log}")


def _bench_log(sim) -> BenchLog:
    """The run as the firmware would stream it (up to a divergence: a log holds finite numbers only)."""
    run = sim.run
    part = run.finite_part()
    return BenchLog(t=run.t[part], u=run.u[part], y=run.y[part], p=run.pressure[part], r=run.r[part], source="")


def _log_comments(args, sim, label) -> list[str]:
    run_cfg, run = sim.config, sim.run
    plant, T = run_cfg.plant, run_cfg.controller.sample_time
    lines = [f"esostc simulate --log: {label} (generated C) in the C closed loop on the simulated muscle",
             f"config: {args.config} (controller hash {run_cfg.codegen_hash(args.controller)[:16]})",
             f"sample_time {T:g} s; plant mass {plant.mass:g} kg + load {plant.load:g} kg, valve_tau "
             f"{plant.valve_tau:g} s, delay {plant.delay:g} s; sensor {plant.sensor_bits} bits over "
             f"[{plant.sensor_min:g}, {plant.sensor_min + plant.sensor_range:g}] m, noise {plant.sensor_noise:g} m, "
             f"seed {plant.seed}",
             "t: s; u: bar, the controller's command to the valve; y: m, the position as measured (the sensor "
             "model's quantised, noisy reading); p: bar, the simulated valve (muscle) pressure; r: m, the reference"]
    if run.diverged:
        lines.append(f"the plant diverged at t = {run.diverged_at:g} s: the log ends before it")
    return lines
