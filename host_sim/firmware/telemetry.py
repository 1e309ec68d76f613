"""The firmware's telemetry (``firmware/include/telemetry.h``): one 18-byte frame per control
period, as a board's UART streams it and as the PIL reply carries it, decoded into a bench log.

``decode_frames(stream)`` finds the frames in a byte stream (a UART capture may start mid-frame
and lose bytes): it looks for the sync pair, accepts a frame only when its CRC-16/CCITT-FALSE
matches, and otherwise moves on by one byte. The sequence number (the step's cycle count modulo
2^16) is unwrapped into a period index, so lost frames show as gaps. ``bench_log`` turns the frames
into the log ``esostc identify`` reads: ``t`` from the period index, ``u`` and ``y`` from the DAC
and ADC counts through the board's calibration (``calibration``), ``r`` from the frame; in an
experiment only the program's periods (not the lead-in), and only up to the first fault (a vented
muscle follows no program).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from codegen.errors import ConfigError
from host_sim.identify.log import BenchLog

FRAME_SIZE = 18
SYNC = bytes((0xE5, 0x7E))
BODY = struct.Struct("<2sHHHfHBB")      # sync, sequence, adc, dac, r (float32), faults, phase | valve, reserved
VALVE_ON, OPEN_LOOP, PHASE_MASK = 0x80, 0x40, 0x03
PHASE_LEAD_IN, PHASE_PROGRAM, PHASE_DONE = 0, 1, 2


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF, no reflection, no final xor)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@dataclass(frozen=True)
class Frames:
    """The decoded frames in stream order; ``period`` the unwrapped sequence (the first frame's is 0
    or its own sequence, see ``decode_frames``)."""

    period: np.ndarray
    adc: np.ndarray
    dac: np.ndarray
    r: np.ndarray
    faults: np.ndarray
    phase: np.ndarray
    open_loop: np.ndarray  # the valve followed a program (the controller rested: r was not followed)
    valve_on: np.ndarray
    rejected: int          # bytes skipped: no sync, or a frame whose CRC did not match

    @property
    def gaps(self) -> int:
        """Periods missing between the first and the last frame."""
        return int(self.period[-1] - self.period[0] + 1 - self.period.size) if self.period.size else 0


def decode_frames(stream: bytes) -> Frames:
    """Every frame with a good CRC in ``stream`` (see the module docstring)."""
    rows, rejected, i, n = [], 0, 0, len(stream)
    while i + FRAME_SIZE <= n:
        if stream[i:i + 2] != SYNC:
            i += 1
            rejected += 1
            continue
        frame = stream[i:i + FRAME_SIZE]
        if crc16(frame[:16]) != int.from_bytes(frame[16:18], "little"):
            i += 1
            rejected += 1
            continue
        rows.append(BODY.unpack(frame[:16]))
        i += FRAME_SIZE
    rejected += n - i
    seq = np.array([r[1] for r in rows], dtype=np.int64)
    period = seq.copy()
    if seq.size:
        step = np.diff(seq) % 65536          # each frame is one or more periods after the one before
        period = seq[0] + np.concatenate(([0], np.cumsum(step)))
    def column(i: int, dtype) -> np.ndarray:
        return np.array([r[i] for r in rows], dtype=dtype)

    flags = column(6, np.uint8)
    return Frames(period, column(2, np.uint16), column(3, np.uint16), column(4, np.float32), column(5, np.uint32),
                  flags & PHASE_MASK, (flags & OPEN_LOOP) != 0, (flags & VALVE_ON) != 0, rejected)


def calibration(board: dict) -> tuple[float, float, float, float]:
    """(sensor offset m, m per count, valve offset bar, bar per DAC code): the position through the
    config's calibration (what the counts mean), the valve through board_config.h's float32
    constants widened to double (what the simulated valve applies, ``fw_plant_apply``)."""
    f = [float(np.float32(board[k])) for k in ("valve_offset", "bar_per_volt", "amp", "vref")]
    return float(board["offset"]), float(board["gain"]), f[0], f[1] * f[2] * f[3] / (2.0 ** board["dac_bits"] - 1.0)


def bench_log(frames: Frames, board: dict, dt: float, field: str = "--log") -> tuple[BenchLog, str]:
    """The log of ``frames`` and a sentence on what was kept, all told by the frames themselves: in an
    experiment (a phase other than done) from the first program period (lead-in dropped), in any run
    up to the period before the first fault; an ``r`` column unless the valve followed a program."""
    if frames.period.size == 0:
        raise ConfigError(field, "no telemetry frame in the stream")
    repeated = np.flatnonzero(np.diff(frames.period) == 0)
    if repeated.size:
        raise ConfigError(field, f"frame {int(repeated[0]) + 1} repeats the sequence number of the one before "
                                 f"(period {int(frames.period[repeated[0]])}): a capture has each period once")
    if frames.gaps:
        raise ConfigError(field, f"{frames.gaps} telemetry frames are missing between period {int(frames.period[0])} "
                                 f"and {int(frames.period[-1])}; a log needs every period")
    keep = np.ones(frames.period.size, dtype=bool)
    notes = []
    experiment = bool(np.any(frames.phase != PHASE_DONE))
    with_reference = not bool(np.any(frames.open_loop))
    if experiment:
        keep &= frames.phase != PHASE_LEAD_IN
        notes.append(f"from the program's first period ({int(np.count_nonzero(~keep))} lead-in periods dropped)")
    faulted = np.flatnonzero(frames.faults != 0)
    if faulted.size:
        keep[faulted[0]:] = False
        notes.append(f"up to the first fault (0x{int(frames.faults[faulted[0]]):x} in period "
                     f"{int(frames.period[faulted[0]])})")
    idx = np.flatnonzero(keep)
    if idx.size < 2:
        where = (f" (0x{int(frames.faults[faulted[0]]):x} in period {int(frames.period[faulted[0]])})"
                 if faulted.size else "")
        raise ConfigError(field, f"fewer than two telemetry frames to log before the first fault{where}")
    if with_reference and not np.all(np.isfinite(frames.r[idx])):
        bad = int(idx[np.flatnonzero(~np.isfinite(frames.r[idx]))[0]])
        raise ConfigError(field, f"the frame of period {int(frames.period[bad])} carries the reference r = "
                                 f"{float(frames.r[bad])}: a log holds finite numbers only")
    y0, gain, u0, bar = calibration(board)
    t = (frames.period[idx] - frames.period[idx[0]]).astype(float) * dt
    log = BenchLog(t=t, u=u0 + bar * frames.dac[idx].astype(float), y=y0 + gain * frames.adc[idx].astype(float),
                   p=None, r=frames.r[idx].astype(float) if with_reference else None, source="")
    return log, ("; ".join(notes) if notes else "every period")
