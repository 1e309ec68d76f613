"""``esostc telemetry``: a capture of the firmware's telemetry (the bytes a board's UART sent)
decoded into the bench log ``esostc identify`` reads."""
from __future__ import annotations

from codegen import output
from codegen.boards import BOARDS
from codegen.firmware import board_values, firmware_config
from esostc import api
from esostc import args as check
from host_sim.firmware.telemetry import bench_log, decode_frames
from host_sim.identify.log import read_log_bytes, write_log


def run(args) -> int:
    log = check.new_file("--log", args.log)
    inputs = (("config file", args.config), ("--capture file", args.capture))
    output.check_file(log, force=args.force, option="--log", protect=inputs)
    cfg = api.load_config(args.config)
    target = BOARDS[args.target]
    board = board_values(firmware_config(cfg, target), target)
    raw = read_log_bytes(args.capture, "--capture", "the capture of the telemetry UART (its bytes, a file)")
    frames = decode_frames(raw)
    bench, kept = bench_log(frames, board, cfg.controller.sample_time, field="--capture")
    comments = [f"esostc telemetry: {args.capture}, {frames.period.size} frames of the {target.name} firmware "
                f"({frames.rejected} bytes skipped: no sync or a bad CRC), {kept}",
                f"config: {args.config}; sample_time {cfg.controller.sample_time:g} s",
                "t: s, from the frames' sequence; u: bar, the valve command of the DAC code; y: m, the ADC counts "
                "through the sensor calibration" + ("; r: m, the firmware's reference" if bench.r is not None else ""),
                "no p column: the telemetry frame carries no muscle pressure"]
    with output.staged_file(log, force=args.force, option="--log", protect=inputs, purpose="log") as tmp:
        write_log(tmp, bench, comments)
    print(f"telemetry: {frames.period.size} frames in {args.capture} ({frames.rejected} bytes skipped), "
          f"periods {int(frames.period[0])}..{int(frames.period[-1])}; kept {kept}")
    print(f"wrote {args.log}: {bench.t.size} rows, columns {','.join(bench.columns)}")
    return 0
