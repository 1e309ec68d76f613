"""Processor-in-the-loop: the firmware cross-built with the board's PIL port runs in
``qemu-system-arm`` and exchanges one sensor sample and one valve command per control period with
the host plant, in lock step. ``cortex-m4f``: port ``pil`` on ``netduinoplus2`` (STM32F405 memory
map, Cortex-M4F); ``cortex-m0plus``: port ``pil_m0`` on ``microbit`` (nRF51 memory map, Cortex-M0,
same ARMv6-M instructions as the M0+; the fixed-point controller, the float32 modules in soft float).

Transport: ARM semihosting SYS_READ / SYS_WRITE on ``:tt``, i.e. qemu's stdin and stdout, as
fixed-size binary frames (``firmware/ports/pil/pil_protocol.h``): host -> target 8 bytes
(magic, command, fault flags, ADC counts, sequence), target -> host 16 bytes (magic, status,
sequence, DAC counts, valve enable, latched faults, controller output as float32 bits).
Why semihosting rather than an emulated UART: it needs no peripheral model (qemu 7.2's STM32F405
has no RCC, so the USART clock set-up of a real port would not run as on hardware), it is part
of every Cortex-M machine of qemu, it is binary-clean over pipes, and a blocking SYS_READ is
exactly the lock step we need (no timing, no polling). One qemu process per run, started once.

The plant side is the C of ``csrc/fw_loop.c`` (``fw_plant_adc`` / ``fw_plant_apply``), shared with
the host simulation of the same firmware modules (``firmware_sim``); so with ``-ffp-contract=off``
on both sides and IEEE single precision on both (SSE on the host, FPv4-SP on the target) the
commands must be bit-identical, and ``compare`` checks that (on the Cortex-M0 the float32 modules run
in libgcc's soft float, IEEE round-to-nearest like the host's SSE, and the controller is integer).

Failures: no reply within ``timeout`` seconds (qemu hanging), qemu exiting, or a malformed frame
raise ``PilError``; its ``run`` holds every sample received so far.
"""
from __future__ import annotations

import csv
import hashlib
import os
import select
import shutil
import struct
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from codegen import output, resources
from codegen.boards import IMAGE_NAMES, Board
from codegen.config import Config
from codegen.errors import MissingPackageError, PilError
from codegen.experiment_program import ExperimentProgram
from host_sim.loop.simulate import reference_signal
from host_sim.toolchain import cache
from host_sim.toolchain.cache import cache_dir

from .host_loop import FirmwareSim, FwRun
from .image import cmake_build, firmware_sources

HELLO = struct.Struct("<4sBBHII")
CMD = struct.Struct("<BBBBHH")
REPLY = struct.Struct("<BBHHBBIf18s")   # ... controller output, telemetry frame (telemetry.h)
PIL_VERSION = 2
CMD_MAGIC, REPLY_MAGIC = 0xA5, 0x5A
CMD_STEP, CMD_EXIT, CMD_HANG = 0x53, 0x58, 0x48
PIL_FLAGS_MASK = 0x0F   # the firmware-side flags; plant-side ones stay on the host
DEFAULT_TIMEOUT = 10.0
DEFAULT_DURATION = 8.0




@dataclass
class PilRun:
    n: int = 0                     # periods completed
    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    adc: list = field(default_factory=list)
    dac: list = field(default_factory=list)
    u: list = field(default_factory=list)      # float32 values
    u_bits: list = field(default_factory=list)
    faults: list = field(default_factory=list)
    enable: list = field(default_factory=list)
    pressure: list = field(default_factory=list)
    telemetry: list = field(default_factory=list)   # the firmware's telemetry frame of each period (bytes)
    elapsed: float = 0.0
    startup: float = 0.0

    def arrays(self, cfg: Config, r: np.ndarray | None = None) -> FwRun:
        """The run as the host simulation's arrays; ``r`` the reference (default the config's, eq. 34)."""
        t = np.asarray(self.t, dtype=float)
        ref = reference_signal(cfg, t)[0] if r is None else r[:t.size]
        return FwRun(t, ref, np.asarray(self.x), np.asarray(self.adc, dtype=np.uint16),
                     np.asarray(self.dac, dtype=np.uint16), np.asarray(self.u, dtype=np.float32),
                     np.asarray(self.pressure), np.asarray(self.faults, dtype=np.uint32),
                     np.zeros(len(t), dtype=np.uint8))

    def write_csv(self, path: Path, force: bool = False, protect: tuple = (), option: str = "--samples") -> None:
        """The samples as CSV (``codegen.output``: atomically; an existing file only with ``force``,
        never one of ``protect``, e.g. the config)."""
        with output.staged_file(path, force=force, option=option, protect=protect, purpose="pil samples") as tmp, \
                open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", "x", "adc", "dac", "u", "u_bits", "faults", "valve_enable", "pressure"])
            for row in zip(self.t, self.x, self.adc, self.dac, self.u, self.u_bits, self.faults, self.enable,
                           self.pressure):
                w.writerow([f"{row[0]:.6f}", repr(row[1]), *row[2:4], repr(row[4]), f"0x{row[5]:08x}", *row[6:8],
                            repr(row[8])])


