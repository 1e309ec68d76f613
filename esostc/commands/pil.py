"""``esostc pil``: the firmware on an emulated board in lock step with the simulated muscle."""
from __future__ import annotations

import numpy as np

from codegen import output
from codegen.boards import BOARDS
from codegen.errors import BuildError, ConfigError, OutputError, PilError, UsageError
from codegen.experiment_program import knot_table, lead_in_periods
from codegen.firmware import board_values, check_firmware, firmware_config
from esostc import api
from esostc import args as check
from esostc.progress import stages
from host_sim.firmware.host_loop import FirmwareSim, fault_flags, fault_names, settle_start
from host_sim.firmware.pil import DEFAULT_DURATION, PilRun, build_image, compare, run_pil
from host_sim.firmware.telemetry import bench_log, decode_frames
from host_sim.identify.log import write_log
from host_sim.identify.program import read_program

TIMEOUT_MAX = 600.0   # s, longest wait for one reply of qemu
FAULT_AT_DEFAULT = 2.0   # s, when --fault strikes unless --fault-at says


def run(args) -> int:
    samples = check.new_file("--samples", args.samples) if args.samples else None
    log = check.new_file("--log", args.log) if args.log else None
    check.output_files((("--samples", samples), ("--log", log)), args.force, args.config)
    cfg = api.load_config(args.config)
    program = read_program(args.experiment, cfg) if args.experiment else None
    check.duration("--duration", args.duration, cfg)
    if not (0.0 < args.timeout <= TIMEOUT_MAX):   # also refuses nan
        raise UsageError(f"--timeout: must be in (0, {TIMEOUT_MAX:g}] s, got {args.timeout:g}")
    if args.fault_at is not None and not args.fault:
        raise UsageError("--fault-at: needs --fault (the fault to inject then)")
    args.fault_at = FAULT_AT_DEFAULT if args.fault_at is None else args.fault_at
    check.real("--fault-at", args.fault_at)
    T = cfg.controller.sample_time
    duration = args.duration if args.duration is not None else (
        (lead_in_periods(T) + program.values.size) * T if program is not None else DEFAULT_DURATION)
    start = int(round(args.fault_at / T))
    if args.fault and not 0 <= start < int(round(duration / T)):
        raise UsageError(f"--fault-at: must be inside the run, got {args.fault_at:g} s")
    target = BOARDS[args.target]
    check_firmware(cfg, target)   # refused before any stage line
    if program is not None:       # and so is a program the board cannot play
        fw_cfg = firmware_config(cfg, target)
        values = board_values(fw_cfg, target)
        knot_table(program, fw_cfg, values, target)
        refuse_noise_free_lead_in(cfg, values)
    stage = stages(args)
    stage("building the host simulation of the firmware (cffi)" +
          (f", playing {args.experiment}" if program is not None else ""))
    sim = FirmwareSim.build(cfg, args.target, program)
    n = sim.periods(duration)
    flags = fault_flags(n, args.fault, start) if args.fault else None
    stage(f"running the host simulation ({n} periods)")
    host = sim.run(duration, flags)
    stage(f"building the PIL image ({target.pil_port} port, cmake; cached by its inputs)")
    elf = build_image(cfg, target, program=program)
    stage(f"running it in qemu-system-arm -M {target.qemu_machine} ({n} periods in lock step)")
    try:
        pil = run_pil(sim, elf, target, n, host.flags, timeout=args.timeout)
    except PilError as exc:
        msg = str(exc)
        if samples is not None:
            try:
                exc.run.write_csv(samples, force=args.force, protect=(args.config,))
                msg += f" (written to {args.samples})"
            except OutputError as err:
                msg += f" (not written: {err})"
        else:
            msg += " (give --samples FILE to write them)"
        if log is not None:
            try:
                _write_log(args, log, exc.run, sim, target.name)
                msg += f" (log written to {args.log})"
            except (OutputError, ConfigError) as err:
                msg += f" (log not written: {err})"
        raise BuildError(msg) from None
    if samples is not None:
        pil.write_csv(samples, force=args.force, protect=(args.config,))
    kept = _write_log(args, log, pil, sim, target.name) if log is not None else None
    cmp_ = compare(host, pil)
    pr = pil.arrays(cfg, host.r)
    st = settle_start(cfg)
    print(f"pil: {elf.name} on qemu-system-arm -M {target.qemu_machine} (semihosting, lock step), "
          f"{pil.n} periods in {pil.elapsed:.2f} s = {pil.n / max(pil.elapsed, 1e-9):.0f} periods/s "
          f"(qemu start {pil.startup:.2f} s)")
    if args.fault:
        print(f"fault {args.fault} at {args.fault_at:g} s: host latched {fault_names(int(host.faults[-1]))}, "
              f"PIL latched {fault_names(int(pil.faults[-1]))}; DAC at vent from period "
              f"{int(np.flatnonzero(pr.faults != 0)[0]) if np.any(pr.faults) else -1}")
    elif np.any(pr.faults):
        first = int(np.flatnonzero(pr.faults != 0)[0])
        print(f"faults: the firmware latched {fault_names(int(pil.faults[-1]))} and vented from period {first} "
              f"(t = {first * T:g} s; the host simulation latched {fault_names(int(host.faults[-1]))})")
    if program is not None and program.column == "u":
        print("experiment: the valve followed the program (the controller rests): no tracking errors")
    for name, r in (() if program is not None and program.column == "u" else (("host sim", host), ("PIL     ", pr))):
        ea, eb = r.errors()
        sa, sb = r.errors(st) if r.t[-1] >= st else (float("nan"), float("nan"))
        print(f"{name}: Error_a = {ea:.4e} m  Error_b = {eb:.4e} m (whole run);  after the first period: "
              f"Error_a = {sa:.4e} m  Error_b = {sb:.4e} m")
    print(f"commands: {cmp_.identical_u} of {cmp_.n} controller outputs and {cmp_.identical_dac} of {cmp_.n} "
          f"DAC codes bit-identical; largest difference |du| = {cmp_.max_du:.3g} bar, |dDAC| = {cmp_.max_ddac}; "
          f"{cmp_.identical_frames} of {cmp_.n} telemetry frames byte-identical")
    if kept is not None:
        print(f"log: {args.log}, decoded from the telemetry frames, {kept}")
    if cmp_.ok:
        print("PASS: PIL commands are bit-identical to the host simulation of the same firmware")
        return 0
    print(f"FAIL: first mismatch at period {cmp_.first_mismatch}")
    return 1


