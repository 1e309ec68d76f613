"""``esostc pil``: the firmware on an emulated board in lock step with the simulated muscle."""
from __future__ import annotations

import numpy as np

from codegen import output
from codegen.boards import BOARDS
from codegen.errors import BuildError, OutputError, PilError, UsageError
from codegen.firmware import check_firmware
from esostc import api
from esostc import args as check
from esostc.progress import stages
from host_sim.firmware.host_loop import FirmwareSim, fault_flags, fault_names, settle_start
from host_sim.firmware.pil import PilRun, build_image, compare, run_pil
from host_sim.identify.log import BenchLog, write_log

TIMEOUT_MAX = 600.0   # s, longest wait for one reply of qemu


def run(args) -> int:
    samples = check.new_file("--samples", args.samples) if args.samples else None
    log = check.new_file("--log", args.log) if args.log else None
    check.output_files((("--samples", samples), ("--log", log)), args.force, args.config)
    cfg = api.load_config(args.config)
    check.duration("--duration", args.duration, cfg)
    if not (0.0 < args.timeout <= TIMEOUT_MAX):   # also refuses nan
        raise UsageError(f"--timeout: must be in (0, {TIMEOUT_MAX:g}] s, got {args.timeout:g}")
    check.real("--fault-at", args.fault_at)   # finite, also when no --fault uses it
    T = cfg.controller.sample_time
    start = int(round(args.fault_at / T))
    if args.fault and not 0 <= start < int(round(args.duration / T)):
        raise UsageError(f"--fault-at: must be inside the run, got {args.fault_at:g} s")
    target = BOARDS[args.target]
    check_firmware(cfg, target)   # refused before any stage line
    stage = stages(args)
    stage("building the host simulation of the firmware (cffi)")
    sim = FirmwareSim.build(cfg, args.target)
    n = sim.periods(args.duration)
    flags = fault_flags(n, args.fault, start) if args.fault else None
    stage(f"running the host simulation ({n} periods)")
    host = sim.run(args.duration, flags)
    stage(f"building the PIL image ({target.pil_port} port, cmake; cached by its inputs)")
    elf = build_image(cfg, target)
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
            except OutputError as err:
                msg += f" (log not written: {err})"
        raise BuildError(msg) from None
    if samples is not None:
        pil.write_csv(samples, force=args.force, protect=(args.config,))
    if log is not None:
        _write_log(args, log, pil, sim, target.name)
    cmp_ = compare(host, pil)
    pr = pil.arrays(cfg)
    st = settle_start(cfg)
    print(f"pil: {elf.name} on qemu-system-arm -M {target.qemu_machine} (semihosting, lock step), "
          f"{pil.n} periods in {pil.elapsed:.2f} s = {pil.n / max(pil.elapsed, 1e-9):.0f} periods/s "
          f"(qemu start {pil.startup:.2f} s)")
    if args.fault:
        print(f"fault {args.fault} at {args.fault_at:g} s: host latched {fault_names(int(host.faults[-1]))}, "
              f"PIL latched {fault_names(int(pil.faults[-1]))}; DAC at vent from period "
              f"{int(np.flatnonzero(pr.faults != 0)[0]) if np.any(pr.faults) else -1}")
    for name, r in (("host sim", host), ("PIL     ", pr)):
        ea, eb = r.errors()
        sa, sb = r.errors(st) if r.t[-1] >= st else (float("nan"), float("nan"))
        print(f"{name}: Error_a = {ea:.4e} m  Error_b = {eb:.4e} m (whole run);  after the first period: "
              f"Error_a = {sa:.4e} m  Error_b = {sb:.4e} m")
    print(f"commands: {cmp_.identical_u} of {cmp_.n} controller outputs and {cmp_.identical_dac} of {cmp_.n} "
          f"DAC codes bit-identical; largest difference |du| = {cmp_.max_du:.3g} bar, |dDAC| = {cmp_.max_ddac}")
    if cmp_.ok:
        print("PASS: PIL commands are bit-identical to the host simulation of the same firmware")
        return 0
    print(f"FAIL: first mismatch at period {cmp_.first_mismatch}")
    return 1


def _write_log(args, path, pil: PilRun, sim: FirmwareSim, board: str) -> None:
    """The PIL run as a bench log: what the firmware reported, as a board streams it (``write_log``)."""
    cfg, values = sim.cfg, sim.board
    bench = BenchLog(t=np.asarray(pil.t, dtype=float), u=np.asarray(pil.pressure, dtype=float),
                     y=values["offset"] + values["gain"] * np.asarray(pil.adc, dtype=float), p=None,
                     r=pil.arrays(cfg).r, source="")
    comments = [f"esostc pil --log: the {board} firmware in qemu in lock step with the simulated muscle "
                f"({pil.n} periods{f', fault {args.fault} at {args.fault_at:g} s' if args.fault else ''})",
                f"config: {args.config}; sample_time {cfg.controller.sample_time:g} s",
                "t: s; u: bar, the valve command of the firmware's DAC code (valve_offset + bar per count * code); "
                "y: m, the firmware's reading of its ADC counts (sensor_offset + counts / sensor_counts_per_m); "
                "r: m, the configured reference (eq. 34, float64; the firmware's own generator runs in float32)",
                "no p column: the PIL run reports no muscle pressure (a bench with a pressure sensor logs it)"]
    with output.staged_file(path, force=args.force, option="--log", protect=(args.config,), purpose="log") as tmp:
        write_log(tmp, bench, comments)