def _digest(files, extra: str) -> str:
    h = hashlib.sha256(extra.encode())
    for f in files:
        h.update(f.name.encode() + b"\0" + f.text.encode() + b"\0")
    fw = resources.firmware_dir()
    for p in sorted(fw.rglob("*")):
        if p.is_file() and p.suffix in (".c", ".h", ".S", ".ld", ".txt", ".cmake"):
            h.update(str(p.relative_to(fw)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:20]


def build_image(cfg: Config, target: Board, port: str | None = None, fault_injection: bool = True,
                program: ExperimentProgram | None = None) -> Path:
    """Cross-build the PIL image (the board's ``pil_port`` unless ``port`` is given; cached by the
    content of every input; ``program``: the identification experiment it plays)."""
    port = port or target.pil_port
    files = firmware_sources(cfg, target, program)
    key = _digest(files, f"{target.name}:{port}:{fault_injection}")
    root = cache_dir().parent / "pil" / key
    elf = root / f"{IMAGE_NAMES[port]}.elf"
    if elf.is_file():
        cache.touch(root)               # used: the least recently used entries leave a full cache first
        return elf
    cache.make_dir(root.parent)
    cache.prune_builds(root.parent)     # build folders of killed builds
    with tempfile.TemporaryDirectory(prefix=cache.build_prefix("pil"), dir=root.parent) as tmp:
        src = Path(tmp) / "src"
        src.mkdir()
        for f in files:
            (src / f.name).write_text(f.text, encoding="utf-8", newline="\n")
        built, _ = cmake_build(src, src, Path(tmp) / "build", target, port, fault_injection)
        stage = Path(tmp) / "out"
        stage.mkdir()
        shutil.copy2(built, stage / elf.name)
        try:
            os.replace(stage, root)
        except OSError:
            if not elf.is_file():
                raise
    cache.evict(keep=root)
    return elf


def qemu_command(target: Board, elf: Path) -> list[str]:
    return ["qemu-system-arm", "-M", target.qemu_machine, "-nographic", "-monitor", "none", "-serial", "none",
            "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]


class PilSession:
    """One qemu process running the PIL image; ``step`` is one control period."""

    def __init__(self, target: Board, elf: Path, timeout: float):
        if shutil.which("qemu-system-arm") is None:
            raise MissingPackageError("qemu-system-arm not found (scripts/setup.sh installs it)")
        self.timeout = timeout
        self.err = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(qemu_command(target, elf), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self.err, bufsize=0)
        self.fin, self.fout = self.proc.stdin.fileno(), self.proc.stdout.fileno()
        self.seq = 0

    def _stderr(self) -> str:
        try:
            self.err.seek(0)
            text = self.err.read().decode(errors="replace").strip()
        except (OSError, ValueError):
            text = ""
        return (": " + " / ".join(text.splitlines()[-3:])) if text else ""

    def read(self, n: int, what: str) -> bytes:
        data = b""
        deadline = time.monotonic() + self.timeout
        while len(data) < n:
            left = deadline - time.monotonic()
            ready = select.select([self.fout], [], [], max(left, 0.0))[0] if left > 0 else []
            if not ready:
                raise TimeoutError(f"qemu did not answer within {self.timeout:g} s ({what})")
            chunk = os.read(self.fout, n - len(data))
            if not chunk:
                rc = self.proc.poll()
                if rc is None:
                    try:
                        rc = self.proc.wait(timeout=1.0)
                    except subprocess.TimeoutExpired:
                        rc = "?"
                raise EOFError(f"qemu exited (status {rc}) while waiting for {what}{self._stderr()}")
            data += chunk
        return data

    def hello(self) -> tuple:
        magic, version, inject, reply_size, rate, status = HELLO.unpack(self.read(HELLO.size, "the hello frame"))
        if magic != b"EPIL" or version != PIL_VERSION or reply_size != REPLY.size:
            raise ValueError(f"not a PIL image: hello frame {magic!r} version {version} reply size {reply_size}")
        return inject, rate, status

    def send(self, cmd: int, flags: int = 0, adc: int = 0) -> None:
        try:
            os.write(self.fin, CMD.pack(CMD_MAGIC, cmd, flags, 0, adc, self.seq & 0xFFFF))
        except (BrokenPipeError, OSError) as exc:
            raise EOFError(f"qemu stopped reading ({exc.strerror or exc}){self._stderr()}") from None

    def step(self, adc: int, flags: int) -> tuple[int, int, int, float, int, bytes]:
        self.send(CMD_STEP, flags, adc)
        raw = self.read(REPLY.size, f"the reply of period {self.seq}")
        magic, status, seq, dac, enable, _, faults, u, frame = REPLY.unpack(raw)
        if magic != REPLY_MAGIC or status != ord("s") or seq != (self.seq & 0xFFFF):
            raise ValueError(f"bad reply frame in period {self.seq}: {raw.hex()}")
        self.seq += 1
        return dac, enable, faults, u, struct.unpack("<I", raw[12:16])[0], frame

    def close(self, polite: bool = True) -> None:
        if polite and self.proc.poll() is None:
            try:
                self.send(CMD_EXIT)
                self.proc.wait(timeout=2.0)
            except (EOFError, subprocess.TimeoutExpired):
                pass
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass
        self.err.close()


def run_pil(sim: FirmwareSim, elf: Path, target: Board, n: int, flags: np.ndarray | None = None,
            timeout: float = DEFAULT_TIMEOUT, hang_at: int | None = None) -> PilRun:
    """n periods of the PIL image against a fresh plant; ``hang_at``: send the hang command there
    (fault-injection images; tests the timeout). Raises PilError with the samples so far."""
    lib = sim.lib
    T = sim.cfg.controller.sample_time
    flags = np.zeros(n, dtype=np.uint8) if flags is None else np.asarray(flags, dtype=np.uint8)
    run = PilRun()
    t0 = time.monotonic()
    sess = PilSession(target, elf, timeout)
    polite = False
    try:
        try:
            inject, rate, status = sess.hello()
            if status != 0:
                raise ValueError(f"control_task_init() on target refused board_config.h (status {status})")
            if rate != int(round(1.0 / T)):
                raise ValueError(f"image runs at {rate} Hz, config at {1.0 / T:g} Hz")
            if np.any(flags & 0x04) and not inject:
                raise ValueError("image built without FW_FAULT_INJECTION")
            fp = sim.new_plant()
            run.startup = time.monotonic() - t0
            t1 = time.monotonic()
            for k in range(n):
                if hang_at is not None and k == hang_at:
                    sess.send(CMD_HANG)
                f = int(flags[k])
                adc = lib.fw_plant_adc(fp, f)
                x = lib.fw_plant_x(fp)
                dac, enable, faults, u, bits, frame = sess.step(adc, f & PIL_FLAGS_MASK)
                p = lib.fw_plant_apply(fp, dac)
                run.t.append(k * T)
                run.x.append(x)
                run.adc.append(adc)
                run.dac.append(dac)
                run.u.append(u)
                run.u_bits.append(bits)
                run.faults.append(faults)
                run.enable.append(enable)
                run.pressure.append(p)
                run.telemetry.append(frame)
                run.n = k + 1
            run.elapsed = time.monotonic() - t1
            polite = True
        except (TimeoutError, EOFError, ValueError) as exc:
            run.elapsed = time.monotonic() - t0
            raise PilError(f"pil: {exc}; {run.n} samples received and kept", run) from None
    finally:
        sess.close(polite)   # after a failure qemu is killed at once
    return run


@dataclass
class Comparison:
    n: int
    identical_u: int
    identical_dac: int
    max_du: float
    max_ddac: int
    first_mismatch: int | None
    identical_frames: int = 0       # telemetry frames byte-identical

    @property
    def ok(self) -> bool:
        return self.first_mismatch is None


def compare(host: FwRun, pil: PilRun) -> Comparison:
    n = pil.n
    hu = host.u[:n].astype(np.float32)
    pu = np.asarray(pil.u, dtype=np.float32)
    hb, pb = hu.view(np.uint32), np.asarray(pil.u_bits, dtype=np.uint32)
    hd, pd = host.dac[:n].astype(int), np.asarray(pil.dac, dtype=int)
    hf, pf = host.faults[:n].astype(np.uint32), np.asarray(pil.faults, dtype=np.uint32)
    same_u = hb == pb
    same_d = hd == pd
    same_f = np.ones(n, dtype=bool)
    if host.telemetry is not None:
        pf_bytes = np.frombuffer(b"".join(pil.telemetry), dtype=np.uint8).reshape(n, -1) if n else host.telemetry[:0]
        same_f = np.all(host.telemetry[:n] == pf_bytes, axis=1)
    same_all = same_u & same_d & (hf == pf) & (host.adc[:n] == np.asarray(pil.adc)) & same_f
    bad = np.flatnonzero(~same_all)
    with np.errstate(invalid="ignore"):
        du = np.abs(hu.astype(float) - pu.astype(float))
    du = du[np.isfinite(du)]
    return Comparison(n, int(same_u.sum()), int(same_d.sum()), float(du.max()) if len(du) else 0.0,
                      int(np.abs(hd - pd).max()) if n else 0, int(bad[0]) if len(bad) else None, int(same_f.sum()))