def refuse_noise_free_lead_in(cfg, values: dict) -> None:
    """A program starts after a lead-in that holds the valve: a noise-free simulated sensor then repeats
    its count, and past the firmware's stuck-sensor window the image vents before the program plays
    (a real sensor's noise moves the count; the simulated one needs its noise for the rehearsal)."""
    T = cfg.controller.sample_time
    lead_in = lead_in_periods(T)
    if cfg.plant.sensor_noise == 0.0 and 0 < values["stuck"] < lead_in:
        raise ConfigError("plant.sensor_noise", f"0 m: a noise-free simulated sensor repeats its count through the "
                                                f"program's {lead_in * T:g} s lead-in, longer than firmware.stuck_time "
                                                f"({values['stuck_time']:g} s), and the firmware vents (SENSOR) "
                                                "before the program plays; give it your sensor's noise (e.g. 4e-06 m)")


def _write_log(args, path, pil: PilRun, sim: FirmwareSim, board: str) -> str:
    """The PIL run as a bench log, decoded from the firmware's telemetry frames as a bench's UART capture
    would be (``host_sim.firmware.telemetry``); returns what was kept."""
    cfg, program = sim.cfg, sim.program
    frames = decode_frames(b"".join(pil.telemetry))
    bench, kept = bench_log(frames, sim.board, cfg.controller.sample_time, field="--log")
    what = (f"playing {args.experiment} ({program.kind} program)" if program is not None else
            "following the configured reference")
    comments = [f"esostc pil --log: the {board} firmware in qemu in lock step with the simulated muscle, {what} "
                f"({pil.n} periods{f', fault {args.fault} at {args.fault_at:g} s' if args.fault else ''})",
                f"config: {args.config}; sample_time {cfg.controller.sample_time:g} s",
                f"decoded from the firmware's telemetry frames (firmware/include/telemetry.h), {kept}",
                "t: s; u: bar, the valve command of the frame's DAC code (valve_offset + bar per count * code); "
                "y: m, the frame's ADC counts through the sensor calibration (sensor_offset + counts / "
                "sensor_counts_per_m)" + ("; r: m, the firmware's reference (float32)" if bench.r is not None else ""),
                "no p column: the PIL run reports no muscle pressure (a bench with a pressure sensor logs it)"]
    with output.staged_file(path, force=args.force, option="--log", protect=(args.config,), purpose="log") as tmp:
        write_log(tmp, bench, comments)
    return kept
